"""The 10-pack verification of Scene.fast(): the paper study at the exact and at the fast
settings, cell by cell (docs/performance.md, "The 10-pack verification").

    pypack study workflows/paper/study.toml -o out/paper_exact.nc --workers 2 --yes
    pypack study workflows/paper/study.toml -o out/paper_fast.nc --workers 2 --fast
    python workflows/fast/verify.py out/paper_exact.nc out/paper_fast.nc

Writes results/verification.md: per cell, phi (mean ± sample std) and Z (mean
coordination without rattlers) at both settings, the differences of the means with the
standard error of the difference, and the mean wall time per pack of each.
"""

from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path

import numpy as np
import xarray as xr

from pypack.study import open_study

RESULTS = Path(__file__).resolve().parent / "results"
#: The bound on |fast mean - exact mean| of phi per cell that Scene.fast() must meet.
CELL_BOUND = 0.005


def cell_rows(exact: xr.Dataset, fast: xr.Dataset) -> list[dict[str, float | str]]:
    dims = [d for d in exact.phi.dims if d != "pack"]
    rows = []
    for values in itertools.product(*(exact[d].values for d in dims)):
        where = dict(zip(dims, values, strict=True))
        row: dict[str, float | str] = {
            "cell": ", ".join(f"{d}={v.item() if hasattr(v, 'item') else v}"
                              for d, v in where.items())}
        for name, ds in (("exact", exact), ("fast", fast)):
            sel = ds.sel(**where)
            phi = sel.phi.values
            row[f"{name}_phi"] = float(phi.mean())
            row[f"{name}_std"] = float(phi.std(ddof=1))
            row[f"{name}_z"] = float(sel.coordination_no_rattlers.mean())
            row[f"{name}_t"] = float(sel.wall_time.mean())
            row[f"{name}_n"] = int(phi.size)
        row["dphi"] = float(row["fast_phi"]) - float(row["exact_phi"])
        row["se"] = math.sqrt(float(row["exact_std"]) ** 2 / int(row["exact_n"])
                              + float(row["fast_std"]) ** 2 / int(row["fast_n"]))
        row["dz"] = float(row["fast_z"]) - float(row["exact_z"])
        rows.append(row)
    return rows


def table(rows: list[dict[str, float | str]], exact: xr.Dataset, fast: xr.Dataset) -> str:
    lines = ["| cell | φ exact | φ fast | Δφ (± s.e.) | Z exact | Z fast | ΔZ | "
             "wall/pack exact (s) | wall/pack fast (s) | ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['cell']} | {r['exact_phi']:.4f} ± {r['exact_std']:.4f} | "
            f"{r['fast_phi']:.4f} ± {r['fast_std']:.4f} | {r['dphi']:+.4f} ± {r['se']:.4f} | "
            f"{r['exact_z']:.2f} | {r['fast_z']:.2f} | {r['dz']:+.2f} | {r['exact_t']:.1f} | "
            f"{r['fast_t']:.1f} | {float(r['exact_t']) / float(r['fast_t']):.1f} |")
    worst = max(abs(float(r["dphi"])) for r in rows)
    total = {name: float(ds.wall_time.sum()) for name, ds in (("exact", exact), ("fast", fast))}
    lines += ["", f"Largest |Δφ| of a cell: {worst:.4f} (bound {CELL_BOUND}: "
              f"{'met' if worst <= CELL_BOUND else 'NOT met'}). Pack wall time in all: "
              f"exact {total['exact']:.0f} s, fast {total['fast']:.0f} s "
              f"({total['exact'] / total['fast']:.1f}×)."]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("exact", type=Path)
    ap.add_argument("fast", type=Path)
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder (results/)")
    args = ap.parse_args()
    exact, fast = open_study(args.exact), open_study(args.fast)
    rows = cell_rows(exact, fast)
    text = table(rows, exact, fast)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "verification.md").write_text(
        f"# Scene.fast() against the paper's settings, 10 packs per cell\n\n"
        f"`python workflows/fast/verify.py {args.exact} {args.fast}`\n\n{text}")
    np.set_printoptions(precision=4)
    print(text)


if __name__ == "__main__":
    main()
