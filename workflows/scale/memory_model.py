"""The memory model of a pack (README.md of this folder): what the code keeps alive
during the last settling stage and the final contact count, in bytes, from the counts a
child of run.py measures on the finished bed, and its tables."""

from __future__ import annotations

from typing import Any

import numpy as np

MB = 1.0e6


def grid_cells(positions: Any, reach: float, n: int) -> int:
    """Cells of the core's linked-cell grid for these positions (fortran/pypack_cells.f90
    grid_build: edge >= reach, enlarged by 1.25 until at most 4 n + 64 cells)."""
    extent = positions.max(axis=0) - positions.min(axis=0)
    size = reach
    while True:
        cells = np.floor(extent / size) + 1.0
        if float(np.prod(cells)) <= 4.0 * n + 64.0:
            return int(np.prod(cells))
        size *= 1.25


def stage_model(res: dict[str, Any]) -> list[tuple[str, str, float]]:
    """(component, bytes per stage particle, total bytes) alive during the core call of
    the last stage, beyond the pack's state, from pypack.simulate and
    fortran/pypack_integrate.inc + pypack_cells.f90."""
    n, nd, t = res["stage_n"], res["dim"], res["threads"]
    ns = (1 if nd == 2 else 3) if res["rotations"] else 0
    p, cells = res["stage_pairs"], res["stage_cells"]
    rows = []
    if res["active_zone"]:
        rows.append(("generate: stage copies x, v, w, r [index], index, held",
                     f"{(2 * nd + ns + 1) * 8 + 9}", n * ((2 * nd + ns + 1) * 8 + 9)))
    extra = 8 if res["active_zone"] else 0              # moving/fixed index arrays
    rows += [
        ("simulate: x, v, w, r in cell order, order, held mask (+ moving/fixed indices)",
         f"{(2 * nd + ns + 1) * 8 + 9 + extra}", n * ((2 * nd + ns + 1) * 8 + 9 + extra)),
        ("core: mass, inv_m, inv_r, inv_j", f"{24 + (8 if ns else 0)}",
         n * (24 + (8 if ns else 0))),
        ("core: xref, f, tq", f"{(2 * nd + ns) * 8}", n * (2 * nd + ns) * 8),
        ("core: spill buffers of the thread blocks, threads > 1 (about two cell planes "
         "per block boundary)", "(nd + ns) 8 (threads - 1) 2 plane/n",
         (nd + ns) * 8 * (t - 1) * 2 * res.get("stage_plane", 0)),
        ("core: cell grid start (cells + 1), items, cell_of", "4 cells/n + 8",
         4 * (cells + 1) + 8 * n),
        ("core: neighbour list start, items (touched entries)", "4 + 4 pairs/n",
         4 * (n + 1) + 4 * p),
        ("core: each thread's rows, kept between list builds, threads > 1", "4 pairs/n",
         4 * p if t > 1 else 0),
        ("core: pair_k, pair_d per listed pair (none when all radii are equal)",
         "16 pairs/n or 0", 0 if res.get("alike") else 16 * p),
        ("core: transients (grid fill, settled-test touch mask)", "max(4 cells/n, 4)",
         4 * max(cells, n)),
    ]
    return rows


def contact_model(res: dict[str, Any]) -> list[tuple[str, str, float]]:
    """(component, bytes per particle, total bytes) of the contact count at the end of
    generate (analysis.contacts.touching_pairs -> pypack.neighbour_pairs), at its two
    peaks; m = candidate pairs (gap below 1e-12 r_max)."""
    n, m = res["n"], res["contact_candidates"]
    return [
        ("neighbour_pairs: position copies (2), radii copy", "56", 56 * n),
        ("neighbour_pairs: pairs buffer (2, 6 n) int32 (3D; 3 n in 2D), zero-filled by f2py",
         "48", (48 if res["dim"] == 3 else 24) * n),
        ("neighbour_pairs: int64 pairs (the core sorts them)", "16 m/n", 16 * m),
        ("touching_pairs: pairs, touching mask, the touching pairs (gaps in chunks)",
         "33 m/n", 33 * m),
    ]


def model_totals(res: dict[str, Any]) -> dict[str, float]:
    """Predicted peak beyond the state at start, bytes: the pack's state plus the larger
    of the two phases (the contact count's later peak counted, not its first)."""
    state = sum(res["pack_bytes"].values())
    stage = sum(b for _, _, b in stage_model(res))
    c = contact_model(res)
    contact = max(c[0][2] + c[1][2] + c[2][2], c[3][2])
    return {"state": state, "stage": stage, "contact": contact,
            "peak": state + max(stage, contact)}


def memory_table(results: list[dict[str, Any]]) -> list[str]:
    """The model's components in bytes per pack particle, one column per size, against
    the measured peaks."""
    cols = " | ".join(f"L = {r['floor']:.4g} m, N = {r['n']}" for r in results)
    out = [f"| component | B per stage particle | {cols} |",
           "|---|---|" + "---|" * len(results)]

    def line(name: str, formula: str, values: list[float]) -> None:
        out.append(f"| {name} | {formula} | " + " | ".join(f"{v:.0f}" for v in values) + " |")

    first = results[0]
    line("pack state: positions, velocities, spins, radii, layer (measured nbytes)", "—",
         [sum(r["pack_bytes"].values()) / r["n"] for r in results])
    stages = ", ".join(str(r["stage_n"]) for r in results)
    out.append(f"| *during the last stage's core call (stage: {stages} particles)* | | "
               + " | ".join("" for _ in results) + " |")
    for k, (name, formula, _) in enumerate(stage_model(first)):
        line(name, formula, [stage_model(r)[k][2] / r["n"] for r in results])
    line("**stage phase, model**", "", [model_totals(r)["stage"] / r["n"] for r in results])
    line("**stage phase, measured** (replayed stage: VmHWM − VmRSS)", "",
         [r["stage_memory"]["peak"] / r["n"] for r in results])
    out.append("| *the contact count at the end of generate* | B per particle | "
               + " | ".join("" for _ in results) + " |")
    for k, (name, formula, _) in enumerate(contact_model(first)):
        line(name, formula, [contact_model(r)[k][2] / r["n"] for r in results])
    line("**contact phase, model** (larger of its two peaks)", "",
         [model_totals(r)["contact"] / r["n"] for r in results])
    line("**contact phase, measured** (replayed: VmHWM − VmRSS)", "",
         [r["contact_memory"]["peak"] / r["n"] for r in results])
    line("**model: state + larger phase**", "", [model_totals(r)["peak"] / r["n"] for r in results])
    line("**measured peak of the pack** (VmHWM − VmRSS before generate)", "",
         [r["memory"]["peak"] / r["n"] for r in results])
    out.append("| counts: listed pairs per stage particle; cells per stage particle; "
               "contact candidates per particle | | "
               + " | ".join(f"{r['stage_pairs'] / r['stage_n']:.2f}; "
                            f"{r['stage_cells'] / r['stage_n']:.2f}; "
                            f"{r['contact_candidates'] / r['n']:.2f}" for r in results) + " |")
    return out


def phase_sentence(r: dict[str, Any]) -> str:
    """Which phase holds the peak of one size, by the replays and by the model."""
    n, model = r["n"], model_totals(r)
    stage, contact = r["stage_memory"]["peak"] / n, r["contact_memory"]["peak"] / n
    holder = "the settling stage" if stage >= contact else "the final contact count"
    rest = r["memory"]["peak"] - sum(r["pack_bytes"].values()) - max(stage, contact) * n
    return (f"- L = {r['floor']:.4g} m: {holder} holds the peak (replayed: stage {stage:.0f}, "
            f"contact count {contact:.0f} B/particle; model {model['stage'] / n:.0f} and "
            f"{model['contact'] / n:.0f}); the pack's peak exceeds state + larger phase by "
            f"{rest / MB:.2f} MB ({rest / n:.0f} B/particle: costs that do not grow with N, "
            "such as first-use allocations and allocator slack, weigh heavily per particle "
            "at small N; the replays carry some too).")


