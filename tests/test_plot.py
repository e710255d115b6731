"""pypack.plot: the artists of the pack figures (no image comparison)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

import pypack  # noqa: E402
from pypack.plot import plot_pack, save_pack_figure  # noqa: E402


def hand_pack(domain: dict[str, object], positions: np.ndarray, radii: np.ndarray) -> pypack.Pack:
    scene = pypack.Scene.from_dict({"domain": domain})
    n = len(radii)
    return pypack.Pack(scene=scene, positions=positions, radii=radii,
                       velocities=np.zeros_like(positions), spins=None,
                       layer=np.arange(n) % 2, phi=0.5, info={"n_layers": 2})


def discs(ax: plt.Axes) -> list[EllipseCollection]:
    return [c for c in ax.collections if isinstance(c, EllipseCollection)]


@pytest.fixture(autouse=True)
def _close() -> Iterator[None]:
    yield
    plt.close("all")


def test_cylinder_top_view() -> None:
    pos = np.array([[0.0, 0.0, 0.1], [0.0, 0.0, 0.3], [0.4, 0.1, 0.1], [-0.3, -0.3, 0.5]])
    radii = np.array([0.1, 0.08, 0.1, 0.05])
    pack = hand_pack({"dimension": 3, "shape": "cylinder", "radius": 0.5, "height": 0.4},
                     pos, radii)
    ax = plot_pack(pack)
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert len(circles) == 1
    assert circles[0].radius == pytest.approx(0.5) and tuple(circles[0].center) == (0, 0)
    (col,) = discs(ax)
    order = np.argsort(pos[:, 2], kind="stable")        # from the lowest up
    np.testing.assert_allclose(col.get_offsets(), pos[order, :2])
    np.testing.assert_allclose(col.get_widths(), 2 * radii[order])   # diameters, m
    face = col.get_facecolors()
    assert len(face) == 4
    np.testing.assert_allclose(face[0], face[1])             # z = 0.1 twice: one colour
    assert not np.allclose(face[1], face[-1])                # the highest differs
    assert ax.get_xlim() == pytest.approx((-0.525, 0.525))
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
    assert len(ax.figure.axes) == 2                          # the height colour bar
    by_radius = plot_pack(pack, color_by="radius")
    assert len(by_radius.figure.axes) == 1
    with pytest.raises(ValueError, match="color_by"):
        plot_pack(pack, color_by="speed")


def test_periodic_2d_pack_shows_the_seam_images() -> None:
    pos = np.array([[0.05, 0.1], [0.5, 0.1], [0.97, 0.3]])
    radii = np.full(3, 0.1)
    pack = hand_pack({"dimension": 2, "length": 1.0, "height": 0.5, "periodic": True},
                     pos, radii)
    ax = plot_pack(pack)
    images, main = discs(ax)
    np.testing.assert_allclose(main.get_offsets(), pos)
    np.testing.assert_allclose(images.get_offsets(), [[1.05, 0.1], [-0.03, 0.3]])
    assert images.get_alpha() < 1.0
    # the floor, no side walls: one solid line from (0, 0) to (L, 0), two dotted seams
    solid = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
    assert len(solid) == 1 and list(solid[0].get_ydata()) == [0, 0]
    assert sum(ln.get_linestyle() == ":" for ln in ax.lines) == 2


def test_box_views_are_unchanged() -> None:
    rng = np.random.default_rng(1)
    pos2 = rng.uniform(0.1, 0.9, size=(5, 2))
    box2 = hand_pack({"dimension": 2, "length": 1.0, "height": 1.0}, pos2, np.full(5, 0.05))
    ax = plot_pack(box2)
    assert len(discs(ax)) == 1 and len(ax.patches) == 0
    walls = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
    assert len(walls) == 1 and list(walls[0].get_xdata()) == [0, 0, 1.0, 1.0]
    pos3 = np.column_stack([pos2, rng.uniform(0.1, 0.9, 5)])
    box3 = hand_pack({"dimension": 3, "length": 1.0, "width": 1.0, "height": 1.0}, pos3,
                     np.full(5, 0.05))
    ax3 = plot_pack(box3)
    (col,) = discs(ax3)
    order = np.argsort(-pos3[:, 1])                          # front view x-z, far first
    np.testing.assert_allclose(col.get_offsets(), pos3[order][:, [0, 2]])
    assert ax3.get_ylabel() == "z (m)"


def test_save_pack_figure_of_a_cylinder(tmp_path: Path) -> None:
    pos = np.array([[0.0, 0.0, 0.1]])
    pack = hand_pack({"dimension": 3, "shape": "cylinder", "radius": 0.3, "height": 0.2},
                     pos, np.array([0.1]))
    out = tmp_path / "top.png"
    save_pack_figure(pack, str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
