"""A scene in LAMMPS's words: pypack's contact law (docs/model.md §2) as ``pair_style
granular`` sub-models, and the box, walls, gravity, drag and step of a pack, for the
LAMMPS engine, the deck and the exported scripts.

Normal damping. pypack damps a contact with d* = 2 xi sqrt(2 sqrt(r*) E* m*) delta^(1/4)
(Wellmann–Wriggers, eq. 10). LAMMPS (``damping coeff_restitution`` with
``hertz/material``), LIGGGHTS (``model hertz``) and Yade (``MindlinPhys`` with ``en``)
damp a Hertz contact with 2 sqrt(5/6) q sqrt(2 E* m* sqrt(r*)) delta^(1/4), where
q = -ln e / sqrt(pi^2 + ln^2 e) and e is the restitution coefficient they take. The
two are the same force when xi = sqrt(5/6) q, so

    e = exp(-pi q / sqrt(1 - q^2)),   q = xi / sqrt(5/6),

which needs xi < sqrt(5/6) = 0.9129 (e -> 0 there). This e is the restitution
coefficient of the law without the clamp F_n >= 0; with the clamp (pypack, LAMMPS's
``limit_damping``, LIGGGHTS's ``limitForce on``) a collision restitutes somewhat more
(docs/clients.md gives both).

Tangential law. The paper's continuous sliding (``material.tangential = "sliding"``) is
LAMMPS's ``linear_nohistory`` with a damping multiplier so large that the friction is
mu F_n whenever the contact slides; Mindlin's spring is ``mindlin NULL x_gamma_t mu``,
and sds rolling ``rolling sds``: the same laws (docs/model.md §2).
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import ParameterError
from ..scene.physics import effective_modulus, time_step

#: Largest damping ratio xi with a restitution coefficient e > 0: sqrt(5/6).
MAX_DAMPING = math.sqrt(5.0 / 6.0)

#: Multiplier of the tangential damping of the paper's sliding law in LAMMPS: the
#: friction is mu F_n whenever the contact slides faster than mu F_n / (X eta_n).
SLIDING_MULTIPLIER = 1.0e4

#: Box height above the desired pack height, in layer thicknesses: the slab of the last
#: layer starts below H_d plus the settling of a layer, well inside it.
BOX_HEADROOM_LAYERS = 4.0


def restitution_coefficient(xi: float) -> float:
    """The restitution coefficient e that LAMMPS, LIGGGHTS and Yade take for pypack's
    damping ratio xi (``material.damping``): the same normal damping force.

    Raises
    ------
    ParameterError
        If xi is not in [0, sqrt(5/6)) (no e > 0 gives that damping).
    """
    if not 0.0 <= xi < MAX_DAMPING:
        raise ParameterError(f"material.damping = {xi!r} has no restitution coefficient in "
                             f"the Hertz law of LAMMPS, LIGGGHTS and Yade: it must be in "
                             f"[0, {MAX_DAMPING:.4f}) (sqrt(5/6))")
    q = xi / MAX_DAMPING
    return math.exp(-math.pi * q / math.sqrt(1.0 - q * q))


def lammps_wall_young(e_star: float, poisson: float) -> float:
    """The E a LAMMPS ``fix wall/gran granular hertz/material E e nu`` takes so that its
    contact modulus, E / (2 (1 - nu^2)) (``mix_stiffnessE_wall``), is ``e_star``."""
    return 2.0 * (1.0 - poisson * poisson) * e_star


def granular_model(material: Any, young: float, mu: float, tangential: str,
                   shear_stiffness: float | None = None) -> str:
    """The ``pair_coeff`` / ``wall/gran granular`` words of one contact kind: Hertz with
    the damping of eq. 10 as ``coeff_restitution``, the tangential law ``tangential``
    (``"sliding"``: the paper's; ``"mindlin"``: with the scene's x_gamma,t), the scene's
    sds rolling (``material.rolling``) and ``limit_damping`` (F_n >= 0, as pypack).
    ``shear_stiffness``: Mindlin's k_t / a = 8 G*, Pa (None: LAMMPS's own from E and nu,
    which is pypack's for two particles of one material, docs/model.md §2)."""
    e, nu = restitution_coefficient(float(material.damping)), float(material.poisson)
    rolling = ""
    if material.rolling == "sds":
        rolling = (f" rolling sds {material.rolling_stiffness!r} {material.rolling_damping!r} "
                   f"{material.rolling_friction!r}")
    if tangential == "mindlin":
        k_t = "NULL" if shear_stiffness is None else repr(float(shear_stiffness))
        words = f"tangential mindlin {k_t} {float(material.tangential_damping)!r} {mu!r}"
    else:
        if mu > 0.0 and e == 1.0:
            raise ParameterError("material.damping = 0 with friction: LAMMPS's "
                                 "linear_nohistory friction is a multiple of the normal "
                                 "damping, so the paper's sliding law needs "
                                 "material.damping > 0 (or material.tangential = \"mindlin\")")
        words = f"tangential linear_nohistory {SLIDING_MULTIPLIER:g} {mu!r}"
    return (f"hertz/material {young!r} {e!r} {nu!r} damping coeff_restitution {words}"
            f"{rolling} limit_damping")


def contact_models(scene: Any, tangential: str | None = None) -> tuple[str, str]:
    """(pair words, wall words) of the scene's law (:func:`granular_model`); the wall's
    E is the one whose LAMMPS wall modulus is the scene's particle-wall E* (eq. 8), and
    its Mindlin stiffness is given as 8 G* of the particle and the wall, 1/G* = (2 - nu)/G
    + (2 - nu_w)/G_w (docs/model.md §2): LAMMPS's own would take the particle's nu for
    the wall."""
    mat = scene.material
    tangential = tangential or mat.tangential
    wall_e = mat.young if mat.wall_young is None else mat.wall_young
    wall_nu = mat.poisson if mat.wall_poisson is None else mat.wall_poisson
    wall_mu = mat.friction if mat.wall_friction is None else mat.wall_friction
    e_star_wall = effective_modulus(mat.young, mat.poisson, wall_e, wall_nu)
    pair = granular_model(mat, float(mat.young), float(mat.friction), tangential)
    shear, shear_wall = (mat.young / (2.0 * (1.0 + mat.poisson)),
                         wall_e / (2.0 * (1.0 + wall_nu)))
    g_star_wall = 1.0 / ((2.0 - mat.poisson) / shear + (2.0 - wall_nu) / shear_wall)
    wall = granular_model(mat, lammps_wall_young(e_star_wall, float(mat.poisson)),
                          float(wall_mu), tangential, shear_stiffness=8.0 * g_star_wall)
    return pair, wall


def refuse_unsupported(scene: Any, engine: str = "the LAMMPS engine") -> None:
    """Raise ParameterError, naming the key, for what LAMMPS cannot run as pypack does."""
    nf = scene.forces.nearfield
    dyn = scene.dynamics
    if nf.alpha1 != 0.0 or nf.alpha2 != 0.0:
        raise ParameterError(f"forces.nearfield: {engine} has no near-field force (eq. 5); "
                             "set forces.nearfield.alpha1 = alpha2 = 0 or use the Fortran "
                             "engine")
    if dyn.integrator != "algorithm2":
        raise ParameterError(f'dynamics.integrator = "{dyn.integrator}": {engine} '
                             'integrates with velocity Verlet only; use "algorithm2" '
                             "(the same second-order explicit step) or the Fortran engine")
    if dyn.active_depth != "off":
        raise ParameterError(f"dynamics.active_depth = {dyn.active_depth!r}: {engine} "
                             'settles the whole bed; set it to "off" or use the Fortran '
                             "engine")
    for key in ("ke_stop", "settled_energy"):
        if getattr(dyn, key) != 0.0:
            raise ParameterError(f"dynamics.{key} = {getattr(dyn, key)!r}: {engine} runs "
                                 "every stage for its full time; set it to 0 or use the "
                                 "Fortran engine")
    restitution_coefficient(float(scene.material.damping))
    contact_models(scene)          # raises for a law LAMMPS has no words for


def box_top(scene: Any) -> float:
    """Top of the fixed LAMMPS box above the floor, m."""
    return float(scene.domain.height + BOX_HEADROOM_LAYERS * scene.layers.thickness)


def box_bounds(scene: Any) -> tuple[float, ...]:
    """(xlo, xhi, ylo, yhi, zlo, zhi) of the LAMMPS box, m: the container's floor
    plan, from the floor to :func:`box_top`; a 2D box is one r_max either side of
    z = 0 (periodic)."""
    dom = scene.domain
    top = box_top(scene)
    if dom.cylinder:
        big = float(dom.radius)
        return (-big, big, -big, big, 0.0, top)
    if dom.dimension == 3:
        length, width = (float(v) for v in dom.lateral)
        return (0.0, length, 0.0, width, 0.0, top)
    r_max = float(scene.particles.r_max)
    return (0.0, float(dom.lateral[0]), 0.0, top, -r_max, r_max)


def setup_commands(scene: Any) -> list[str]:
    """The commands that make an empty LAMMPS run of the scene: units, box (the
    container's, with a fixed top :func:`box_top`), contact law, walls and floor, gravity,
    drag, integrator and step. 2D runs in LAMMPS's ``dimension 2`` with y vertical and
    spheres' masses and inertia, as pypack's 2D (docs/model.md §2). The processor grid
    splits the floor, never the height (``processors * * 1``)."""
    dom, dyn = scene.domain, scene.dynamics
    dim = dom.dimension
    r_max = float(scene.particles.r_max)
    if dom.cylinder:
        boundary = "f f f"
    elif dim == 3:
        boundary = "p p f" if dom.periodic else "f f f"
    else:
        boundary = "p f p" if dom.periodic else "f f p"
    bounds = " ".join(repr(v) for v in box_bounds(scene))
    pair, wall = contact_models(scene)
    lines = [
        "units si",
        f"dimension {dim}",
        f"boundary {boundary}",
        "atom_style sphere",
        "atom_modify map array",
        "comm_modify vel yes",
        "processors * * 1" if dim == 3 else "processors * 1 1",
        f"region box block {bounds} units box",
        "create_box 1 box",
        f"neighbor {float(dyn.skin) * r_max!r} bin",
        "neigh_modify delay 0 every 1 check yes",
        "pair_style granular",
        f"pair_coeff * * {pair}",
    ]
    lines += wall_and_force_commands(scene, wall)
    lines += [f"timestep {time_step(scene)!r}", "thermo_style custom step atoms ke",
              "thermo 0"]
    return lines


def wall_and_force_commands(scene: Any, wall: str) -> list[str]:
    """The container's walls and floor (``wall``: their contact words), the integrator,
    gravity and drag (eq. 4) of the scene, as LAMMPS commands."""
    dom, f = scene.domain, scene.forces
    dim = dom.dimension
    vert = "z" if dim == 3 else "y"
    lines = []
    if dom.cylinder:
        lines += [f"region container cylinder z 0.0 0.0 {float(dom.radius)!r} 0.0 INF "
                  "side in units box open 1 open 2",
                  f"fix side all wall/gran/region granular {wall} region container"]
    elif not dom.periodic:
        lines.append(f"fix wallx all wall/gran granular {wall} xplane 0.0 "
                     f"{dom.lateral[0]!r}")
        if dim == 3:
            lines.append(f"fix wally all wall/gran granular {wall} yplane 0.0 "
                         f"{dom.lateral[1]!r}")
    lines.append(f"fix floor all wall/gran granular {wall} {vert}plane 0.0 NULL")
    lines.append(f"fix integrate all {'nve/sphere' if scene.dynamics.rotations else 'nve'}")
    if dim == 2:
        lines.append("fix plane all enforce2d")
    down = "0 0 -1" if dim == 3 else "0 -1 0"
    lines.append(f"fix gravity all gravity {float(f.gravity)!r} vector {down}")
    if f.drag > 0.0:
        lines.append(f"fix drag all viscous {float(f.drag)!r}")
        push = [float(f.drag) * v for v in f.fluid_velocity] + [0.0] * (3 - dim)
        if any(push):       # c_fluid v_fluid: with fix viscous, -c (v - v_fluid) (eq. 4)
            lines.append("fix stream all addforce " + " ".join(repr(p) for p in push[:3]))
    return lines
