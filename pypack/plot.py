"""Figures of packs (like the paper's Figs. 4-11) and of studies. Helpers take ``ax=None``,
return the Axes and never call ``plt.show()``."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.cm import ScalarMappable  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402


def _axes(ax: Any, size: tuple[float, float]) -> Any:
    if ax is None:
        _, ax = plt.subplots(figsize=size, constrained_layout=True)
    return ax


def _discs(ax: Any, centres: np.ndarray, radii: np.ndarray, colours: np.ndarray,
           edge: str = "k", lw: float = 0.2, alpha: float | None = None) -> None:
    """Circles drawn to scale in data units (not scatter markers)."""
    d = 2.0 * radii
    ax.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=centres,
                                        offset_transform=ax.transData, facecolors=colours,
                                        edgecolors=edge, linewidths=lw, alpha=alpha))


def _frame(ax: Any, length: float, height: float, top: float, xlabel: str, ylabel: str,
           periodic: bool = False) -> None:
    """The box's walls and floor (a periodic box: the floor, and its seams dotted)."""
    if periodic:
        ax.plot([0, length], [0, 0], color="k", lw=1.2)
        for x in (0.0, length):
            ax.axvline(x, color="0.5", lw=0.8, ls=":")
    else:
        ax.plot([0, 0, length, length], [top, 0, 0, top], color="k", lw=1.2)
    ax.axhline(height, color="tab:red", lw=1.0, ls="--", label="$H_d$")
    ax.set_xlim(-0.02 * length, 1.02 * length)
    ax.set_ylim(-0.02 * top, top)
    ax.set_aspect("equal")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)


def _colours(pack: Any, color_by: str, values: np.ndarray | None = None) -> np.ndarray:
    """RGBA colours by layer, radius or height (``values``: the heights)."""
    if color_by == "layer":
        return plt.get_cmap("tab10")(pack.layer % 10)
    if color_by not in ("radius", "height"):
        raise ValueError(f"color_by must be 'radius', 'layer' or 'height', got {color_by!r}")
    v = pack.radii if color_by == "radius" or values is None else values
    span = float(np.ptp(v)) if v.size else 0.0
    return plt.get_cmap("viridis")((v - (v.min() if v.size else 0.0)) / (span or 1.0) * 0.8
                                   + 0.1)


def _seam_images(pos: np.ndarray, r: np.ndarray, length: float) -> tuple[np.ndarray, ...]:
    """Indices and shifted centres of the discs that cross x = 0 or x = L."""
    left = np.flatnonzero(pos[:, 0] - r < 0.0)
    right = np.flatnonzero(pos[:, 0] + r > length)
    idx = np.concatenate([left, right])
    shifted = pos[idx].copy()
    shifted[: left.size, 0] += length
    shifted[left.size:, 0] -= length
    return idx, shifted


def _top_view(ax: Any, pack: Any, color_by: str) -> None:
    """A cylinder from above: its wall as a circle, the spheres as discs, highest last."""
    big_r = float(pack.scene.domain.radius)
    order = np.argsort(pack.positions[:, 2], kind="stable")      # the highest on top
    colours = _colours(pack, color_by, pack.positions[:, 2])[order]
    _discs(ax, pack.positions[order][:, :2], pack.radii[order], colours, lw=0.1)
    ax.add_patch(Circle((0.0, 0.0), big_r, fill=False, edgecolor="k", lw=1.2,
                        label=f"wall, R = {big_r:g} m"))
    ax.set_xlim(-1.05 * big_r, 1.05 * big_r)
    ax.set_ylim(-1.05 * big_r, 1.05 * big_r)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_pack(pack: Any, ax: Any = None, color_by: str | None = None,
              title: str | None = None) -> Any:
    """Draw a pack to scale.

    2D: every disc as a circle; in a periodic box the floor and the seams x = 0, L
    (dotted), with the discs crossing a seam also drawn faintly at their image on the
    other side. 3D box: a front view (x-z plane) of the spheres, drawn back to front and
    shaded by depth y, so the outermost spheres are seen as in the paper. Cylinder: a
    top view (x-y plane): the wall as a circle of radius R and the spheres as discs,
    drawn from the lowest up so that the highest are seen, coloured by height.

    Parameters
    ----------
    pack : Pack
    ax : matplotlib Axes, optional
    color_by : {"radius", "layer", "height"}, optional
        Colour of 2D discs and of a cylinder's top view (default: radius in 2D, height
        for a cylinder; 3D box views are shaded by depth).
    title : str, optional

    Returns
    -------
    matplotlib Axes
    """
    scene = pack.scene
    domain = scene.domain
    dim = domain.dimension
    hd = domain.height
    if domain.cylinder:
        own = ax is None
        ax = _axes(ax, (7.0, 6.2))
        how = color_by or "height"
        _top_view(ax, pack, how)
        if own and how == "height" and pack.radii.size:
            z = pack.positions[:, 2]
            span = float(np.ptp(z)) or 1.0
            norm = Normalize(z.min() - 0.125 * span, z.max() + 0.125 * span)
            ax.figure.colorbar(ScalarMappable(norm, "viridis"), ax=ax, label="z (m)",
                               shrink=0.8)
    else:
        length = domain.length
        top = max(float(np.max(pack.positions[:, -1] + pack.radii)) if pack.radii.size
                  else hd, hd) * 1.05
        ax = _axes(ax, (7.0, 7.0 * top / length + 0.8))
        if dim == 2:
            how = color_by or "radius"
            colours = _colours(pack, how, pack.positions[:, 1])
            if domain.periodic:
                idx, shifted = _seam_images(pack.positions, pack.radii, length)
                _discs(ax, shifted, pack.radii[idx], colours[idx], edge="0.6", alpha=0.35)
            _discs(ax, pack.positions, pack.radii, colours)
            _frame(ax, length, hd, top, "x (m)", "y (m)", domain.periodic)
        else:
            order = np.argsort(-pack.positions[:, 1])          # far (large y) first
            # Shade by depth over the first few diameters: the front row light, spheres
            # seen through its gaps darker.
            depth = np.clip(pack.positions[order, 1] / (6.0 * float(pack.radii.max())),
                            0.0, 1.0)
            colours = plt.get_cmap("Greys_r")(0.2 + 0.75 * (1.0 - depth))
            _discs(ax, pack.positions[order][:, [0, 2]], pack.radii[order], colours, lw=0.1)
            _frame(ax, length, hd, top, "x (m)", "z (m)", domain.periodic)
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
