"""The f2py boundary: the status table, capacity overflow, refused integrator codes."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from pypack import _core
from pypack.core import Status

KINDS = Path(__file__).resolve().parents[1] / "fortran" / "pypack_kinds.f90"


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
    _, npairs, status = _core.neighbour_pairs(x=x, r=r, cutoff=0.0, skin=1e-9, capacity=1)
    assert status == Status.CAPACITY
    assert npairs == 2                     # (1, 2) and (2, 3) overlap; 1 and 3 are 0.03 apart
    pairs, npairs, status = _core.neighbour_pairs(x=x, r=r, cutoff=0.0, skin=1e-9, capacity=2)
    assert status == Status.OK and npairs == 2
    np.testing.assert_array_equal(pairs, [[1, 2], [2, 3]])


def test_rsa_layer_reports_capacity_overflow() -> None:
    x_old = np.asfortranarray([[0.5], [-1e6]])
    state = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    _, _, n_new, _, status = _core.rsa_layer(
        x_old=x_old, r_old=np.array([0.01]), box=np.array([1.0, 0.0, 0.0]), z_lo=0.0,
        z_hi=0.1, target=0.4 * 0.1, law=0, radius=0.01, mean=0.0, std=0.0, r_lo=0.0,
        r_hi=0.0, keep_radius=0, state=state, max_tries=1000, capacity=5)
    assert status == Status.CAPACITY and n_new == 5


def _settle_args(integrator: int) -> dict:
    n = 2
    return dict(x=np.asfortranarray([[0.1, 0.3], [0.1, 0.1]]), v=np.zeros((2, n), order="F"),
                w=np.zeros((1, 0), order="F"), r=np.full(n, 0.01), box=np.array([1.0, 0, 0]),
                density=1000.0, young=1e8, poisson=0.25, young_wall=1e8, poisson_wall=0.25,
                damping=0.1, friction=0.0, wall_friction=0.0, gravity=2.0, drag=0.0,
                vfluid=np.zeros(3), alpha1=0.0, beta1=0.0, alpha2=0.0, beta2=0.0, cutoff=0.0,
                dt=1e-5, skin=0.002, max_overlap_bound=0.1, ke_stop=0.0, ke_stop_from=0,
                integrator=integrator, nthreads=1, nsteps=10, nke=2)


def test_unknown_integrator_code_is_refused_not_run() -> None:
    for code in (0, 1):
        assert _core.settle(**_settle_args(code))[-1] == Status.OK
    args = _settle_args(7)
    x0 = args["x"].copy()
    steps, *_, status = _core.settle(**args)
    assert status == Status.UNSUPPORTED and steps == 0
    np.testing.assert_array_equal(args["x"], x0)
