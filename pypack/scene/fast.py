"""The "fast" settings of a scene, ``Scene.fast()`` (docs/performance.md, "Only what moves").

Measured on the paper's four examples, rotations on and off (workflows/fast,
workflows/active_zone):

- the step: with damping xi >= 0.1 and Algorithm 2, dt = t_c / 3.2 (the paper's eq. 23
  for the smallest particles), just inside the stable t_c / 3, and with a history law
  that over its spring factor (``physics.spring_factor``: 1.73 for Mindlin friction with
  rotations; at t_c / 3.2 Mindlin packs of 5.3 come out about 0.01 dense, at t_c / 5.5
  as with the paper's step, workflows/fast/results/history_step.md); it must also be within
  the stability limit 2 m_min / c_fluid of the explicit drag term (tiny particles under
  drag), else Scene.fast() refuses the scene;
- the stage: 0.5 s of settling per layer, not the paper's 1 s (a layer falls through
  its slab in sqrt(2 h0 / g) = 0.32 s; the whole bed is integrated again at the next
  layer, so what a short stage leaves moving goes on settling there), except for the
  layer that completes the bed, which settles for the paper's 1 s: cut at 0.5 s it is
  still moving, and phi below H_d came out up to 0.01 low;
- the Verlet skin: 0.4 r_max instead of 0.2 (a falling layer rebuilds the neighbour
  list every ~20 steps at 0.2; the list holds every contact at any skin, so this changes
  the cost, not the physics);
- no early stage end, and no active zone under the paper's sliding friction: a zone of 4
  largest diameters lowers phi by 0.01-0.02 (the bed creeps down to the floor at every
  stage), and a kinetic-energy bound that leaves less than 0.01 d of motion ends no
  stage before its last 10 %; under Mindlin friction, whose beds stick, an active zone of
  8 largest diameters (FAST_HISTORY_ZONE), which saved 18 % of the work on example 5.3
  and 3 % on 5.4 with phi within the packs' scatter (docs/validation.md, "Static
  beds").
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import ParameterError
from .physics import (
    DRAG_STEPS_STABLE,
    collision_keys,
    drag_step,
    key_values,
    scene_collision_time,
    spring_factor,
)

if TYPE_CHECKING:                     # the Scene method imports this module
    from .sections import SceneLike

#: Simulated settling time per layer at the fast settings, s.
FAST_SETTLE_TIME = 0.5
#: Settling time of the layer that completes the bed, s (the paper's per-layer time).
FAST_FINAL_SETTLE_TIME = 1.0
#: Verlet skin at the fast settings, in largest radii.
FAST_SKIN = 0.4
#: dt = t_c / this, with damping >= FAST_MIN_DAMPING and Algorithm 2.
FAST_STEP_DIVISOR = 3.2
FAST_MIN_DAMPING = 0.1
#: Active zone of the fast settings under Mindlin friction, in largest diameters: a bed
#: that sticks stands still below it (workflows/active_zone/results/static_beds_mindlin.md).
FAST_HISTORY_ZONE = 8.0


def fast_scene(scene: SceneLike, keep: dict[str, Any] | None = None) -> SceneLike:
    """The scene at the fast settings (module docstring); its other keys unchanged.

    Parameters
    ----------
    scene : Scene
    keep : dict, optional
        Dotted keys whose values win over the fast settings (a study cell's own keys,
        e.g. ``{"dynamics.skin": 0.2}``), applied with them in one step; the step t_c/3.2
        is not computed when ``keep`` sets ``dynamics.dt``.

    Raises
    ------
    ParameterError
        When the fast settings do not fit the scene. The message starts with what
        ``Scene.fast()`` (``--fast`` on the command line) changes, e.g. ``with --fast
        (Scene.fast() changes dynamics.skin from 0.2 to 0.4 r_max, ...): ...``, and where
        the step t_c/3.2 is the cause, names the scene's own keys t_c comes from.
    """
    keep = dict(keep or {})
    changes: dict[str, Any] = {"dynamics.settle_time": FAST_SETTLE_TIME,
                               "dynamics.final_settle_time": FAST_FINAL_SETTLE_TIME,
                               "dynamics.skin": FAST_SKIN}
    if scene.material.tangential == "mindlin" and scene.dynamics.active_depth == "off":
        changes["dynamics.active_depth"] = FAST_HISTORY_ZONE
    changes = {k: v for k, v in changes.items() if k not in keep}
    step = (scene.material.damping >= FAST_MIN_DAMPING
            and scene.dynamics.integrator == "algorithm2" and "dynamics.dt" not in keep)
    if step:
        try:
            tc = scene_collision_time(scene)
            drag_limit = DRAG_STEPS_STABLE * drag_step(scene)
        except ParameterError as exc:
            raise ParameterError(f"{_prefix(scene, changes, step)}: {exc}") from None
        # History springs vibrate faster than the normal contact (physics.spring_factor):
        # the same fraction of their period.
        dt = changes["dynamics.dt"] = tc / (FAST_STEP_DIVISOR * spring_factor(scene))
        stage = keep.get("dynamics.settle_time", FAST_SETTLE_TIME)
        if not 0.0 < dt <= stage:
            raise ParameterError(
                f"{_prefix(scene, changes, step)}: the step t_c/{FAST_STEP_DIVISOR:g} = "
                f"{dt:g} s is not in (0, {stage:g}] s, the settling time, for the Hertz "
                f"collision time t_c = {tc:g} s of eq. 23 of "
                f"{key_values(scene, collision_keys(scene))}")
        if dt > drag_limit:
            raise ParameterError(
                f"{_prefix(scene, changes, step)}: the step t_c/{FAST_STEP_DIVISOR:g} = "
                f"{dt:g} s is beyond 2 m_min / c_fluid = {drag_limit:g} s, the stability "
                "limit of the explicit drag term of eq. 4, for "
                f"{key_values(scene, ['particles.density', 'r_min', 'forces.drag'])}; "
                "lower forces.drag or run without --fast (dt = \"auto\" follows the drag)")
    try:
        return scene.replace(**changes, **keep)
    except ParameterError as exc:
        raise ParameterError(f"{_prefix(scene, changes, step)}: {exc}") from None


def _prefix(scene: SceneLike, changes: dict[str, Any], step: bool) -> str:
    """``with --fast (Scene.fast() changes KEY from OLD to NEW, ...)``: the fast settings
    that differ from the scene's own values."""
    dyn = scene.dynamics
    rule = f"t_c/{FAST_STEP_DIVISOR:g}"
    said = []
    for key, new in changes.items():
        name = key.split(".")[1]
        old = getattr(dyn, name)
        if old == new:
            continue
        if name == "skin":
            said.append(f"{key} from {old:g} to {new:g} r_max")
        elif name == "dt":
            was = f'"{old}"' if isinstance(old, str) else f"{old:g} s"
            said.append(f"{key} from {was} to {rule} = {new:g} s")
        else:
            said.append(f"{key} from {old:g} to {new:g} s")
    if step and "dynamics.dt" not in changes:
        said.append(f"dynamics.dt to {rule} (t_c the Hertz collision time of eq. 23)")
    what = ", ".join(said) if said else "nothing"
    return f"with --fast (Scene.fast() changes {what})"
