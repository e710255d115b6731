"""The "fast" settings of a scene, ``Scene.fast()`` (README, "Only what moves").

Measured on the paper's four examples, rotations on and off (workflows/fast,
workflows/active_zone):

- the step: with damping xi >= 0.1 and Algorithm 2, dt = t_c / 3.2 (the paper's eq. 23
  for the smallest particles), just inside the stable t_c / 3;
- the stage: 0.5 s of settling per layer, not the paper's 1 s (a layer falls through
  its slab in sqrt(2 h0 / g) = 0.32 s; the whole bed is integrated again at the next
  layer, so what a short stage leaves moving goes on settling there), except for the
  layer that completes the bed, which settles for the paper's 1 s: cut at 0.5 s it is
  still moving, and phi below H_d came out up to 0.01 low;
- the Verlet skin: 0.4 r_max instead of 0.2 (a falling layer rebuilds the neighbour
  list every ~20 steps at 0.2; the list holds every contact at any skin, so this changes
  the cost, not the physics);
- no active zone and no early stage end: a zone of 4 largest diameters lowers phi by
  0.01-0.02 (the bed creeps down to the floor at every stage), and a kinetic-energy
  bound that leaves less than 0.01 d of motion ends no stage before its last 10 %.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .physics import scene_collision_time

if TYPE_CHECKING:                     # the Scene method imports this module
    from .scene import Scene

#: Simulated settling time per layer at the fast settings, s.
FAST_SETTLE_TIME = 0.5
#: Settling time of the layer that completes the bed, s (the paper's per-layer time).
FAST_FINAL_SETTLE_TIME = 1.0
#: Verlet skin at the fast settings, in largest radii.
FAST_SKIN = 0.4
#: dt = t_c / this, with damping >= FAST_MIN_DAMPING and Algorithm 2.
FAST_STEP_DIVISOR = 3.2
FAST_MIN_DAMPING = 0.1


def fast_scene(scene: Scene) -> Scene:
    """The scene at the fast settings (module docstring); its other keys unchanged."""
    changes: dict[str, Any] = {"dynamics.settle_time": FAST_SETTLE_TIME,
                               "dynamics.final_settle_time": FAST_FINAL_SETTLE_TIME,
                               "dynamics.skin": FAST_SKIN}
    if (scene.material.damping >= FAST_MIN_DAMPING
            and scene.dynamics.integrator == "algorithm2"):
        changes["dynamics.dt"] = scene_collision_time(scene) / FAST_STEP_DIVISOR
    return scene.replace(**changes)
