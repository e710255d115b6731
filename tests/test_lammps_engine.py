"""The LAMMPS engine (``generate(scene, engine="lammps")``, ``pypack pack --engine
lammps``, on one rank and under ``mpiexec -n 2``): the law LAMMPS is given against Hertz's
static overlaps, whole packs against pypack's own independent checks, the refusals, the
missing-module error, and a batch system's signals on a two-rank run."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import pypack
from pypack.errors import ParameterError
from pypack.scene.physics import effective_modulus, masses
from pypack.testing.checks import check_pack

HAS_LAMMPS = __import__("importlib").util.find_spec("lammps") is not None
HAS_MPI4PY = __import__("importlib").util.find_spec("mpi4py") is not None
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent))
needs_lammps = pytest.mark.skipif(not HAS_LAMMPS, reason='LAMMPS is not installed: pip '
                                  'install "pypack[lammps]" (workflows/engines records runs)')
needs_ranks = pytest.mark.skipif(not (HAS_LAMMPS and HAS_MPI4PY and MPIEXEC),
                                 reason="LAMMPS, mpi4py or mpiexec is not installed: pip "
                                        'install "pypack[lammps]"')

SMALL = {"domain": {"dimension": 3, "length": 0.2, "width": 0.2, "height": 0.08},
         "particles": {"radius": 0.01},
         "layers": {"thickness": 0.06, "density": 0.25}}


def small(**changes: object) -> pypack.Scene:
    return pypack.Scene.from_dict(SMALL).replace(**changes)


def run_cli(args: list[str], ranks: int | None = None, timeout: float = 240.0,
            cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "pypack", *args]
    if ranks is not None:
        command = [MPIEXEC or "mpiexec", "-n", str(ranks), *command]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})


# ------------------------------------------------------------------- the law LAMMPS runs

def _settle_column(scene: pypack.Scene, count: int, duration: float) -> np.ndarray:
    """``count`` spheres stacked on the floor at x = y = the floor's middle, settled in
    LAMMPS by the engine's own stage; their final vertical positions."""
    from pypack.peer.stages import LammpsStages, write_layer

    r = scene.particles.radius
    dim = scene.domain.dimension
    middle = [0.5 * v for v in scene.domain.lateral] if not scene.domain.cylinder else [0.0, 0.0]
    x = np.array([[*middle, r * (1.0 + 2.02 * k)] for k in range(count)])[:, :dim] \
        if dim == 3 else np.array([[middle[0], r * (1.0 + 2.02 * k)] for k in range(count)])
    stages = LammpsStages(scene)
    try:
        folder = Path(os.environ.get("TMPDIR", "/tmp"))
        path = folder / f"pypack-column-{os.getpid()}.data"
        write_layer(str(path), x, np.full(count, r), scene)
        out = stages.settle(str(path), count, duration)
        path.unlink()
    finally:
        stages.close()
    assert np.allclose(out.positions[:, :dim - 1], x[:, :dim - 1], atol=1e-12)
    return out.positions[:, dim - 1]


@needs_lammps
@pytest.mark.parametrize("where", ["box", "cylinder", "periodic", "box2d"])
def test_a_column_at_rest_has_hertz_static_overlaps(where: str) -> None:
    """Two spheres stacked on the floor, settled by LAMMPS with the scene's law: the floor
    carries 2 m g and the pair m g, and each overlap is Hertz's static one, F = (4/3) E*
    sqrt(r*) delta^(3/2) (eq. 7), with E* of eq. 8 between the particles and for the
    walls (a wall modulus and Poisson ratio of their own), r* = r at the floor and r/2
    between the two, and m the sphere's mass in 2D too (docs/model.md §2)."""
    base = {"domain": {"dimension": 3, "length": 0.1, "width": 0.1, "height": 0.05},
            "particles": {"radius": 0.01, "density": 2500.0},
            "material": {"young": 2.0e7, "poisson": 0.3, "wall_young": 5.0e8,
                         "wall_poisson": 0.2, "damping": 0.3}}
    if where == "cylinder":
        base["domain"] = {"dimension": 3, "shape": "cylinder", "radius": 0.05, "height": 0.05}
    elif where == "periodic":
        base["domain"]["periodic"] = True
    elif where == "box2d":
        base["domain"] = {"dimension": 2, "length": 0.1, "height": 0.05}
    scene = pypack.Scene.from_dict(base)
    mat, r = scene.material, scene.particles.radius
    m = float(masses(np.array([r]), scene.particles.density)[0])
    w = m * scene.forces.gravity
    e_pair = effective_modulus(mat.young, mat.poisson, mat.young, mat.poisson)
    e_wall = effective_modulus(mat.young, mat.poisson, mat.wall_young, mat.wall_poisson)

    def overlap(force: float, rstar: float, estar: float) -> float:
        return (3.0 * force / (4.0 * estar * math.sqrt(rstar))) ** (2.0 / 3.0)

    z = _settle_column(scene, 2, duration=3.0)
    np.testing.assert_allclose(r - z[0], overlap(2.0 * w, r, e_wall), rtol=1e-5)
    np.testing.assert_allclose(2.0 * r - (z[1] - z[0]), overlap(w, 0.5 * r, e_pair),
                               rtol=1e-5)


@needs_lammps
def test_a_sphere_held_by_mindlin_friction_on_the_floor_has_the_no_slip_displacement() -> None:
    """A sphere on the floor, spins off, pushed sideways by the fluid drag c v_fluid
    (eq. 4) below mu F_n: LAMMPS's Mindlin wall spring holds it at the no-slip
    displacement F / (8 G* a), a = sqrt(r delta_n), with pypack's wall G*:
    1/G* = (2 - nu)/G + (2 - nu_w)/G_w (docs/model.md §2), here with a wall Poisson
    ratio far from the particle's, where LAMMPS's own wall G* would be 16 % off."""
    from pypack.peer.stages import LammpsStages, write_layer

    scene = pypack.Scene.from_dict({
        "domain": {"dimension": 3, "length": 0.1, "width": 0.1, "height": 0.05},
        "particles": {"radius": 0.01, "density": 2500.0},
        "material": {"young": 2.0e7, "poisson": 0.45, "wall_young": 2.0e7,
                     "wall_poisson": 0.0, "damping": 0.3, "tangential": "mindlin"},
        "forces": {"drag": 0.005, "fluid_velocity": [0.01, 0.0, 0.0]},
        "dynamics": {"rotations": False, "dt": "auto"}})
    mat, r = scene.material, scene.particles.radius
    weight = float(masses(np.array([r]), scene.particles.density)[0]) * scene.forces.gravity
    e_wall = effective_modulus(mat.young, mat.poisson, mat.wall_young, mat.wall_poisson)
    delta_n = (3.0 * weight / (4.0 * e_wall * math.sqrt(r))) ** (2.0 / 3.0)
    g, g_wall = mat.young / (2 * (1 + mat.poisson)), mat.wall_young / (2 * (1 + mat.wall_poisson))
    g_star = 1.0 / ((2 - mat.poisson) / g + (2 - mat.wall_poisson) / g_wall)
    push = scene.forces.drag * scene.forces.fluid_velocity[0]
    assert push < mat.friction * weight                      # it sticks
    stages = LammpsStages(scene)
    try:
        path = Path(os.environ.get("TMPDIR", "/tmp")) / f"pypack-mindlin-{os.getpid()}.data"
        write_layer(str(path), np.array([[0.05, 0.05, r]]), np.array([r]), scene)
        out = stages.settle(str(path), 1, 3.0)
        path.unlink()
    finally:
        stages.close()
    shift = out.positions[0, 0] - 0.05
    np.testing.assert_allclose(r - out.positions[0, 2], delta_n, rtol=1e-5)
    np.testing.assert_allclose(shift, push / (8.0 * g_star * math.sqrt(r * delta_n)),
                               rtol=1e-4)


# ------------------------------------------------------------------------ whole packs

def _read(path: Path) -> tuple[pypack.Pack, dict]:
    with xr.open_dataset(path) as ds:
        attrs = dict(ds.attrs)
    return pypack.Pack.from_netcdf(path), attrs


@needs_lammps
def test_the_engine_builds_a_checked_pack_on_one_rank(tmp_path: Path) -> None:
    """``pypack pack --engine lammps``: a pack that passes pypack's independent checks
    (inside the walls, overlaps below the bound by brute force, at rest, H_d reached),
    with every layer of pypack's RSA count, and the engine in the file's attributes."""
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(small().to_toml())
    out = run_cli(["pack", str(scene_path), "--engine", "lammps", "--seed", "3", "-o",
                   str(tmp_path / "p.nc")])
    assert out.returncode == 0, out.stderr
    assert "settled by LAMMPS" in out.stdout and "estimate:" not in out.stdout
    pack, attrs = _read(tmp_path / "p.nc")
    assert attrs["engine"] == "lammps" and pack.info["engine"] == "lammps"
    assert pack.info["ranks"] == 1 and pack.info["threads"] == 1
    assert check_pack(pack, phi_range=(0.45, 0.64)).problems == ()
    fortran = pypack.generate(small(), 3)
    assert fortran.info["engine"] == "fortran"
    assert set(pack.layers["added"]) == set(fortran.layers["added"]) == {144}


@needs_lammps
@pytest.mark.parametrize("where, law", [
    ("box2d", "sliding"), ("box2d", "mindlin"), ("box2d", "mindlin-sds"),
    ("periodic", "mindlin"), ("cylinder", "mindlin-sds"), ("cylinder", "sliding")])
def test_every_container_and_law_lammps_has_builds_a_checked_pack(where: str,
                                                                  law: str) -> None:
    """The engine in the API, each container, each tangential and rolling law: packs
    that pass pypack's independent checks (inside, overlaps, at rest, H_d)."""
    changes = {"sliding": {}, "mindlin": {"material.tangential": "mindlin"},
               "mindlin-sds": {"material.tangential": "mindlin", "material.rolling": "sds",
                               "material.rolling_stiffness": 100.0,
                               "material.rolling_friction": 0.1}}[law]
    base = {"box2d": {"domain": {"dimension": 2, "length": 0.5, "height": 0.1},
                      "particles": {"radius": 0.01}},
            "periodic": {**SMALL, "domain": {**SMALL["domain"], "periodic": True}},
            "cylinder": {**SMALL, "domain": {"dimension": 3, "shape": "cylinder",
                                             "radius": 0.12, "height": 0.06}}}[where]
    scene = pypack.Scene.from_dict(base).replace(**changes, **{"dynamics.dt": "auto"})
    pack = pypack.generate(scene, 2, engine="lammps")
    assert pack.info["engine"] == "lammps" and pack.scene == scene
    assert check_pack(pack, loose_ok=True).problems == ()


@needs_ranks
def test_two_ranks_under_mpiexec_build_the_same_kind_of_pack(tmp_path: Path) -> None:
    """``mpiexec -n 2 python -m pypack pack ... --engine lammps``: one file, written by
    rank 0, recording 2 ranks; the pack passes the same checks; its first layer is the
    one rank 0's RSA placed, so its size equals the one-rank run's."""
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(small().to_toml())
    out = run_cli(["pack", str(scene_path), "--engine", "lammps", "--seed", "3", "-o",
                   str(tmp_path / "p2.nc")], ranks=2)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.count("wrote") == 1          # rank 1 prints nothing
    pack, attrs = _read(tmp_path / "p2.nc")
    assert attrs["engine"] == "lammps" and pack.info["ranks"] == 2
    assert check_pack(pack, phi_range=(0.45, 0.64)).problems == ()
    one_rank = pypack.generate(small(), 3, engine="lammps")
    assert pack.layers["added"][0] == one_rank.layers["added"][0] == 144
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p2.nc", "scene.toml"]


@needs_ranks
def test_a_leader_error_ends_every_rank(tmp_path: Path) -> None:
    """An error on rank 0 in the middle of a pack (the layer bound) ends the followers
    too: the API under mpiexec returns on every rank in bounded time."""
    script = tmp_path / "run.py"
    script.write_text(    # each rank its own file: mpiexec interleaves the ranks' output
        "import pathlib, pypack\n"
        "from pypack.peer.runtime import rank_of, world\n"
        "said = pathlib.Path(__file__).with_name(f'rank{rank_of(world())}.txt')\n"
        f"scene = pypack.Scene.from_toml({str(tmp_path / 'scene.toml')!r})\n"
        "try:\n"
        "    pack = pypack.generate(scene, 1, engine='lammps', max_layers=1)\n"
        "except pypack.PypackError as exc:\n"
        "    said.write_text(f'raised {exc}')\n"
        "else:\n"
        "    said.write_text(f'returned {pack}')\n")
    (tmp_path / "scene.toml").write_text(small().to_toml())
    out = subprocess.run([MPIEXEC or "mpiexec", "-n", "2", sys.executable, str(script)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "rank0.txt").read_text().startswith(
        "raised the pack did not reach domain.height")
    assert (tmp_path / "rank1.txt").read_text() == "returned None"


def _start_long_run(tmp_path: Path) -> tuple[subprocess.Popen[str], Path]:
    scene_path = tmp_path / "long.toml"
    scene_path.write_text(small(**{"domain.height": 1.0}).to_toml())
    proc = subprocess.Popen([MPIEXEC or "mpiexec", "-n", "2", sys.executable, "-m", "pypack",
                             "pack", str(scene_path), "--engine", "lammps", "-o",
                             str(tmp_path / "p.nc")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(5.0)
    assert proc.poll() is None
    return proc, scene_path


def _finish(proc: subprocess.Popen[str], scene_path: Path) -> str:
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    left = subprocess.run(["pgrep", "-f", str(scene_path)], capture_output=True, text=True)
    assert left.stdout.strip() == "", "a rank is still running"
    return err


@needs_ranks
@pytest.mark.parametrize("group", [False, True], ids=["to-mpiexec", "to-every-rank"])
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_stop_signal_under_mpiexec_ends_every_rank_and_writes_nothing(
        tmp_path: Path, sig: int, group: bool) -> None:
    """SIGTERM or SIGINT to ``mpiexec`` (which passes it on to the ranks), or to every
    process of the run at once (as Slurm's scancel does): one line, exit 128 + the
    signal, no pack file, no part file, no lock, and no rank left running."""
    proc, scene_path = _start_long_run(tmp_path)
    os.killpg(proc.pid, sig) if group else os.kill(proc.pid, sig)
    err = _finish(proc, scene_path)
    assert proc.returncode == 128 + sig, err
    assert err.strip().splitlines()[-1].startswith("pypack: interrupted"), err
    assert "nothing was written" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]


@needs_ranks
def test_a_hangup_of_mpiexec_loses_no_data_and_the_next_run_goes_on(tmp_path: Path) -> None:
    """SIGHUP kills ``mpiexec`` itself (its own default), and it takes the ranks down
    with it: no pack file and no rank left; the lock it leaves is taken over by the next
    run, which writes its pack."""
    proc, scene_path = _start_long_run(tmp_path)
    rank0 = json.loads((tmp_path / "p.nc.lock").read_text())["pid"]
    os.kill(proc.pid, signal.SIGHUP)
    _finish(proc, scene_path)
    assert proc.returncode in (-signal.SIGHUP, 128 + signal.SIGHUP)
    assert not (tmp_path / "p.nc").exists()
    assert set(p.name for p in tmp_path.iterdir()) <= {"long.toml", "p.nc.lock"}
    import psutil

    deadline = time.monotonic() + 10.0        # rank 0 has gone, or is a zombie
    while psutil.pid_exists(rank0) and time.monotonic() < deadline:
        try:
            if psutil.Process(rank0).status() == psutil.STATUS_ZOMBIE:
                break
        except psutil.Error:
            break
        time.sleep(0.05)
    scene_path.write_text(small().to_toml())
    out = run_cli(["pack", str(scene_path), "--engine", "lammps", "-o",
                   str(tmp_path / "p.nc")], ranks=2)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "p.nc").is_file()
    import tempfile

    from pypack.peer.stages import FOLDER_PREFIX

    left = list(Path(tempfile.gettempdir()).glob(f"{FOLDER_PREFIX}{rank0}-*"))
    assert left == [], "the killed run's layer folder was not removed"


#: A bed whose stages take seconds on two ranks (2292 spheres a layer, 1 s of settling).
WIDE = {"domain.length": 0.8, "domain.width": 0.8, "domain.height": 1.0}


@needs_ranks
def test_a_stop_signal_to_rank_0_alone_ends_a_long_stage_within_a_chunk(
        tmp_path: Path) -> None:
    """SIGTERM to rank 0 only, in the middle of a stage of several seconds: the stage
    ends after its current chunk (about 0.5 s), every rank leaves the protocol together,
    and the run exits 143 with one line, no file, no rank left."""
    scene_path = tmp_path / "wide.toml"
    scene_path.write_text(small(**WIDE).to_toml())
    out = tmp_path / "p.nc"
    proc = subprocess.Popen([MPIEXEC or "mpiexec", "-n", "2", sys.executable, "-m", "pypack",
                             "pack", str(scene_path), "--engine", "lammps", "-v", "-o",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        assert proc.stdout is not None
        for line in proc.stdout:                  # the first stage has ended
            if line.startswith("layer 1:"):
                break
        time.sleep(1.0)                           # inside the second stage
        rank0 = json.loads((tmp_path / "p.nc.lock").read_text())["pid"]
        t0 = time.monotonic()
        os.kill(rank0, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "pypack: interrupted by SIGTERM; nothing was written"
    assert took < 5.0, took
    assert sorted(p.name for p in tmp_path.iterdir()) == ["wide.toml"]
    left = subprocess.run(["pgrep", "-f", str(scene_path)], capture_output=True, text=True)
    assert left.stdout.strip() == ""


@needs_ranks
@pytest.mark.parametrize("target", ["to-rank-0", "to-a-follower", "to-every-process"])
def test_an_interrupt_mid_stage_ends_every_rank_of_an_api_run(tmp_path: Path,
                                                              target: str) -> None:
    """From Python under mpiexec, Ctrl-C's KeyboardInterrupt in the middle of a stage,
    on rank 0 alone, on a follower alone, or on every process (mpiexec passes it on to
    every rank as well): the stage ends on every rank after its chunk, rank 0 raises it
    once every rank has left the stage (a follower's as its own), a follower that got it
    raises it when the pack has ended, and every rank returns (none waits in a
    collective call for ever)."""
    (tmp_path / "wide.toml").write_text(small(**WIDE).to_toml())
    script = tmp_path / "run.py"
    script.write_text(
        "import os, sys, pypack\n"
        "from pypack.peer.runtime import rank_of, world\n"
        "def say(line):     # one write per line: mpiexec interleaves the ranks' writes\n"
        "    sys.stdout.write(line + '\\n')\n"
        "    sys.stdout.flush()\n"
        "rank = rank_of(world())\n"
        "say(f'pid {rank} {os.getpid()}')\n"
        f"scene = pypack.Scene.from_toml({str(tmp_path / 'wide.toml')!r})\n"
        "def hook(stage):\n"
        "    say(f'stage {stage.stage} {os.getpid()}')\n"
        "try:\n"
        "    pack = pypack.generate(scene, 1, engine='lammps', on_stage=hook)\n"
        "except KeyboardInterrupt:\n"
        "    say(f'rank {rank} interrupted')\n"
        "else:\n"
        "    say(f'rank {rank} returned {pack}')\n")
    proc = subprocess.Popen([MPIEXEC or "mpiexec", "-n", "2", sys.executable, str(script)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        assert proc.stdout is not None
        pids = {}
        while True:                      # both ranks' pids, then the first stage's end
            words = proc.stdout.readline().split()
            assert words, "the run ended before its first stage"
            if words[0] == "pid":
                pids[int(words[1])] = int(words[2])
            elif words[0] == "stage" and len(pids) == 2:
                break
        time.sleep(1.0)
        if target == "to-every-process":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(pids[0 if target == "to-rank-0" else 1], signal.SIGINT)
        rest, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, err
    assert "rank 0 interrupted" in rest, rest
    follower = "rank 1 returned None" if target == "to-rank-0" else "rank 1 interrupted"
    assert follower in rest, rest


def _run_leader(tmp_path: Path, body: str, ranks: int = 2,
                timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """A script under ``mpiexec -n ranks`` whose rank 0 drives the engine's
    :class:`~pypack.peer.stages.Leader` by hand (``leader`` open in ``body``) while the
    other ranks follow."""
    script = tmp_path / "leader.py"
    script.write_text(
        "import sys\nimport numpy as np\nimport pypack\n"
        "from pypack.peer.runtime import rank_of, world\n"
        "from pypack.peer.stages import Leader, follow\n"
        "comm = world()\n"
        f"scene = pypack.Scene.from_toml({str(tmp_path / 'scene.toml')!r})\n"
        "if rank_of(comm) > 0:\n"
        "    sys.exit(follow(comm, 'one'))\n"
        "leader = Leader(scene, comm)\n"
        "leader.open()\n"
        "try:\n" + "".join(f"    {line}\n" for line in body.splitlines()) +
        "finally:\n"
        "    leader.close()\n")
    return subprocess.run([MPIEXEC or "mpiexec", "-n", str(ranks), sys.executable,
                           str(script)], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})


@needs_ranks
def test_a_rank_whose_part_of_the_floor_is_empty_still_settles_and_gathers(
        tmp_path: Path) -> None:
    """Four spheres in one corner of the floor, two ranks (LAMMPS splits the floor in
    halves, along x or y): one rank owns no atom, and the bed still comes back whole
    to rank 0, each sphere resting on the floor (z = r up to its Hertz overlap)."""
    (tmp_path / "scene.toml").write_text(small().to_toml())
    out = _run_leader(tmp_path, (
        "r = np.full(4, 0.01)\n"
        "x = np.array([[0.015, 0.015, 0.01], [0.04, 0.015, 0.01], [0.015, 0.04, 0.01],\n"
        "              [0.04, 0.04, 0.01]])\n"
        "bed = leader.settle(x, r, 0.02)\n"
        "print('bed', bed.positions.shape, float(np.max(np.abs(bed.positions[:, :2] -\n"
        "      x[:, :2]))), float(np.max(np.abs(bed.positions[:, 2] - r))))"))
    assert out.returncode == 0, out.stderr
    line = next(t for t in out.stdout.splitlines() if t.startswith("bed"))
    assert line.startswith("bed (4, 3)"), out.stdout
    lateral, vertical = (float(v) for v in line.split()[-2:])
    assert lateral < 1e-12, line              # apart, on a flat floor: no lateral force
    # on the floor they settle from touching to the static Hertz overlap, with a bounce
    # of about the same size: far below r / 100
    assert vertical < 1e-2 * 0.01, line


@needs_ranks
def test_a_follower_that_cannot_start_lammps_ends_the_run_with_one_line(
        tmp_path: Path) -> None:
    """A node whose Python has no LAMMPS module (rank 1 here, through mpiexec's
    per-executable environment): every rank learns it before LAMMPS starts, rank 0
    says which rank and why in one line, and no rank is left waiting."""
    fake = tmp_path / "site" / "lammps"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('no LAMMPS here')\n")
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(small().to_toml())
    command = [sys.executable, "-m", "pypack", "pack", str(scene_path), "--engine",
               "lammps", "-o", str(tmp_path / "p.nc")]
    broken = os.pathsep.join([str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")])
    out = subprocess.run([MPIEXEC or "mpiexec", "-n", "1", *command, ":", "-n", "1",
                          "-env", "PYTHONPATH", broken, *command], capture_output=True,
                         text=True, timeout=120, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("pypack: error: LAMMPS cannot start on MPI rank 1:"), lines[0]
    assert 'pip install "pypack[lammps]"' in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.toml", "site"]


@needs_lammps
def test_periodic_positions_come_back_wrapped_into_the_cell() -> None:
    """A sphere that crosses the periodic seam within a stage by less than half the
    skin (0.1 r at the default dynamics.skin = 0.2), so that LAMMPS rebuilds no list and
    does not wrap it itself: its position comes back in [0, L), a period less than the
    straight-line x0 + v t."""
    from pypack.peer.stages import LammpsStages, write_layer

    scene = small(**{"domain.periodic": True, "forces.drag": 0.0})
    length, r = 0.2, 0.01
    stages = LammpsStages(scene)
    try:
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "one.data")
            write_layer(path, np.array([[length - 0.02 * r, 0.1, 0.05]]), np.array([r]),
                        scene)
            stages.settle(path, 1, 1e-5)
        stages.lmp.command("velocity all set 1.0 0.0 0.0")
        out = stages.settle(None, 0, 0.0005)           # 0.05 r along x in free flight
    finally:
        stages.close()
    assert out is not None
    x = out.positions[0, 0]
    assert 0.0 <= x < length
    travelled = 1.0 * out.info["steps"] * stages.dt     # no drag: no force along x
    assert x == pytest.approx(length - 0.02 * r + travelled - length, abs=1e-12)


# ----------------------------------------------------------------------- refusals

@pytest.mark.parametrize("changes, key", [
    ({"forces.nearfield.alpha1": 1e-3, "forces.nearfield.beta1": 100.0,
      "forces.nearfield.cutoff": 0.005}, "forces.nearfield"),
    ({"dynamics.integrator": "forward-euler", "dynamics.dt": 1e-5}, "dynamics.integrator"),
    ({"dynamics.active_depth": 4.0}, "dynamics.active_depth"),
    ({"dynamics.ke_stop": 1e-9}, "dynamics.ke_stop"),
    ({"dynamics.settled_energy": 1e-3}, "dynamics.settled_energy"),
    ({"material.damping": 0.95}, "material.damping"),
    ({"material.damping": 0.0}, "material.damping"),
])
def test_what_lammps_lacks_is_refused_naming_the_key(changes: dict, key: str) -> None:
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")) as info:
        pypack.generate(small(**changes), 1, engine="lammps")
    assert "\n" not in str(info.value)


def test_an_unknown_engine_and_threads_are_refused() -> None:
    with pytest.raises(ParameterError, match="engine must be one of fortran, lammps"):
        pypack.generate(small(), 1, engine="yade")
    if HAS_LAMMPS:
        with pytest.raises(ParameterError, match="threads = 2 with engine"):
            pypack.generate(small(), 1, engine="lammps", threads=2)


def test_without_lammps_the_error_says_how_to_install_it(tmp_path: Path) -> None:
    """A Python where ``import lammps`` fails: one line naming the extra to install."""
    fake = tmp_path / "site" / "lammps"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('no LAMMPS here')\n")
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(small().to_toml())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-m", "pypack", "pack", str(scene_path),
                          "--engine", "lammps"], capture_output=True, text=True,
                         timeout=120, env=env)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and 'pip install "pypack[lammps]"' in lines[0], out.stderr
    assert "MPI rank" not in lines[0] and "EngineUnavailable" not in lines[0], lines[0]


def test_ranks_without_mpi4py_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """Under a launcher with 2 ranks and no mpi4py, each rank would build its own pack:
    refused, with the install line."""
    from pypack.peer import runtime

    monkeypatch.setenv("PMI_SIZE", "2")
    monkeypatch.setitem(sys.modules, "mpi4py", None)
    with pytest.raises(runtime.EngineUnavailable, match="2 MPI ranks need mpi4py"):
        runtime.world()


@needs_lammps
def test_one_process_needs_no_mpi4py(monkeypatch: pytest.MonkeyPatch) -> None:
    """``pip install lammps`` alone: one process, no launcher, no mpi4py, runs LAMMPS on
    its own world."""
    from pypack.peer import runtime

    for name in runtime._WORLD_SIZE_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setitem(sys.modules, "mpi4py", None)
    assert runtime.world() is None
    pack = pypack.generate(small(**{"domain.height": 0.03}), 1, engine="lammps")
    assert pack.info["ranks"] == 1 and check_pack(pack, loose_ok=True).problems == ()


def test_the_pack_file_records_the_fortran_engine() -> None:
    from pypack.files.schema import pack_to_dataset

    ds = pack_to_dataset(pypack.generate(small(), 1))
    assert ds.attrs["engine"] == "fortran"
    assert json.loads(ds.attrs["info_json"])["engine"] == "fortran"
