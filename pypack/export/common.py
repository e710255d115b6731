"""What every exporter shares: loading a pack, durable text writes, rows of numbers,
the pack's description, periodic wrapping."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import ParameterError
from ..files.durable import OutputError, commit, make_folder, temp_file
from ..formats import cause, discard

PathLike = str | os.PathLike[str]


def load(pack: Any) -> Any:
    """A Pack, or the Pack stored in a netCDF file."""
    if isinstance(pack, str | os.PathLike):
        from ..packing.records import Pack
        return Pack.from_netcdf(os.fspath(pack))
    if not (hasattr(pack, "positions") and hasattr(pack, "radii") and hasattr(pack, "scene")):
        raise ParameterError("give a Pack (or the path of a pack netCDF file)")
    return pack


def write_text(path: PathLike, text: str) -> Path:
    """Write text to path through a part file renamed into place (no torn files); an
    OutputError names the file and the cause, and no part file is left behind."""
    out = Path(path)
    if out.is_dir():
        raise OutputError(f"cannot write {out}: it is a folder; give the name of a file")
    make_folder(out)
    part: Path | None = None
    try:
        part = temp_file(out)          # this writer's own: two exports never mix
        with open(part, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        commit(part, out)
    except BaseException as exc:
        if part is not None:
            discard(part)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {out}: {cause(exc)}") from exc
        raise
    return out


def xyz(pack: Any) -> np.ndarray:
    """(N, 3) positions, m, with z = 0 for a 2D pack."""
    pos = np.asarray(pack.positions, dtype=np.float64)
    if pos.shape[1] == 2:
        pos = np.column_stack([pos, np.zeros(pos.shape[0])])
    return pos


def particles(pack: Any) -> tuple[Any, np.ndarray, np.ndarray]:
    """The pack (read from its file if a path is given), its (N, 3) positions with z = 0
    in 2D, m, and its (N,) radii, m."""
    pack = load(pack)
    return pack, xyz(pack), np.asarray(pack.radii, dtype=np.float64)


def rows(columns: list[np.ndarray], formats: list[str], sep: str = " ") -> str:
    """Text rows from columns (one format per column)."""
    buf = io.StringIO()
    if columns[0].size:   # float64 rows: integers up to 2**53 print exactly with %d
        np.savetxt(buf, np.column_stack(columns).astype(np.float64), fmt=formats,
                   delimiter=sep)
    return buf.getvalue()


def description(pack: Any) -> str:
    dom = pack.scene.domain
    dim = dom.dimension
    kind = "discs" if dim == 2 else "spheres"
    where = (f"cylinder R = {float(dom.radius):g} m" if dom.cylinder else
             "periodic box" if dom.periodic else "box")
    return (f"pypack {__version__} pack: {dim}D {where}, {len(pack.radii)} {kind}, "
            f"phi = {pack.phi:.6g}")


def extent(dom: Any) -> str:
    """The container's size in words: L (and B), or R of a cylinder, and H_d."""
    if dom.cylinder:
        size = f"cylinder R = {float(dom.radius)!r} m (axis x = y = 0)"
    else:
        size = f"L = {dom.length!r} m" + (f", B = {dom.width!r} m" if dom.dimension == 3
                                          else "")
        if dom.periodic:
            size += " (periodic, positions wrapped into [0, L)" + (
                " x [0, B))" if dom.dimension == 3 else ")")
    return f"{size}, H_d = {dom.height!r} m"


def wrap(x: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates wrapped into [0, period) and the periods shifted (image flags), so
    that ``wrapped + image * period`` is ``x`` up to round-off."""
    image = np.floor(x / period)
    w = x - image * period
    low = w < 0.0                         # x / period rounded up to an integer
    w[low] += period
    image[low] -= 1.0
    high = w >= period                    # x - image * period rounded up to the period
    w[high] = 0.0
    image[high] += 1.0
    return w, image.astype(np.int64)


def beside(path: PathLike, suffix: str) -> Path:
    """The file beside ``path`` with its suffix replaced (``pack.data`` -> ``pack.in``)."""
    return Path(path).with_suffix(suffix)


def check_suffix(path: PathLike, fmt: str, suffix: str) -> None:
    """Refuse an output name whose suffix is not the format's.

    Raises
    ------
    ParameterError
        Naming the format, the suffix it writes and the one given.
    """
    given = Path(path).suffix
    if given.lower() != suffix:
        raise ParameterError(f"-o {Path(path).name}: format {fmt} writes {suffix} files, "
                             f"not {given or 'files without a suffix'}; name the output "
                             f"*{suffix}")


def flat_container(pack: Any, fmt: str) -> None:
    """Refuse a 2D pack for a format that is written in 3D only.

    Raises
    ------
    ParameterError
        Naming the format.
    """
    if pack.scene.domain.dimension != 3:
        raise ParameterError(f"format {fmt} takes 3D packs only (domain.dimension = 3); "
                             "export a 2D pack with --format lammps (dimension 2), dump, "
                             "vtk or csv")
