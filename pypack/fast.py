"""The "fast" settings of a scene, ``Scene.fast()`` (README, "Only what moves")."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .physics import scene_collision_time

if TYPE_CHECKING:                     # the Scene method imports this module
    from .scene import Scene


def fast_scene(scene: Scene) -> Scene:
    """The scene at the fast settings measured by workflows/accuracy: 0.7 s of settling per
    layer and, with damping xi >= 0.1 and Algorithm 2, dt = t_c / 3.2 (the paper's eq. 23).
    On the paper's 2D material phi and the coordination stay within the packs' scatter of
    the converged values, for about half the cost of the paper's settings."""
    changes: dict[str, Any] = {"dynamics.settle_time": 0.7}
    if scene.material.damping >= 0.1 and scene.dynamics.integrator == "algorithm2":
        changes["dynamics.dt"] = scene_collision_time(scene) / 3.2
    return scene.replace(**changes)
