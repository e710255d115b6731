"""Figures of packs (like the paper's Figs. 4-11) and of studies. Helpers take ``ax=None``,
return the Axes and never call ``plt.show()``."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402


def _axes(ax: Any, size: tuple[float, float]) -> Any:
    if ax is None:
        _, ax = plt.subplots(figsize=size, constrained_layout=True)
    return ax


def _discs(ax: Any, centres: np.ndarray, radii: np.ndarray, colours: np.ndarray,
           edge: str = "k", lw: float = 0.2) -> None:
    """Circles drawn to scale in data units (not scatter markers)."""
    d = 2.0 * radii
    ax.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=centres,
                                        offset_transform=ax.transData, facecolors=colours,
                                        edgecolors=edge, linewidths=lw))


def _frame(ax: Any, length: float, height: float, top: float, xlabel: str, ylabel: str) -> None:
    ax.plot([0, 0, length, length], [top, 0, 0, top], color="k", lw=1.2)
    ax.axhline(height, color="tab:red", lw=1.0, ls="--", label="$H_d$")
    ax.set_xlim(-0.02 * length, 1.02 * length)
    ax.set_ylim(-0.02 * top, top)
    ax.set_aspect("equal")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)


def plot_pack(pack: Any, ax: Any = None, color_by: str = "radius", title: str | None = None) -> Any:
    """Draw a pack to scale.

    2D: every disc as a circle. 3D: a front view (x-z plane) of the spheres, drawn back
    to front and shaded by depth y, so the outermost spheres are seen as in the paper.

    Parameters
    ----------
    pack : Pack
    ax : matplotlib Axes, optional
    color_by : {"radius", "layer"}
        Colour of 2D discs (3D views are shaded by depth).
    title : str, optional

    Returns
    -------
    matplotlib Axes
    """
    scene = pack.scene
    dim = scene.domain.dimension
    length, hd = scene.domain.length, scene.domain.height
    top = max(float(np.max(pack.positions[:, -1] + pack.radii)) if pack.radii.size else hd,
              hd) * 1.05
    ax = _axes(ax, (7.0, 7.0 * top / length + 0.8))
    if dim == 2:
        if color_by == "layer":
            cmap = plt.get_cmap("tab10")
            colours = cmap(pack.layer % 10)
        else:
            r = pack.radii
            span = float(np.ptp(r)) or 1.0
            colours = plt.get_cmap("viridis")((r - r.min()) / span * 0.8 + 0.1)
        _discs(ax, pack.positions, pack.radii, colours)
        _frame(ax, length, hd, top, "x (m)", "y (m)")
    else:
        order = np.argsort(-pack.positions[:, 1])          # far (large y) first
        # Shade by depth over the first few diameters: the front row light, spheres seen
        # through its gaps darker.
        depth = np.clip(pack.positions[order, 1] / (6.0 * float(pack.radii.max())), 0.0, 1.0)
        colours = plt.get_cmap("Greys_r")(0.2 + 0.75 * (1.0 - depth))
        _discs(ax, pack.positions[order][:, [0, 2]], pack.radii[order], colours, lw=0.1)
        _frame(ax, length, hd, top, "x (m)", "z (m)")
    phi = getattr(pack, "phi", float("nan"))
    n = pack.radii.size
    wall = pack.info.get("wall_time_s", float("nan"))
    ax.set_title(title or f"{dim}D pack: N = {n}, $\\phi$ = {phi:.3f}, "
                          f"{pack.info.get('n_layers', '?')} layers, {wall:.1f} s wall time",
                 fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    return ax


def save_pack_figure(pack: Any, path: str, **kwargs: Any) -> None:
    """Draw :func:`plot_pack` into a new figure and save it (PNG, 150 dpi)."""
    ax = plot_pack(pack, **kwargs)
    ax.figure.savefig(path, dpi=150)
    plt.close(ax.figure)
