"""The active zone of a settling stage (docs/model.md §3): which particles a new layer can
disturb and are integrated, and which deeper ones are held fixed as their contact partners."""

from __future__ import annotations

import numpy as np

from ..scene.container import Scene


def stage_split(positions: np.ndarray, radii: np.ndarray, top: float,
                scene: Scene) -> tuple[np.ndarray, np.ndarray] | None:
    """The particles of one stage under ``dynamics.active_depth``.

    Parameters
    ----------
    positions : (N, dim) array, m
        The bed with the new layer added.
    radii : (N,) array, m
    top : float, m
        The bed top max(z + r) before the new layer was added.
    scene : Scene

    Returns
    -------
    (index, held) or None
        ``index``: the particles passed to the stage, in increasing order; ``held``: for
        each of them, whether it is held fixed. A particle moves when its centre lies less
        than ``active_depth`` largest diameters below ``top``; held are those within a
        contact reach (max(2 r_max, near-field cut-off) + skin) plus one largest diameter
        below that, so that a moving particle finds every partner it can touch. The rest
        sit out the stage. None: every particle moves (``"off"``, or the zone holds the
        whole bed).
    """
    depth = scene.dynamics.active_depth
    if isinstance(depth, str) or radii.size == 0:
        return None
    r_max = float(radii.max())
    z = positions[:, -1]
    z_cut = top - depth * 2.0 * r_max
    moving = z >= z_cut
    if moving.all():
        return None
    reach = max(2.0 * r_max, scene.forces.nearfield.cutoff) + scene.dynamics.skin * r_max
    index = np.flatnonzero(z >= z_cut - reach - 2.0 * r_max)
    return index, ~moving[index]
