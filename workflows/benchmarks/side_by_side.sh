#!/bin/bash
# Two builds of pypack timed side by side: `pypack bench --quick --repeats 3` run ROUNDS
# times in each, alternating, into OUT/base_K.txt and OUT/new_K.txt; then the medians of
# all runs per row and their ratio (new / base) are printed by side_by_side_table.py.
#
#   workflows/benchmarks/side_by_side.sh BASE_CHECKOUT NEW_CHECKOUT OUT [ROUNDS=3]
#
# Each checkout is a source tree whose pypack/ holds a built extension (copy the
# _core*.so of its build into pypack/), run with its own folder first on PYTHONPATH. If
# the interpreter ($PYTHON, default python) has pypack as an editable install, set
# MESONPY_EDITABLE_SKIP to its build folder (e.g. build/editable) so that each run
# imports the checkout it names, not the editable one.
set -euo pipefail
base=$(cd "$1" && pwd); new=$(cd "$2" && pwd); out=$3; rounds=${4:-3}
python=${PYTHON:-python}
mkdir -p "$out"
for k in $(seq "$rounds"); do
  for side in base new; do
    dir=$base; [ "$side" = new ] && dir=$new
    (cd "$dir" && MESONPY_EDITABLE_SKIP="${MESONPY_EDITABLE_SKIP:-}" PYTHONPATH="$dir" \
      "$python" -m pypack bench --quick --repeats 3 > "$out/${side}_$k.txt")
  done
done
"$python" "$(dirname "$0")/side_by_side_table.py" "$out"
