"""Shared scene builders for the tests."""

from __future__ import annotations

from typing import Any

import pytest

import pypack


def small_scene(dimension: int = 2, **changes: Any) -> pypack.Scene:
    """A scene of a few hundred particles that generates in about a second."""
    if dimension == 2:
        base = {"domain": {"dimension": 2, "length": 0.3, "height": 0.12},
                "particles": {"radius": 0.01}, "layers": {"thickness": 0.06}}
    else:
        base = {"domain": {"dimension": 3, "length": 0.25, "width": 0.25, "height": 0.12},
                "particles": {"radius": 0.02}, "layers": {"thickness": 0.12, "density": 0.25}}
    base["dynamics"] = {"settle_time": 0.5}
    scene = pypack.Scene.from_dict(base)
    return scene.replace(**changes) if changes else scene


@pytest.fixture
def scene2d() -> pypack.Scene:
    return small_scene(2)


@pytest.fixture
def scene3d() -> pypack.Scene:
    return small_scene(3)
