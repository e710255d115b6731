"""A pack as VTK XML PolyData (``.vtp``), written by hand: no VTK needed to write it.

The ``<VTKFile>`` element comes right after the XML declaration (a comment before it
hides the format from readers that sniff the file's start, such as OVITO's)."""

from __future__ import annotations

import base64
import io
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from .common import PathLike, description, load, write_text, xyz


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
    pack = load(pack)
    dim = pack.scene.domain.dimension
    pos = xyz(pack)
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
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">\n',
        f"<!-- {description(pack)} -->\n<PolyData>\n",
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
    return write_text(path, "".join(parts))
