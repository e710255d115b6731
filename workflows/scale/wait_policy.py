"""One or two threads, quiet and beside a CPU-bound process, under OpenMP wait policies.

Example 5.3 at ``Scene.fast()`` (its 1 m floor, 9 711 spheres, seed 1): one whole pack
``pypack.generate(scene, 1, threads=t)`` per fresh process, so that each process's OpenMP
runtime reads its own policy. Policies: libgomp's default (``GOMP_SPINCOUNT=300000``,
what it does when nothing is set), pypack's (nothing set: passive) and
``GOMP_SPINCOUNT=1000``; one thread under pypack's policy. Each case runs ``--repeats``
times, the cases interleaved, and the table gives the medians. "Busy" runs beside
``python -c "while True: pass"``, started before and killed after the busy cases.

    python workflows/scale/wait_policy.py [--repeats 3] [--out DIR]

Writes DIR/wait_policy.md (default workflows/scale/results) and prints it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from pypack.bench.machine import format_machine
from pypack.bench.tables import markdown_table

HERE = Path(__file__).resolve().parent
#: (label, environment) per policy; "pypack" sets nothing and gets pypack's choice.
POLICIES = (("libgomp default (spin 300 000)", {"GOMP_SPINCOUNT": "300000"}),
            ("pypack: passive", {}),
            ("spin 1 000", {"GOMP_SPINCOUNT": "1000"}))
CHILD = """
import sys, time
import pypack
from pypack.scene.paper import example_scene
scene = example_scene("5.3").fast()
pypack.simulate                 # the compiled core (and OpenMP) loads first
t0 = time.perf_counter()
pack = pypack.generate(scene, 1, threads=int(sys.argv[1]), yes=True)
print(time.perf_counter() - t0, pack.info.n_particles, pack.phi)
"""


def one_pack(threads: int, env: dict[str, str]) -> float:
    """Wall time of one whole pack in a fresh process with ``env`` added, s."""
    clean = {k: v for k, v in os.environ.items()
             if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    out = subprocess.run([sys.executable, "-c", CHILD, str(threads)], env=clean | env,
                         capture_output=True, text=True, check=True, timeout=1200)
    return float(out.stdout.split()[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per case (default 3)")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    args = parser.parse_args()
    rows = []
    runs: dict[tuple[str, str, int], list[float]] = {}
    for busy in (False, True):
        hog = (subprocess.Popen([sys.executable, "-c", "while True: pass"])
               if busy else None)
        try:
            time.sleep(1.0 if busy else 0.0)
            for _ in range(args.repeats):
                for label, env in POLICIES:
                    for threads in ((2, 1) if not env else (2,)):
                        key = (label, "busy" if busy else "quiet", threads)
                        runs.setdefault(key, []).append(one_pack(threads, env))
        finally:
            if hog is not None:
                hog.kill()
                hog.wait()
    times = {key: statistics.median(values) for key, values in runs.items()}
    for label, _ in POLICIES:
        cells = [times.get((label, q, t)) for q in ("quiet", "busy") for t in (1, 2)]
        rows.append([label] + ["—" if c is None else f"{c:.1f}" for c in cells])
    one = {q: times[("pypack: passive", q, 1)] for q in ("quiet", "busy")}
    text = "\n".join([
        "# Threads beside a busy process: OpenMP wait policies", "",
        f"`python workflows/scale/wait_policy.py`; {format_machine()}", "",
        "Example 5.3 at `Scene.fast()`, 1 m floor, seed 1, one whole pack per fresh "
        f"process, wall s, median of {args.repeats} interleaved runs:", "",
        markdown_table(["wait policy", "quiet, 1 thread", "quiet, 2 threads", "busy, 1 thread",
                  "busy, 2 threads"], rows), "",
        "2 threads / 1 thread (1 thread under pypack's policy): " + "; ".join(
            f"{label}: quiet {times[(label, 'quiet', 2)] / one['quiet']:.2f}, busy "
            f"{times[(label, 'busy', 2)] / one['busy']:.2f}" for label, _ in POLICIES), ""])
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "wait_policy.md").write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
