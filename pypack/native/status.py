"""The compiled core's status codes and integrator codes; a status as an exception."""

from __future__ import annotations

import enum

from ..errors import ParameterError, RSASaturationError, UnstableStepError
from ..scene.container import Scene
from ..scene.physics import hertz_step


class Status(enum.IntEnum):
    """Status codes of the compiled core (fortran/pypack_kinds.f90 holds the same table;
    tests/test_core_api.py checks that the two agree)."""

    OK = 0
    NONFINITE = 1          #: a position or velocity became NaN/Inf
    OVERLAP = 2            #: an overlap passed dynamics.max_overlap: the step is too large
    RSA_SATURATED = 3      #: RSA found no free place in layers.max_tries tries
    INVALID_INPUT = 4      #: sizes, radii or scalars out of range
    UNSUPPORTED = 5        #: a requested scheme is not implemented
    CAPACITY = 6           #: an output buffer is too small: grow it and call again
    INTERRUPTED = 7        #: the progress callback asked to stop (Ctrl-C)


#: dynamics.integrator -> the core's integrator code (fortran/pypack_params.f90).
INTEGRATORS = {"algorithm2": 0, "forward-euler": 1}


def raise_for_status(status: int, scene: Scene, dt: float, steps: int,
                     max_overlap: float) -> None:
    """Turn a core status into an exception a user understands."""
    if status == Status.OK:
        return
    if status == Status.OVERLAP and steps == 0:
        raise ParameterError(
            f"positions: the initial configuration already overlaps (a pair, or a particle "
            f"across a wall) by {max_overlap:.3g} of the smaller radius, beyond "
            f"dynamics.max_overlap = {scene.dynamics.max_overlap:g}")
    if status in (Status.NONFINITE, Status.OVERLAP):
        what = ("the state became non-finite (NaN/Inf)" if status == Status.NONFINITE else
                f"an overlap reached {max_overlap:.3g} of the smaller radius "
                f"(bound dynamics.max_overlap = {scene.dynamics.max_overlap:g})")
        try:
            step = hertz_step(scene)
        except ParameterError:
            step = None
        if step is not None and dt <= step and status == Status.OVERLAP:
            # The step already resolves a collision: the overlap comes from the impacts
            # or the load, and a smaller step would fail the same way.
            raise UnstableStepError(
                f"after {steps} steps at dt = {dt:.3e} s {what}, although dt is within the "
                f"Hertz step t_c/5 = {step:.3e} s of the paper's eq. 23: the impacts or the "
                "load press the contacts deeper than the bound; raise material.young, lower "
                "the drop (layers.thickness) or the load (forces.gravity, particles.density),"
                " or allow more overlap (dynamics.max_overlap)")
        advice = (f"the Hertz step t_c/5 of the paper's eq. 23 is {step:.3e} s" if step
                  else "the Hertz step t_c/5 of the paper's eq. 23 needs gravity and a layer")
        raise UnstableStepError(
            f"unstable time step: after {steps} steps at dt = {dt:.3e} s {what}; {advice}; "
            'use a smaller dynamics.dt or dt = "auto"')
    if status == Status.RSA_SATURATED:
        raise RSASaturationError("random sequential addition saturated")
    if status == Status.UNSUPPORTED:
        raise ParameterError(
            f"dynamics.integrator = {scene.dynamics.integrator!r} is not supported by the "
            "compiled core; use one of " + ", ".join(repr(k) for k in INTEGRATORS))
    name = Status(status).name if status in Status._value2member_map_ else str(status)
    raise ParameterError(f"the compiled core rejected its input (status {name})")
