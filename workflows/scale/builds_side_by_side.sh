#!/bin/bash
# Two builds of pypack, whole packs side by side: example 5.3 at Scene.fast() on its 1 m
# floor (9 711 spheres, seed 1), one pack per fresh process, 1 and 2 threads, the two
# builds alternating, ROUNDS times; then the medians (wall s) and the ratios.
#
#   workflows/scale/builds_side_by_side.sh BASE_CHECKOUT NEW_CHECKOUT OUT [ROUNDS=3]
#
# Each checkout is a source tree whose pypack/ holds a built extension (copy the
# _core*.so of its build into pypack/), run with its own folder first on PYTHONPATH; set
# MESONPY_EDITABLE_SKIP to the editable build folder if the interpreter has pypack as an
# editable install (as workflows/benchmarks/side_by_side.sh). OUT gets runs.txt (one line
# per pack: build, threads, wall s, N, phi, load average) and table.md.
set -euo pipefail
base=$(cd "$1" && pwd); new=$(cd "$2" && pwd); out=$3; rounds=${4:-3}
python=${PYTHON:-python}
mkdir -p "$out"
: > "$out/runs.txt"
child='
import sys, time, warnings
warnings.simplefilter("ignore")
import pypack
from pypack.scene.paper import example_scene
scene = example_scene("5.3").fast()
pypack.simulate                 # the compiled core (and OpenMP) loads first
t0 = time.perf_counter()
pack = pypack.generate(scene, 1, threads=int(sys.argv[1]), yes=True)
print(f"{time.perf_counter() - t0:.2f} {pack.info.n_particles} {pack.phi:.5f}")
'
for k in $(seq "$rounds"); do
  for side in base new; do
    dir=$base; [ "$side" = new ] && dir=$new
    for threads in 1 2; do
      result=$(cd "$dir" && MESONPY_EDITABLE_SKIP="${MESONPY_EDITABLE_SKIP:-}" \
        PYTHONPATH="$dir" "$python" -c "$child" "$threads")
      echo "$side $threads $result $(cut -d' ' -f1 /proc/loadavg)" >> "$out/runs.txt"
    done
  done
done
"$python" - "$out" <<'PY'
import statistics, sys
from pathlib import Path
out = Path(sys.argv[1])
runs = {}
for line in (out / "runs.txt").read_text().split("\n"):
    if line.strip():
        side, threads, wall, n, phi, load = line.split()
        runs.setdefault((side, int(threads)), []).append((float(wall), n, phi, float(load)))
med = {k: statistics.median(w for w, *_ in v) for k, v in runs.items()}
rows = ["| build | threads | wall s (median) | runs | N | φ | 1 thread / this |",
        "|---|---|---|---|---|---|---|"]
for (side, t), v in sorted(runs.items()):
    rows.append(f"| {side} | {t} | {med[(side, t)]:.1f} | {', '.join(f'{w:.1f}' for w, *_ in v)} "
                f"| {v[0][1]} | {v[0][2]} | {med[(side, 1)] / med[(side, t)]:.2f} |")
rows.append("")
rows.append(f"new / base at 2 threads: {med[('base', 2)] / med[('new', 2)]:.2f}x faster; at 1 "
            f"thread: {med[('base', 1)] / med[('new', 1)]:.2f}x; load average "
            f"{min(l for v in runs.values() for *_, l in v):.2f}-"
            f"{max(l for v in runs.values() for *_, l in v):.2f}")
(out / "table.md").write_text("\n".join(rows) + "\n")
print("\n".join(rows))
PY
