"""The table of a side-by-side run (side_by_side.sh): per row of `pypack bench`, the
median of every run of the base and of the new build, wall-clock and per CPU-second, and
their ratio new / base."""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict
from pathlib import Path

GROUPS = ("3D bed", "2D bed", "physics", "scaling")


def bench_rows(path: Path) -> dict[tuple[str, str, str], tuple[list[float], float]]:
    """(group, case, N) -> (the runs in M particle-steps/s, the per-CPU-second figure)."""
    rows = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) > 10 and cells[0] in GROUPS:
            runs = [float(x) for x in cells[8].split(",")]
            rows[(cells[0], cells[1], cells[2])] = (runs, float(cells[9]))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", type=Path, help="the folder side_by_side.sh wrote")
    args = parser.parse_args()
    runs: dict[str, dict] = {"base": defaultdict(list), "new": defaultdict(list)}
    cpu: dict[str, dict] = {"base": defaultdict(list), "new": defaultdict(list)}
    for side in runs:
        for path in sorted(args.out.glob(f"{side}_*.txt")):
            for key, (values, per_cpu) in bench_rows(path).items():
                runs[side][key] += values
                cpu[side][key].append(per_cpu)
    print("| row | base M/s | new M/s | new / base | per CPU-s: base | new | new / base |")
    print("|---|---|---|---|---|---|---|")
    for key in runs["base"]:
        b, n = (statistics.median(runs[s][key]) for s in ("base", "new"))
        cb, cn = (statistics.median(cpu[s][key]) for s in ("base", "new"))
        print(f"| {' / '.join(key)} | {b:.2f} | {n:.2f} | {n / b:.3f} | {cb:.2f} | {cn:.2f} "
              f"| {cn / cb:.3f} |")


if __name__ == "__main__":
    main()
