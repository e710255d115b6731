"""The f2py boundary: the status table, the parameter slots, capacity overflow, refused
integrator codes."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from faults import terminal_sigint

from pypack import _core
from pypack.errors import ParameterError
from pypack.native.settle import (
    INTEGER_PARAMETERS,
    REAL_PARAMETERS,
    parameter_arrays,
    parameter_slots,
)
from pypack.native.status import Status

FORTRAN = Path(__file__).resolve().parents[1] / "fortran"
KINDS = FORTRAN / "pypack_kinds.f90"
PARAMS = FORTRAN / "pypack_params.f90"


def test_python_status_table_equals_the_fortran_one() -> None:
    source = KINDS.read_text()
    fortran = {name.upper(): int(code) for name, code in
               re.findall(r"integer, parameter :: status_(\w+)\s*=\s*(\d+)", source)}
    assert fortran == {s.name: s.value for s in Status}
    # ... and the compiled core returns exactly those codes, in the order of the enum.
    np.testing.assert_array_equal(_core.status_codes(), [s.value for s in Status])


def test_neighbour_pairs_reports_capacity_overflow_with_the_count() -> None:
    x = np.asfortranarray([[0.0, 0.015, 0.03], [0.0, 0.0, 0.0]])       # a touching row
    r = np.full(3, 0.01)
    _, npairs, status = _core.neighbour_pairs(x=x, r=r, cutoff=0.0, skin=1e-9,
                                              period=np.zeros(3), capacity=1)
    assert status == Status.CAPACITY
    assert npairs == 2                     # (1, 2) and (2, 3) overlap; 1 and 3 are 0.03 apart
    pairs, npairs, status = _core.neighbour_pairs(x=x, r=r, cutoff=0.0, skin=1e-9,
                                                  period=np.zeros(3), capacity=2)
    assert status == Status.OK and npairs == 2
    np.testing.assert_array_equal(pairs, [[1, 2], [2, 3]])


def test_rsa_layer_reports_capacity_overflow() -> None:
    x_old = np.asfortranarray([[0.5], [-1e6]])
    state = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    _, _, n_new, _, status = _core.rsa_layer(
        x_old=x_old, r_old=np.array([0.01]), box=np.array([1.0, 0.0, 0.0]),
        period=np.zeros(3), cylinder_radius=0.0, z_lo=0.0,
        z_hi=0.1, target=0.4 * 0.1, law=0, radius=0.01, mean=0.0, std=0.0, r_lo=0.0,
        r_hi=0.0, keep_radius=0, state=state, max_tries=1000, capacity=5)
    assert status == Status.CAPACITY and n_new == 5


def test_python_parameter_slots_equal_the_fortran_constants() -> None:
    source = PARAMS.read_text()
    constants = {f"{kind}_{name}": int(slot) for kind, name, slot in
                 re.findall(r"integer, parameter :: (rp|ip)_(\w+)\s*=\s*(\d+)", source)}
    slots = parameter_slots()
    assert {f"rp_{k}": v.start + 1 for k, v in slots.real.items()} | \
        {f"ip_{k}": v + 1 for k, v in slots.integer.items()} == constants
    assert set(slots.real) == set(REAL_PARAMETERS)
    assert set(slots.integer) == set(INTEGER_PARAMETERS)
    width = {k: v.stop - v.start for k, v in slots.real.items()}
    assert width == {k: 3 if k in ("box", "period", "vfluid") else 1 for k in REAL_PARAMETERS}
    n_real = int(re.search(r"n_real_params = (\d+)", source).group(1))
    n_int = int(re.search(r"n_int_params = (\d+)", source).group(1))
    assert (slots.n_real, slots.n_int) == (n_real, n_int) == \
        (sum(width.values()), len(INTEGER_PARAMETERS))


def test_parameter_arrays_are_filled_by_name_and_refuse_missing_or_unknown_names() -> None:
    real, integer = _settle_parameters(0)
    rpar, ipar = parameter_arrays(real, integer)
    slots = parameter_slots()
    assert rpar[slots.real["young"]] == 1e8 and rpar[slots.real["dt"]] == 1e-5
    np.testing.assert_array_equal(rpar[slots.real["box"]], [1.0, 0.0, 0.0])
    assert ipar[slots.integer["nsteps"]] == 10 and ipar.dtype == np.intc
    with pytest.raises(ParameterError, match=r"missing \['young'\], unknown \['yuong'\]"):
        parameter_arrays({k: v for k, v in real.items() if k != "young"} | {"yuong": 1e8},
                         integer)
    with pytest.raises(ParameterError, match=r"missing \['nsteps'\]"):
        parameter_arrays(real, {k: v for k, v in integer.items() if k != "nsteps"})
    with pytest.raises(ParameterError, match="box takes 3 values, got 2"):
        parameter_arrays(real | {"box": [1.0, 0.0]}, integer)
    with pytest.raises(ParameterError, match="nsteps must be an integer >= "):
        parameter_arrays(real, integer | {"nsteps": 2.5})
    with pytest.raises(ParameterError, match=f"nsteps must be an integer <= {2**31 - 1}"):
        parameter_arrays(real, integer | {"nsteps": 2**31})


def _settle_parameters(integrator: int) -> tuple[dict, dict]:
    """The named parameters of a small 2D stage (two discs on the floor, no friction)."""
    real = {"box": [1.0, 0.0, 0.0], "period": np.zeros(3), "cylinder_radius": 0.0,
            "density": 1000.0, "young": 1e8, "poisson": 0.25, "young_wall": 1e8,
            "poisson_wall": 0.25, "damping": 0.1, "friction": 0.0, "wall_friction": 0.0,
            "gravity": 2.0, "drag": 0.0, "vfluid": np.zeros(3), "alpha1": 0.0, "beta1": 0.0,
            "alpha2": 0.0, "beta2": 0.0, "cutoff": 0.0, "dt": 1e-5, "skin": 0.002,
            "max_overlap": 0.1, "ke_stop": 0.0, "tangential_damping": 1.0,
            "rolling_stiffness": 0.0, "rolling_damping": 0.0, "rolling_friction": 0.0}
    integer = {"nsteps": 10, "check_every": 0, "nthreads": 1, "integrator": integrator,
               "n_held": 0, "ke_stop_from": 0, "tangential": 0, "rolling": 0}
    return real, integer


def _settle_args(integrator: int, **integers: int) -> dict:
    """Keyword arguments of ``_core.settle`` for that stage; ``integers`` replace some of
    its integer parameters by name."""
    real, integer = _settle_parameters(integrator)
    rpar, ipar = parameter_arrays(real, integer | integers)
    n = 2
    return dict(x=np.asfortranarray([[0.1, 0.3], [0.1, 0.1]]), v=np.zeros((2, n), order="F"),
                w=np.zeros((1, 0), order="F"), r=np.full(n, 0.01), rpar=rpar, ipar=ipar,
                nke=2, progress=lambda steps: 0,
                history_pairs=np.zeros((2, 1), dtype=np.intc, order="F"),
                history_in=np.zeros((4, 1), order="F"), nh=0, capacity=1)


def test_settle_refuses_parameter_arrays_of_another_length() -> None:
    args = _settle_args(0)
    for key in ("rpar", "ipar"):
        short = args | {key: args[key][:-1]}
        assert _core.settle(**short)[-1] == Status.INVALID_INPUT


def test_unknown_integrator_code_is_refused_not_run() -> None:
    for code in (0, 1):
        assert _core.settle(**_settle_args(code))[-1] == Status.OK
    args = _settle_args(7)
    x0 = args["x"].copy()
    steps, *_, status = _core.settle(**args)
    assert status == Status.UNSUPPORTED and steps == 0
    np.testing.assert_array_equal(args["x"], x0)


def test_progress_callback_is_asked_every_check_every_steps_and_can_stop() -> None:
    asked: list[int] = []

    def progress(steps: int) -> int:
        asked.append(steps)
        return 1 if steps >= 6 else 0

    args = _settle_args(0, nsteps=10, check_every=3) | {"progress": progress}
    steps, *_, status = _core.settle(**args)
    assert asked == [3, 6]
    assert status == Status.INTERRUPTED and steps == 6


def test_ctrl_c_ends_a_long_stage_within_a_second(tmp_path) -> None:
    """A real SIGINT to a process running one long settling stage in the core."""
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "long_stage.py"
    script.write_text(
        "import sys, time, numpy as np, pypack\n"
        "s = pypack.Scene.from_dict({'domain': {'dimension': 2, 'length': 1.0, 'height': 0.5},"
        " 'dynamics': {'settle_time': 1.0e4, 'dt': 1e-4}})\n"
        "x = np.column_stack([np.linspace(0.02, 0.98, 40), np.full(40, 0.2)])\n"
        "print('running', flush=True)\n"
        "t0 = time.perf_counter()\n"
        "try:\n"
        "    pypack.simulate(x, np.zeros_like(x), np.full(40, 0.01), s, 1.0e4)\n"
        "except KeyboardInterrupt as exc:\n"
        "    print('interrupted', exc, flush=True)\n"
        "    sys.exit(130)\n")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                            preexec_fn=terminal_sigint)
    try:
        assert proc.stdout.readline().strip() == "running"
        time.sleep(1.5)                       # well inside the 1e8-step stage
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        elapsed = time.perf_counter() - sent
    finally:
        proc.kill()
    assert proc.returncode == 130, out
    assert "interrupted in the compiled core after" in out
    assert elapsed < 3.0          # ~0.1 s of stepping between two checks, plus exit


def test_simulate_inputs_name_what_is_wrong_and_take_numpy_scalars() -> None:
    import pypack

    scene = pypack.Scene.from_dict({"domain": {"dimension": 2, "length": 0.4, "height": 0.2}})
    x = np.array([[0.1, 0.1], [0.3, 0.1]])
    args = {"positions": x, "velocities": np.zeros_like(x), "radii": np.full(2, 0.01),
            "scene": scene, "duration": 0.01}
    with pytest.raises(pypack.ParameterError, match="positions must be real numbers"):
        pypack.simulate(**(args | {"positions": x + 0j}))
    with pytest.raises(pypack.ParameterError, match=r"spins must have shape \(2,\) in 2D"):
        pypack.simulate(**args, spins=np.zeros((2, 2)))
    with pytest.raises(pypack.ParameterError, match="threads must be an integer >= 1"):
        pypack.simulate(**args, threads=np.int64(0))
    state = pypack.simulate(**(args | {"duration": np.float32(0.01)}), threads=np.int64(1))
    assert state.info["steps"] == 100 and state.info["threads"] == 1


def test_ctrl_c_with_the_callers_own_raising_handler_leaves_the_core_cleanly(tmp_path) -> None:
    """A caller's SIGINT handler that raises (a study's second Ctrl-C) is run inside the
    core's progress callback; its exception comes out of simulate as itself, with no
    call-back failure from f2py."""
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "own_handler.py"
    script.write_text(
        "import signal, sys, numpy as np, pypack\n"
        "class Mine(Exception): pass\n"
        "def handler(signum, frame): raise Mine('second Ctrl-C')\n"
        "signal.signal(signal.SIGINT, handler)\n"
        "s = pypack.Scene.from_dict({'domain': {'dimension': 2, 'length': 1.0, 'height': 0.5},"
        " 'dynamics': {'settle_time': 1.0e4, 'dt': 1e-4}})\n"
        "x = np.column_stack([np.linspace(0.02, 0.98, 40), np.full(40, 0.2)])\n"
        "print('running', flush=True)\n"
        "try:\n"
        "    pypack.simulate(x, np.zeros_like(x), np.full(40, 0.01), s, 1.0e4)\n"
        "except Mine as exc:\n"
        "    print('caught', exc, flush=True)\n"
        "    sys.exit(3)\n")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=terminal_sigint)
    try:
        assert proc.stdout.readline().strip() == "running"
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 3, (out, err)
    assert "caught second Ctrl-C" in out
    assert "Call-back" not in err and "capi_return" not in err
