"""This build's measured speed, stored on disk so that it is measured once.

The speed (particle-steps per second on a settled bed, per dimension and thread count) is
measured by :mod:`pypack.bench.speed`; the cost estimate (:mod:`pypack.packing.estimate`)
reads it from here. An entry is keyed by pypack's version and the compiled core's file
(path, mtime, size): a rebuilt core has no speed until it is measured again.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
from pathlib import Path

from .._version import __version__


def cache_path() -> Path:
    """The speed cache: $XDG_CACHE_HOME/pypack/speed.json, else ~/.cache/pypack/speed.json."""
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(root) / "pypack" / "speed.json"


def build_key(dimension: int, threads: int) -> str:
    """The cache key: pypack's version, the compiled module's path, mtime and size, the
    dimension and the thread count (a rebuilt core is measured again). The module is
    found, not imported."""
    spec = importlib.util.find_spec("pypack._core")
    if spec is None or spec.origin is None:
        raise OSError("the compiled core pypack._core is not built")
    path = Path(spec.origin)
    st = path.stat()
    if st.st_size == 0:
        raise OSError(f"{path} is being rebuilt")
    return f"{__version__}|{path}|{st.st_mtime_ns}|{st.st_size}|{dimension}D|{threads}t"


def read_cache() -> dict[str, float]:
    """Every valid entry of the cache (a missing, broken or unreadable cache is empty)."""
    try:
        data = json.loads(cache_path().read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {k: float(v) for k, v in data.items()
            if isinstance(k, str) and isinstance(v, int | float) and not isinstance(v, bool)
            and math.isfinite(v) and v > 0.0}


def cached_speed(dimension: int, threads: int = 1) -> float | None:
    """This build's stored speed, particle-steps per second, or None."""
    try:
        key = build_key(dimension, threads)
    except OSError:
        return None
    return read_cache().get(key)


def store_speed(dimension: int, threads: int, speed: float) -> None:
    """Store a measured speed (entries of earlier builds of the same module are dropped).
    An unwritable cache is ignored: the speed is then measured again next time."""
    try:
        key = build_key(dimension, threads)
        module = key.split("|")[1]
        data = {k: v for k, v in read_cache().items()
                if k.split("|")[1:2] != [module] or k.split("|")[:4] == key.split("|")[:4]}
        data[key] = speed
        path = cache_path()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True), encoding="utf-8")
        os.replace(tmp, path)
    except OSError:
        pass
