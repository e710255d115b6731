"""Exports of a pack for DEM codes and viewers: LAMMPS data file, VTK PolyData, CSV.

All values in SI units, as in the pack (m, kg/m^3, m/s, rad/s). 2D packs (x horizontal,
y vertical) are written with z = 0.

``export(pack, "lammps" | "vtk" | "csv", path)`` dispatches on the format;
:data:`SUFFIXES` gives each format's usual file suffix.
"""

from __future__ import annotations

import base64
import io
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ._version import __version__
from .errors import ParameterError
from .files.durable import OutputError, commit, make_folder, temp_file
from .formats import cause, discard

__all__ = ["FORMATS", "SUFFIXES", "export", "to_csv", "to_lammps", "to_vtk",
           "write_lammps_data"]

#: Usual file suffix of each format.
SUFFIXES = {"lammps": ".data", "vtk": ".vtp", "csv": ".csv"}

PathLike = str | os.PathLike[str]


def _load(pack: Any) -> Any:
    """A Pack, or the Pack stored in a netCDF file."""
    if isinstance(pack, str | os.PathLike):
        from .packing.records import Pack
        return Pack.from_netcdf(os.fspath(pack))
    if not (hasattr(pack, "positions") and hasattr(pack, "radii") and hasattr(pack, "scene")):
        raise ParameterError("give a Pack (or the path of a pack netCDF file)")
    return pack


def _write_text(path: PathLike, text: str) -> Path:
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


def _xyz(pack: Any) -> np.ndarray:
    """(N, 3) positions, m, with z = 0 for a 2D pack."""
    pos = np.asarray(pack.positions, dtype=np.float64)
    if pos.shape[1] == 2:
        pos = np.column_stack([pos, np.zeros(pos.shape[0])])
    return pos


def _rows(columns: list[np.ndarray], formats: list[str], sep: str = " ") -> str:
    """Text rows from columns (one format per column)."""
    buf = io.StringIO()
    if columns[0].size:   # float64 rows: integers up to 2**53 print exactly with %d
        np.savetxt(buf, np.column_stack(columns).astype(np.float64), fmt=formats,
                   delimiter=sep)
    return buf.getvalue()


def _description(pack: Any) -> str:
    dom = pack.scene.domain
    dim = dom.dimension
    kind = "discs" if dim == 2 else "spheres"
    where = (f"cylinder R = {float(dom.radius):g} m" if dom.cylinder else
             "periodic box" if dom.periodic else "box")
    return (f"pypack {__version__} pack: {dim}D {where}, {len(pack.radii)} {kind}, "
            f"phi = {pack.phi:.6g}")


def _extent(dom: Any) -> str:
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


def _wrap(x: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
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


def write_lammps_data(path: PathLike, positions: Any, radii: Any,
                      lateral: Sequence[float] | None, *, density: Any,
                      velocities: Any = None, spins: Any = None, height: float = 0.0,
                      title: str = "", periodic: bool = False,
                      cylinder_radius: float | None = None) -> Path:
    """Write particles given as plain arrays as a LAMMPS data file (``atom_style sphere``).

    The one LAMMPS writer of pypack (:func:`to_lammps` writes a Pack with it). ``Atoms #
    sphere`` lines are ``id type diameter density x y z`` (one atom type; SI units, for
    ``units si``), so LAMMPS's mass is ``4/3 pi r^3 density``: pass the density of a
    given mass m as ``m / (4/3 pi r^3)``. The box is x in [0, L], y in [0, B] (3D) and
    the vertical from the floor 0 to the top of the highest particle, or ``height`` if
    higher; 2D particles (x horizontal, y vertical) get z = 0 in a thin z box
    ``[-r_max, r_max]``. With ``velocities``, the ``Velocities`` section follows
    (``id vx vy vz wx wy wz``, m/s and rad/s; in 2D the spin is wz).

    Containers: with ``periodic=True`` the lateral axes (x in 2D; x and y in 3D) are
    periodic with periods L (and B): the box is exactly [0, L) (and [0, B)) there, the
    positions are wrapped into it and every atom line ends with the image flags
    ``ix iy iz`` (the periods a position was shifted by to wrap it; 0 0 0 for positions
    already wrapped, as a periodic pack's are); load it with ``boundary p p f`` (3D) or
    ``boundary p f p`` (2D). With ``cylinder_radius`` R (3D, ``lateral=None``) the
    particles are in a vertical cylinder with its axis through x = y = 0: the box is x
    and y in [-R, R] (the centres lie within R - r of the axis, so the box holds the
    whole container) and a header comment gives R; the curved wall is not in the file
    (``region ... cylinder z 0 0 R ...`` with ``fix wall/gran/region``). The box and
    cylinder files have no image flags.

    Parameters
    ----------
    path : output file
    positions : (N, 2) or (N, 3) float64, m
    radii : (N,) float64, m
    lateral : (dim - 1,) floats, m, or None for a cylinder
        Floor extents (L,) in 2D, (L, B) in 3D (``Domain.lateral``); the periods with
        ``periodic``.
    density : float or (N,) float64, kg/m^3
    velocities : (N, dim) float64, m/s, optional
    spins : (N,) float64 in 2D, (N, 3) in 3D, rad/s, optional
        Written only with ``velocities``; zero if not given.
    height : float, m
        Lowest top of the box (e.g. the domain's H_d).
    title : str
        The file's first line; a generic description if empty.
    periodic : bool
        Periodic lateral axes (a box only).
    cylinder_radius : float, m, optional
        R of a cylindrical container (3D; give ``lateral=None``).

    Returns
    -------
    Path of the written file

    Raises
    ------
    ParameterError
        If the shapes do not agree (or ``spins`` is given without ``velocities``), or the
        container is inconsistent (a cylinder with ``lateral`` or ``periodic``, or not 3D).
    """
    pos = np.array(positions, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    n = r.size
    if cylinder_radius is not None:
        big_r = float(cylinder_radius)
        if lateral is not None or periodic:
            raise ParameterError("a cylinder (cylinder_radius) takes lateral=None and no "
                                 "periodic axes")
        if not big_r > 0.0:
            raise ParameterError(f"cylinder_radius must be > 0 m, got {big_r!r}")
        lat: list[float] = []
        dims = (3,)
    elif lateral is None:
        raise ParameterError("give lateral (L,) or (L, B), or cylinder_radius for a cylinder")
    else:
        lat = [float(v) for v in lateral]
        dims = (len(lat) + 1,)
    if pos.ndim != 2 or pos.shape[0] != n or pos.shape[1] not in dims or dims[0] not in (2, 3):
        what = ("a cylinder is 3D" if cylinder_radius is not None else
                f"{dims[0] - 1} lateral extents")
        raise ParameterError(f"positions must be (N, {dims[0]}) with N = {n} radii and "
                             f"{what}, got shape {pos.shape}")
    dim = pos.shape[1]
    rho = np.broadcast_to(np.asarray(density, dtype=np.float64), (n,)) if n else np.zeros(0)
    if spins is not None and velocities is None:
        raise ParameterError("spins are written only with velocities")
    image = np.zeros((n, 3), dtype=np.int64)
    if periodic:
        for a in range(dim - 1):
            pos[:, a], image[:, a] = _wrap(pos[:, a], lat[a])
    xyz = pos if dim == 3 else np.column_stack([pos, np.zeros(n)])
    top = max(float(height), float(np.max(pos[:, -1] + r)) if n else 0.0)
    if cylinder_radius is not None:
        bounds = [(-big_r, big_r), (-big_r, big_r), (0.0, top)]
    elif dim == 2:
        rmax = float(r.max()) if n else (float(height) or 1.0)
        bounds = [(0.0, lat[0]), (0.0, top), (-rmax, rmax)]
    else:
        bounds = [(0.0, lat[0]), (0.0, lat[1]), (0.0, top)]
    ids = np.arange(1, n + 1)
    lines = [title or f"LAMMPS data file: {n} particles, {dim}D (atom_style sphere, units si)",
             ""]
    if cylinder_radius is not None:
        lines += [f"# cylinder: radius R = {big_r!r} m, axis x = y = 0 along z, floor z = 0; "
                  "boundary f f f, the wall is not in the file (region cylinder z 0 0 R ...)",
                  ""]
    elif periodic:
        axes = "x" if dim == 2 else "x y"
        lines += [f"# periodic {axes} (boundary {'p f p' if dim == 2 else 'p p f'}): "
                  f"positions wrapped into the box, image flags ix iy iz", ""]
    lines += [f"{n} atoms", "1 atom types", ""]
    for (lo, hi), ax in zip(bounds, "xyz", strict=True):
        lines.append(f"{lo!r} {hi!r} {ax}lo {ax}hi")
    lines += ["", "Atoms # sphere", ""]
    text = "\n".join(lines) + "\n"
    columns = [ids, np.ones(n, dtype=np.int64), 2.0 * r, rho, *xyz.T]
    formats = ["%d", "%d"] + ["%.17g"] * 5
    if periodic:
        columns += list(image.T)
        formats += ["%d"] * 3
    text += _rows(columns, formats)
    if velocities is not None:
        v = np.asarray(velocities, dtype=np.float64)
        if v.shape != (n, dim):
            raise ParameterError(f"velocities must be ({n}, {dim}), got shape {v.shape}")
        if dim == 2:
            v = np.column_stack([v, np.zeros(n)])
        w = np.zeros((n, 3))
        if spins is not None:
            s = np.asarray(spins, dtype=np.float64)
            want = (n,) if dim == 2 else (n, 3)
            if s.size != n * (1 if dim == 2 else 3):
                raise ParameterError(f"spins must be {want}, got shape {s.shape}")
            if dim == 2:
                w[:, 2] = s.reshape(n)
            else:
                w[:] = s.reshape(n, 3)
        text += "\nVelocities\n\n" + _rows([ids, *v.T, *w.T], ["%d"] + ["%.17g"] * 6)
    return _write_text(path, text)


def to_lammps(pack: Any, path: PathLike, *, velocities: bool = False) -> Path:
    """Write a pack as a LAMMPS data file for ``atom_style sphere`` (``units si``).

    ``Atoms # sphere`` lines are ``id type diameter density x y z`` (one atom type;
    diameter m, density kg/m^3 = ``particles.density``, so LAMMPS's mass
    ``4/3 pi r^3 density`` is pypack's sphere mass, in 2D too). The box is the domain:
    x in [0, L], y in [0, B] (3D), and the vertical from the floor 0 to the top of the
    highest particle (or H_d if higher). A 2D pack has y vertical and z = 0, in a thin
    z box ``[-r_max, r_max]``. ``velocities=True`` adds the ``Velocities`` section
    (``id vx vy vz wx wy wz``, m/s and rad/s; in 2D the spin is wz). The writer is
    :func:`write_lammps_data`, for particles given as plain arrays.

    A periodic box (``domain.periodic``): the box is exactly [0, L) along x (and
    [0, B) along y in 3D), the pack's positions are already wrapped into it, and every
    atom line ends with the image flags ``0 0 0``. A cylinder (``domain.shape =
    "cylinder"``): the box is x and y in [-R, R] around the axis x = y = 0, and a
    header comment gives R.

    Load it with::

        units       si
        atom_style  sphere
        dimension   3            # or, for a 2D pack: dimension 2
        boundary    f f f        # 2D: f f p; periodic box: p p f (2D: p f p)
        read_data   pack.data
        comm_modify vel yes      # granular pair styles need ghost velocities
        # 2D only: fix 2d all enforce2d (keeps z = 0 and the motion in the plane)

    LAMMPS requires a periodic z in 2D, hence ``p`` for z; the walls are not in the
    file: add them with ``fix wall/gran`` (e.g. ``xplane 0 L``, ``zplane 0 NULL``), or
    for a cylinder ``region die cylinder z 0 0 R 0 H side in units box`` and
    ``fix wall/gran/region ... region die``.

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output file
    velocities : bool, also write velocities and spins

    Returns
    -------
    Path of the written file
    """
    pack = _load(pack)
    dom = pack.scene.domain
    n = len(pack.radii)
    vel = spins = None
    if velocities:
        vel = np.asarray(pack.velocities, dtype=np.float64).reshape(n, dom.dimension)
        spins = pack.spins
    return write_lammps_data(
        path, pack.positions, pack.radii, None if dom.cylinder else dom.lateral,
        density=pack.scene.particles.density, velocities=vel, spins=spins,
        height=float(dom.height), periodic=bool(dom.periodic),
        cylinder_radius=float(dom.radius) if dom.cylinder else None,
        title=f"LAMMPS data file: {_description(pack)} (atom_style sphere, units si)")


def _data_array(name: str, values: np.ndarray, vtk_type: str, binary: bool,
                components: int = 1) -> str:
    attrs = (f'type="{vtk_type}" Name={quoteattr(name)} NumberOfComponents="{components}" '
             f'format="{"binary" if binary else "ascii"}"')
    if binary:
        raw = np.ascontiguousarray(values, dtype=values.dtype.newbyteorder("<")).tobytes()
        body = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
    else:
        fmt = "%d" if values.dtype.kind in "iu" else "%.17g"
        buf = io.StringIO()
        np.savetxt(buf, values.reshape(-1, components), fmt=fmt)
        body = buf.getvalue().rstrip("\n")
    return f"<DataArray {attrs}>\n{body}\n</DataArray>\n"


def to_vtk(pack: Any, path: PathLike, *, binary: bool = False) -> Path:
    """Write a VTK XML PolyData file (``.vtp``): one point (and vertex) per particle.

    Point data: ``radius`` and ``diameter`` (m), ``layer`` (0-based), ``velocity``
    (m/s, 3 components); 2D packs lie in the plane z = 0. ASCII by default, or inline
    base64 binary (``binary=True``, UInt64 headers, about half the size).

    In ParaView: open the file, Apply, then Filters > Glyph with Glyph Type = Sphere,
    Orientation Array = No orientation array, Scale Array = ``diameter``, Scale
    Factor = 1 (ParaView's sphere glyph has radius 0.5) and Glyph Mode = All Points;
    Apply. (Alternatively the Point Gaussian representation with Shader Preset =
    Sphere, Scale By Array ticked and Scale Array = ``radius``.) From Python: VTK's
    ``vtkXMLPolyDataReader`` (``pip install vtk``); the same reader and ``vtkGlyph3D``
    with a radius-0.5 ``vtkSphereSource``, scaled by ``diameter``, draw the spheres.

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output file (``.vtp``)
    binary : bool, base64-encoded binary data arrays instead of ASCII

    Returns
    -------
    Path of the written file
    """
    pack = _load(pack)
    dim = pack.scene.domain.dimension
    pos = _xyz(pack)
    r = np.asarray(pack.radii, dtype=np.float64)
    n = r.size
    vel = np.zeros((n, 3))
    if getattr(pack, "velocities", None) is not None:
        vel[:, :dim] = np.asarray(pack.velocities, dtype=np.float64).reshape(n, dim)
    layer = np.asarray(pack.layer if getattr(pack, "layer", None) is not None
                       else np.zeros(n), dtype=np.int32)
    cells = np.arange(n, dtype=np.int64)
    parts = [
        '<?xml version="1.0"?>\n',
        f"<!-- {_description(pack)} -->\n",
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">\n<PolyData>\n',
        f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" '
        'NumberOfStrips="0" NumberOfPolys="0">\n',
        '<PointData Scalars="radius" Vectors="velocity">\n',
        _data_array("radius", r, "Float64", binary),
        _data_array("diameter", 2.0 * r, "Float64", binary),
        _data_array("layer", layer, "Int32", binary),
        _data_array("velocity", vel, "Float64", binary, 3),
        "</PointData>\n<Points>\n",
        _data_array("Points", pos, "Float64", binary, 3),
        "</Points>\n<Verts>\n",
        _data_array("connectivity", cells, "Int64", binary),
        _data_array("offsets", cells + 1, "Int64", binary),
        "</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n",
    ]
    return _write_text(path, "".join(parts))


def to_csv(pack: Any, path: PathLike) -> Path:
    """Write the particles as CSV: ``id,x_m,y_m[,z_m],radius_m,layer``.

    Two ``#`` comment lines (the pack and the units) precede the header row; ids are
    1-based, coordinates and radii in m (2D: x horizontal, y vertical), layer 0-based.
    Read it with ``pandas.read_csv(path, comment="#")`` or
    ``numpy.loadtxt(path, delimiter=",", skiprows=3)``.

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    path : output file

    Returns
    -------
    Path of the written file
    """
    pack = _load(pack)
    dom = pack.scene.domain
    dim = dom.dimension
    pos = np.asarray(pack.positions, dtype=np.float64)
    r = np.asarray(pack.radii, dtype=np.float64)
    n = r.size
    layer = np.asarray(pack.layer if getattr(pack, "layer", None) is not None
                       else np.zeros(n), dtype=np.int64)
    axes = "xyz"[:dim]
    header = (f"# {_description(pack)}; {_extent(dom)}\n"
              f"# units: {', '.join(axes)} and radius in m (suffix _m); id 1-based; "
              "layer 0-based (RSA layer of the particle)\n"
              f"id,{','.join(a + '_m' for a in axes)},radius_m,layer\n")
    body = _rows([np.arange(1, n + 1), *pos.T, r, layer],
                 ["%d"] + ["%.17g"] * (dim + 1) + ["%d"], sep=",")
    return _write_text(path, header + body)


#: Writers by format name.
FORMATS: dict[str, Callable[..., Path]] = {"lammps": to_lammps, "vtk": to_vtk, "csv": to_csv}


def export(pack: Any, fmt: str, path: PathLike | None = None, **options: Any) -> Path:
    """Write the pack in format ``fmt`` (``"lammps"``, ``"vtk"`` or ``"csv"``).

    Parameters
    ----------
    pack : Pack, or the path of a pack netCDF file
    fmt : str, one of :data:`FORMATS`
    path : output file; default: the netCDF path (or ``pack``) with the format's suffix
        (:data:`SUFFIXES`)
    **options : passed to the writer (``velocities`` for LAMMPS, ``binary`` for VTK)

    Returns
    -------
    Path of the written file
    """
    if fmt not in FORMATS:
        raise ParameterError(f"format must be one of {sorted(FORMATS)}, got {fmt!r}")
    if path is None:
        base = Path(os.fspath(pack)) if isinstance(pack, str | os.PathLike) else Path("pack")
        path = base.with_suffix(SUFFIXES[fmt])
    return FORMATS[fmt](pack, path, **options)
