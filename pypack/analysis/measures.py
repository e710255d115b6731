"""The per-pack measures a study stores for every pack: the pack's scalars (φ, N, ...)
and its structure (coordination, fabric, bond order), computed in the worker that made
the pack."""

from __future__ import annotations

from typing import Any

import numpy as np

from .contacts import CONTACT_TOLERANCE, coordination
from .fabric import fabric
from .order import hexatic, steinhardt

#: Per-pack scalars of the ensemble: name -> (info key, units, long name).
PACK_SCALARS = {
    "phi": (None, "1", "packing density below H_d (eq. 22 of the paper)"),
    "n_particles": ("n_particles", "1", "number of particles"),
    "n_layers": ("n_layers", "1", "number of layers"),
    "height": ("height", "m", "bed height by the stop rule"),
    "height_max": ("height_max", "m", "max(z + r) of the pack"),
    "wall_time": ("wall_time_s", "s", "wall-clock time to generate the pack"),
    "steps": ("steps", "1", "time steps in all settling stages"),
    "particle_steps": ("particle_steps", "1", "sum over steps of the particles moved"),
    "max_overlap": ("max_overlap", "1", "largest overlap / smaller radius during the run"),
    "kinetic_energy": ("kinetic_energy", "J", "kinetic energy at the end of the last stage"),
}


def pack_measures(pack: Any, *, tolerance: float = CONTACT_TOLERANCE
                  ) -> dict[str, tuple[float, str, str]]:
    """The per-pack structure measures of the ensemble: name -> (value, units, long_name).

    Computed with :mod:`pypack.analysis`; the study writes each as a dataset variable of
    that name (see :func:`combine`).

    ``coordination``, ``coordination_no_rattlers``, ``rattler_fraction``,
    ``fabric_anisotropy``; in 2D ``psi6`` (mean |psi6(i)|, 6 nearest neighbours) and
    ``psi6_global`` (|<psi6>|); in 3D ``q6`` (mean q6(i), 12 nearest neighbours) and
    ``q6_global`` (Steinhardt's global Q6); ``crystalline_fraction`` (|psi6| >= 0.7 in
    2D; ten Wolde's >= 7 solid bonds in 3D). Units follow CF: ``"1"`` is dimensionless.
    """
    dim = int(np.asarray(pack.positions).shape[1])
    c = coordination(pack, tolerance=tolerance)
    f = fabric(pack, tolerance=tolerance)
    tol = f"contacts: gap <= {tolerance:g} min(r_i, r_j)"
    out: dict[str, tuple[float, str, str]] = {
        "coordination": (c.mean, "1", f"mean coordination number, all particles ({tol})"),
        "coordination_no_rattlers": (
            c.mean_no_rattlers, "1",
            "mean coordination number without rattlers (fewer than dim + 1 contacts, "
            "walls counted)"),
        "rattler_fraction": (c.rattler_fraction, "1", "fraction of rattlers"),
        "fabric_anisotropy": (f.anisotropy, "1", "contact-normal fabric anisotropy a"),
    }
    if dim == 2:
        h = hexatic(pack)
        out["psi6"] = (h.mean, "1", "mean local hexatic order |psi6|, 6 nearest neighbours")
        out["psi6_global"] = (h.global_order, "1",
                              "global hexatic order |<psi6>|, 6 nearest neighbours")
        out["crystalline_fraction"] = (h.crystalline_fraction, "1",
                                       "fraction of particles with |psi6| >= 0.7")
    else:
        s = steinhardt(pack, l=6)
        out["q6"] = (s.mean, "1", "mean local Steinhardt order q6, 12 nearest neighbours")
        out["q6_global"] = (s.global_order, "1",
                            "global Steinhardt order Q6, 12 nearest neighbours")
        out["crystalline_fraction"] = (
            s.crystalline_fraction, "1",
            "fraction of crystalline particles (ten Wolde: >= 7 solid q6 bonds of 12)")
    return {k: (float(v), u, n) for k, (v, u, n) in out.items()}
