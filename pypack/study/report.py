"""Study reports: markdown tables like the paper's Tables 1-4 and figures."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..files.durable import OutputError, check_output
from ..files.schema import open_pypack_dataset
from ..formats import cause
from ..scene.container import Scene
from ..scene.paper import BOUNDS, paper_cell


def _cells(ds: xr.Dataset) -> list[dict[str, Any]]:
    """Every cell as {"where": {dim: label}, "name": str, "scene": Scene}."""
    dims = [d for d in ds.phi.dims if d != "pack"]
    out = []
    for index in np.ndindex(*[ds.sizes[d] for d in dims]):
        where = {d: ds[d].values[i].item() for d, i in zip(dims, index, strict=True)}
        scene = Scene.from_toml_text(str(ds.scene_toml.sel(**where).values))
        name = ", ".join(f"{d}={_label(v)}" for d, v in where.items()) or "all"
        out.append({"where": where, "name": name, "scene": scene})
    return out


def _label(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return "on" if value else "off"
    return str(value)


def _mean_of(sel: xr.Dataset, name: str) -> float:
    return float(sel[name].mean()) if name in sel else math.nan


def _fmt(x: float, digits: int = 3) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _spread(mean: float, std: float, packs: int) -> str:
    """``mean ± std``, or for a single pack ``mean (1 pack)``: a spread needs two."""
    return f"{mean:.3f} ± {_fmt(std)}" if packs > 1 else f"{mean:.3f} (1 pack)"


def tables(ds: xr.Dataset) -> str:
    """Markdown: a summary table of every cell, then per-pack tables (phi, wall time)."""
    cells = _cells(ds)
    packs = ds.sizes["pack"]
    lines = ["# Packing study report", "",
             f"{packs} pack{'s' if packs > 1 else ''} per cell; phi is the packing density below H_d "
             "(eq. 22 of the paper); std is the sample standard deviation (ddof = 1); CV = std/mean.",
             "Bounds: " + ", ".join(f"{k} {v}" for k, v in BOUNDS.items()) + ".", "",
             "## Summary", "",
             "| cell | N (mean) | layers | phi mean ± std | CV | paper mean ± std | "
             "ours − paper | Z | order | wall time per pack (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    total = float(ds.wall_time.sum())
    for c in cells:
        sel = ds.sel(**c["where"])
        phi = sel.phi.values
        ref = paper_cell(c["scene"])
        std = float(np.std(phi, ddof=1)) if phi.size > 1 else math.nan
        ref_text = f"{ref.mean:.3f} ± {ref.std:.3f} ({ref.example})" if ref else "–"
        diff = f"{phi.mean() - ref.mean:+.3f}" if ref else "–"
        z = _mean_of(sel, "coordination_no_rattlers")
        order_name = "psi6" if c["scene"].domain.dimension == 2 else "q6"
        order = _mean_of(sel, order_name)
        order_text = f"{order_name} {_fmt(order)}" if not math.isnan(order) else "–"
        lines.append(
            f"| {c['name']} | {sel.n_particles.values.mean():.0f} | "
            f"{sel.n_layers.values.mean():.1f} | {_spread(phi.mean(), std, phi.size)} | "
            f"{_fmt(std / phi.mean())} | {ref_text} | {diff} | {_fmt(z, 2)} | {order_text} | "
            f"{sel.wall_time.values.mean():.2f} |")
    lines += ["", f"Total wall time of all packs: {total:.0f} s (sum over packs; "
                  "divide by the workers for the elapsed time).",
              "Z: mean coordination without rattlers (contacts: gap <= 1e-3 min(r_i, r_j)); "
              "order: mean |psi6_i| (2D, 6 nearest) or mean q6_i (3D, 12 nearest), from "
              "pypack.analysis.", ""]
    for c in cells:
        sel = ds.sel(**c["where"])
        ref = paper_cell(c["scene"])
        lines += [f"## {c['name']}", "",
                  "| pack | phi | N | layers | wall time (s) |" + (" paper phi |" if ref else ""),
                  "|---|---|---|---|---|" + ("---|" if ref else "")]
        for k in range(ds.sizes["pack"]):
            row = sel.isel(pack=k)
            paper = f" {ref.phi[k]:.3f} |" if ref is not None and k < ref.phi.size else (
                " – |" if ref else "")
            lines.append(f"| {k + 1} | {float(row.phi):.4f} | {int(row.n_particles)} | "
                         f"{int(row.n_layers)} | {float(row.wall_time):.2f} |{paper}")
        phi = sel.phi.values
        if phi.size > 1:
            std = float(np.std(phi, ddof=1))
            extra = f" {ref.mean:.3f} / {ref.std:.3f} / {ref.std / ref.mean:.3f} |" if ref else ""
            lines.append(f"| mean / std / CV | {phi.mean():.4f} / {std:.4f} / "
                         f"{std / phi.mean():.4f} | | | |{extra}")
        lines.append("")
    return "\n".join(lines)


def figure_phi(ds: xr.Dataset, path: str | os.PathLike[str]) -> None:
    """phi per cell with error bars (sample std), the paper's beside where it applies."""
    import matplotlib.pyplot as plt

    cells = _cells(ds)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(cells)), 4.0), constrained_layout=True)
    for i, c in enumerate(cells):
        phi = ds.sel(**c["where"]).phi.values
        std = np.std(phi, ddof=1) if phi.size > 1 else 0.0
        ax.errorbar(i - 0.1, phi.mean(), yerr=std, fmt="o", color="tab:blue", capsize=3,
                    label="pypack" if i == 0 else None)
        ax.plot(np.full(phi.size, i - 0.1), phi, ".", color="tab:blue", alpha=0.3)
        ref = paper_cell(c["scene"])
        if ref is not None:
            ax.errorbar(i + 0.1, ref.mean, yerr=ref.std, fmt="s", color="tab:red", capsize=3,
                        label="paper" if not ax.get_legend_handles_labels()[1].count("paper")
                        else None)
    ax.set_xticks(range(len(cells)), [c["name"].replace(", ", "\n") for c in cells], fontsize=7)
    ax.set_ylabel("packing density $\\phi$ (below $H_d$)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def figure_snapshots(ds: xr.Dataset, path: str | os.PathLike[str], pack: int = 0) -> None:
    """A grid of pack snapshots, one per cell (like the paper's Figs. 4-11)."""
    import matplotlib.pyplot as plt

    from ..plot import plot_pack
    from .cells import cell_pack

    cells = _cells(ds)
    ncol = min(4, len(cells))
    nrow = math.ceil(len(cells) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False,
                             constrained_layout=True)
    for ax, c in zip(axes.flat, cells, strict=False):
        p = cell_pack(ds, pack=pack, **c["where"])
        plot_pack(p, ax=ax, title=f"{c['name']}\nN = {p.radii.size}, $\\phi$ = {p.phi:.3f}")
        ax.tick_params(labelsize=6)
        ax.xaxis.label.set_size(7)
        ax.yaxis.label.set_size(7)
    for ax in list(axes.flat)[len(cells):]:
        ax.axis("off")
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_report(ds: xr.Dataset | str | os.PathLike[str], outdir: str | os.PathLike[str]
                 ) -> list[Path]:
    """Write ``tables.md``, ``phi.png`` and ``snapshots.png`` into ``outdir``.

    Parameters
    ----------
    ds : a study Dataset, or the path of a study netCDF file (read with
        :func:`pypack.files.schema.open_pypack_dataset`, which refuses a pack file or a file
        pypack did not write)
    outdir : the report folder, created if missing

    Raises
    ------
    ParameterError
        If ``ds`` is a path that is not a pypack study file.
    OutputError
        If ``outdir`` is a file or cannot be created or written (naming it and why).
    """
    if not isinstance(ds, xr.Dataset):
        ds = open_pypack_dataset(ds, "study")
    out = check_report_folder(outdir)
    names = [out / "tables.md", out / "phi.png", out / "snapshots.png"]
    try:
        names[0].write_text(tables(ds), encoding="utf-8")
        figure_phi(ds, names[1])
        figure_snapshots(ds, names[2])
    except OSError as exc:
        raise OutputError(f"cannot write the report into {out}: {cause(exc)}") from exc
    return names


def check_report_folder(outdir: str | os.PathLike[str],
                        inputs: tuple[str | os.PathLike[str], ...] = ()) -> Path:
    """Check that the report folder ``outdir`` is (or can be made) a writable folder
    that is not one of ``inputs``; return it. OutputError otherwise."""
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"cannot write the report into {out}: it is a file, not a folder")
    check_output(out / "tables.md", inputs=inputs)
    return out
