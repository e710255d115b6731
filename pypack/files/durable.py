"""netCDF schema of a pack (xarray, netCDF4 engine) and durable writes.

A pack file has one dimension ``particle`` (N) and one ``layer``; CF-style ``units``
and ``long_name`` on every variable; the scene travels with the data as TOML text in
the ``scene_toml`` attribute. Variables: ``x``, ``y`` (, ``z``) positions (m),
``vx``, ``vy`` (, ``vz``) velocities (m/s), ``radius`` (m), ``layer_index``, and with
rotations ``spin`` (2D, rad/s) or ``spin_x``, ``spin_y``, ``spin_z`` (3D); per layer
``layer_added``, ``layer_height``, ``layer_height_max``, ``layer_kinetic_energy``,
``layer_wall_time``, ``layer_steps``, ``layer_tries``; scalars ``phi`` and the
``info`` entries as attributes. Global attributes describing the scene at a glance
(for ``ncdump -h``; the scene itself is read from ``scene_toml``): ``dimension``
(2 or 3), ``domain_shape`` (``"box"`` or ``"cylinder"``), ``domain_radius`` (R, m; a
cylinder only, absent for a box), ``periodic`` (1 for a periodic box, else 0; in a
periodic box the positions are wrapped into [0, L) (and [0, B))) and ``size_law``
(``particles.distribution``). Files written before these attributes existed read the
same.

Reading and writing safely: :func:`open_pypack_dataset` opens a pack or study file and
refuses, naming the file, one that pypack did not write or of the other kind;
:func:`write_dataset` writes through a temporary file of its own, renamed into place
(a reader sees the old file or the new one, concurrent writers do not disturb each
other), with Fletcher-32 checksums on every array, :func:`verify_dataset` reads every
variable back to detect damage, and :func:`check_output` checks before a long
computation that its output can be written. The lock that keeps a second pypack run
out of an output is :class:`pypack.locks.OutputLock`.
"""

from __future__ import annotations

import datetime as _dt
import errno
import glob
import json
import math
import os
import secrets
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .._version import __version__
from ..errors import OutputError, ParameterError
from ..formats import cause, describe, discard, head, is_netcdf
from ..scene.container import Scene

AXES = ("x", "y", "z")
REFERENCE = ("A. M. Campello and K. R. Cassares, Rapid generation of particle packs at "
             "high packing ratios for DEM simulations of granular compacts, Lat. Am. J. "
             "Solids Struct. 13 (2016) 23-50")

_LAYER_VARS = {
    "added": ("1", "particles added by RSA in the layer"),
    "height": ("m", "bed height after settling, by the stop rule"),
    "height_max": ("m", "max(z + r) after settling"),
    "kinetic_energy": ("J", "kinetic energy at the end of the settling stage"),
    "wall_time": ("s", "wall-clock time of the layer (RSA and settling)"),
    "steps": ("1", "time steps of the settling stage"),
    "tries": ("1", "centres drawn by RSA"),
}


def global_attributes(title: str) -> dict[str, Any]:
    """CF global attributes (title, source, history, references, Conventions)."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {"title": title, "source": f"pypack {__version__}",
            "history": f"{stamp} created by pypack {__version__}",
            "references": REFERENCE, "Conventions": "CF-1.10"}


def pack_to_dataset(pack: Any) -> xr.Dataset:
    """The pack as a Dataset with units and long names on every variable."""
    dim = pack.scene.domain.dimension
    data: dict[str, Any] = {}
    for a in range(dim):
        data[AXES[a]] = ("particle", pack.positions[:, a],
                         {"units": "m", "long_name": f"centre {AXES[a]} coordinate"})
        data["v" + AXES[a]] = ("particle", pack.velocities[:, a],
                               {"units": "m s-1", "long_name": f"velocity along {AXES[a]}"})
    data["radius"] = ("particle", pack.radii, {"units": "m", "long_name": "particle radius"})
    data["layer_index"] = ("particle", pack.layer.astype(np.int32),
                           {"units": "1", "long_name": "layer the particle was added in"})
    if pack.spins is not None:
        if dim == 2:
            data["spin"] = ("particle", pack.spins,
                            {"units": "rad s-1", "long_name": "spin normal to the plane"})
        else:
            for a in range(3):
                data["spin_" + AXES[a]] = ("particle", pack.spins[:, a],
                                           {"units": "rad s-1",
                                            "long_name": f"spin about {AXES[a]}"})
    for key, (units, long_name) in _LAYER_VARS.items():
        data["layer_" + key] = ("layer", pack.layers[key], {"units": units,
                                                           "long_name": long_name})
    data["phi"] = ((), pack.phi, {"units": "1",
                                  "long_name": "packing density below H_d (paper eq. 22)"})
    attrs = global_attributes("pypack particle pack")
    attrs["scene_toml"] = pack.scene.to_toml()
    attrs["info_json"] = json.dumps(pack.info)
    attrs["dimension"] = dim
    attrs.update(scene_attributes(pack.scene))
    return xr.Dataset(data, attrs=attrs)


def scene_attributes(scene: Scene) -> dict[str, Any]:
    """The scene at a glance, as global attributes of a pack file.

    Parameters
    ----------
    scene : Scene

    Returns
    -------
    dict with ``domain_shape`` (``"box"`` or ``"cylinder"``), ``domain_radius`` (R, m,
    only for a cylinder: a box has no such attribute), ``periodic`` (0 or 1) and
    ``size_law`` (``particles.distribution``).
    """
    dom = scene.domain
    attrs: dict[str, Any] = {"domain_shape": str(dom.shape)}
    if dom.cylinder:
        attrs["domain_radius"] = float(dom.radius)
    attrs["periodic"] = int(bool(dom.periodic))
    attrs["size_law"] = str(scene.particles.distribution)
    return attrs


def pack_fields(ds: xr.Dataset) -> dict[str, Any]:
    """The fields of the pack stored in ``ds``, as keyword arguments of
    :class:`pypack.results.Pack`."""
    scene = Scene.from_toml_text(ds.attrs["scene_toml"])
    dim = scene.domain.dimension
    positions = np.stack([ds[AXES[a]].values for a in range(dim)], axis=1)
    velocities = np.stack([ds["v" + AXES[a]].values for a in range(dim)], axis=1)
    spins = None
    if "spin" in ds:
        spins = ds["spin"].values.copy()
    elif "spin_x" in ds:
        spins = np.stack([ds["spin_" + a].values for a in AXES], axis=1)
    layers = {key: ds["layer_" + key].values.copy() for key in _LAYER_VARS}
    return {"scene": scene, "positions": positions, "radii": ds["radius"].values.copy(),
            "velocities": velocities, "spins": spins,
            "layer": ds["layer_index"].values.astype(np.int64),
            "phi": float(ds["phi"].values), "info": json.loads(ds.attrs["info_json"]),
            "layers": layers}


#: What reads each kind of pypack file (for the message on a file of the other kind).
_READERS = {"pack": "`pypack export` (or pypack.Pack.from_netcdf)",
            "study": "`pypack report` (or pypack.open_study)"}
_WRITERS = {"pack": "`pypack pack -o`", "study": "`pypack study`"}
_REQUIRED = {
    "pack": ("x", "y", "vx", "vy", "radius", "layer_index", *("layer_" + k for k in _LAYER_VARS)),
    "study": ("n_particles", "n_layers", "wall_time", "x", "y", "z", "radius", "layer_index",
              "scene_toml", "dimension"),
}


def _kind_of(ds: xr.Dataset) -> str | None:
    """``"pack"``, ``"study"`` or None: which pypack file ``ds`` looks like."""
    if "phi" not in ds.variables:
        return None
    if "pack" in ds["phi"].dims and "scene_toml" in ds.variables:
        return "study"
    if ds["phi"].ndim == 0 and "scene_toml" in ds.attrs:
        return "pack"
    return None


def _missing(ds: xr.Dataset, kind: str) -> str | None:
    """What a dataset lacks to be a pypack file of ``kind`` (None if nothing)."""
    if "phi" not in ds.variables:
        return "no variable phi"
    if kind == "pack":
        if ds["phi"].ndim:
            return f"phi has dimensions {ds['phi'].dims}, a pack's phi is a scalar"
        for attr in ("scene_toml", "info_json"):
            if attr not in ds.attrs:
                return f"no attribute {attr}"
    elif "pack" not in ds["phi"].dims:
        return "phi has no dimension pack"
    need = list(_REQUIRED[kind])
    if kind == "pack" and str(ds.attrs.get("dimension", "")) == "3":
        need += ["z", "vz"]
    for name in need:
        if name not in ds.variables:
            return f"no variable {name}"
    return None


def _check_readable(path: Path, expected: str) -> None:
    """Raise ParameterError unless ``path`` is an existing netCDF file."""
    if not path.exists():
        raise ParameterError(f"{path}: no such file (expected {expected})")
    if path.is_dir():
        raise ParameterError(f"{path}: is a folder, expected {expected}")
    try:
        first = head(path)
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read it: {cause(exc)}") from None
    if not is_netcdf(first):
        raise ParameterError(f"{path}: not a netCDF file (expected {expected}, found "
                             f"{describe(first)})")


def open_pypack_dataset(path: str | os.PathLike[str], kind: str) -> xr.Dataset:
    """Open a pack or study netCDF file written by pypack, loaded into memory.

    Parameters
    ----------
    path : the netCDF file
    kind : ``"pack"`` (written by ``pypack pack -o`` or :meth:`Pack.to_netcdf`; a study's
        part files are packs too) or ``"study"`` (written by ``pypack study``)

    Returns
    -------
    xarray.Dataset, every variable read (and its checksum verified), the file closed.

    Raises
    ------
    ParameterError
        Naming the file: missing, a folder, not a netCDF file (and the kind of file
        found), a netCDF file pypack did not write or that lacks a variable, a pypack
        file of the other kind (and the command that reads it), or damaged.
    """
    if kind not in _READERS:
        raise ParameterError(f"kind must be 'pack' or 'study', got {kind!r}")
    target = Path(path)
    expected = f"a pypack {kind} file written by {_WRITERS[kind]}"
    _check_readable(target, expected)
    try:
        ds = xr.open_dataset(target, engine="netcdf4")
    except (OSError, RuntimeError, ValueError) as exc:
        raise ParameterError(f"{target}: damaged or unreadable netCDF file ({exc})") from None
    with ds:
        found = _kind_of(ds)
        if found is not None and found != kind:
            raise ParameterError(
                f"{target}: this is a pypack {found} file, not a {kind} file; use "
                f"{_READERS[found]} for it")
        lacks = _missing(ds, kind)
        if lacks:
            ours = str(ds.attrs.get("source", "")).startswith("pypack")
            by = "" if ours else "pypack did not write it, "
            title = ds.attrs.get("title")
            titled = f"; its title: {title!r}" if title and not ours else ""
            raise ParameterError(f"{target}: not a pypack {kind} file ({by}{lacks}{titled})")
        try:
            return ds.load()
        except (OSError, RuntimeError, ValueError) as exc:
            raise ParameterError(
                f"{target}: damaged netCDF file: its data cannot be read ({exc}); the file "
                "was cut short or changed after it was written") from None


def read_pack_fields(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The fields of the pack in the netCDF file ``path`` (see :func:`pack_fields`);
    a ParameterError naming the file if it is not a pypack pack file."""
    ds = open_pypack_dataset(path, "pack")
    try:
        return pack_fields(ds)
    except (ParameterError, KeyError, ValueError) as exc:
        raise ParameterError(f"{path}: damaged pypack pack file: {exc}") from None


def verify_dataset(path: str | os.PathLike[str]) -> None:
    """Read every variable and attribute of a netCDF file, so that a failed Fletcher-32
    checksum (written by :func:`write_dataset`) or a damaged structure (a file cut
    short, overwritten or random bytes) is found now.

    Raises
    ------
    ParameterError
        Naming the file (and the variable) and the cause.
    """
    import netCDF4

    target = Path(path)
    _check_readable(target, "a netCDF file")
    try:
        nc = netCDF4.Dataset(target, "r")
    except (OSError, RuntimeError, ValueError) as exc:
        raise ParameterError(f"{target}: damaged netCDF file, it cannot be opened ({exc})"
                             ) from None
    try:
        name = "(attributes)"
        for attr in nc.ncattrs():
            nc.getncattr(attr)
        for var in nc.variables.values():
            name = var.name
            var.set_auto_maskandscale(False)
            var[...]
            for attr in var.ncattrs():
                var.getncattr(attr)
    except (OSError, RuntimeError, ValueError, IndexError) as exc:
        raise ParameterError(
            f"{target}: damaged netCDF file: variable {name!r} cannot be read ({exc}; a "
            "checksum or structure error: the file was cut short or changed after it "
            "was written)") from None
    finally:
        nc.close()


def _with_checksums(ds: xr.Dataset, checksum: bool) -> xr.Dataset:
    """A shallow copy of ``ds`` whose array variables are encoded with Fletcher-32 or,
    with ``checksum=False``, without (whatever the file they were read from had). HDF5
    cannot filter scalars: they are stored as they are."""
    out = ds.copy(deep=False)
    for var in out.variables.values():
        if var.ndim:
            enc = {k: v for k, v in var.encoding.items() if k != "contiguous"}
            enc["fletcher32"] = checksum
            var.encoding = enc
    return out


def _read_only(folder: Path) -> bool:
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def _free_bytes(folder: Path) -> int | None:
    try:
        return shutil.disk_usage(folder).free
    except OSError:
        return None


def _size_text(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"


def _write_failure(exc: BaseException, folder: Path, need: int, free_before: int | None
                   ) -> str | None:
    """The cause of a failed write in words, or None if ``exc`` is not an I/O failure."""
    if isinstance(exc, OSError) and exc.errno is not None and exc.errno > 0:
        if exc.errno == errno.ENOSPC:
            return "no space left on device"
        if exc.errno in (errno.EACCES, errno.EPERM) and _read_only(folder):
            return "read-only file system"      # the netCDF library reports EROFS so
        return os.strerror(exc.errno).lower()
    if not isinstance(exc, OSError | RuntimeError):
        return None
    free = _free_bytes(folder)
    if (free is not None and free < 64 * 1024) or (free_before is not None and
                                                   free_before < need):
        shown = f" ({_size_text(free_before)} were free)" if free_before is not None else ""
        return f"no space left on device{shown}"
    return str(exc)


def make_folder(target: Path) -> None:
    """Create the folder of ``target`` (and its parents); OutputError if it cannot be."""
    folder = target.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocker = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()),
                       folder)
        raise OutputError(f"cannot write {target}: its folder cannot be created, {blocker} "
                          "is a file, not a folder") from None
    except OSError as exc:
        raise OutputError(f"cannot write {target}: its folder {folder} cannot be created: "
                          f"{cause(exc)}") from None


#: Suffix of the temporary file a write goes through (see :func:`temp_file`).
TMP_SUFFIX = ".part"


def temp_pattern(path: str | os.PathLike[str], suffix: str = TMP_SUFFIX) -> str:
    """The glob pattern, in the folder of ``path``, of the temporary files of writes to
    ``path`` (:func:`temp_file`); a temporary file left behind is one a killed writer
    was filling."""
    return f".{glob.escape(_short_name(Path(path).name))}.*{glob.escape(suffix)}"


def remove_stale_temps(path: str | os.PathLike[str], suffix: str = TMP_SUFFIX) -> list[Path]:
    """Remove the temporary files of writes to ``path`` (:func:`temp_file`) whose writer
    process no longer runs (a write cut short by a kill); a live writer's stay. The
    caller holds ``path``'s lock. Returns the files removed."""
    import re

    import psutil

    target = Path(path)
    name = re.compile(rf"\.{re.escape(_short_name(target.name))}\.(\d+)\.[0-9a-f]{{12}}"
                      rf"{re.escape(suffix)}")
    removed = []
    for candidate in target.parent.glob(temp_pattern(target, suffix)):
        match = name.fullmatch(candidate.name)
        if match is None or psutil.pid_exists(int(match.group(1))):
            continue
        discard(candidate)
        removed.append(candidate)
    return removed


def _short_name(name: str, limit: int = 120) -> str:
    """``name`` cut to ``limit`` bytes, so that a temporary name stays a valid file name."""
    raw = os.fsencode(name)
    return name if len(raw) <= limit else os.fsdecode(raw[:limit])


def temp_file(path: str | os.PathLike[str], suffix: str = TMP_SUFFIX) -> Path:
    """Create a new, empty temporary file for a write to ``path``, in its folder (so that
    it can be renamed onto ``path``): ``.NAME.PID.RANDOM`` + ``suffix``, created
    exclusively, so that every writer has its own. Its mode is that of a new file
    (``0o666`` less the umask). The caller renames it into place or removes it."""
    target = Path(path)
    prefix = f".{_short_name(target.name)}.{os.getpid()}."
    while True:
        candidate = target.with_name(prefix + secrets.token_hex(6) + suffix)
        try:
            fd = os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return candidate


def fsync_folder(folder: str | os.PathLike[str]) -> None:
    """fsync a folder, so that a rename in it survives a crash; a file system that cannot
    fsync a folder (EINVAL, ENOTSUP) is left as it is."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EBADF):
            raise
    finally:
        os.close(fd)


def commit(tmp: str | os.PathLike[str], path: str | os.PathLike[str]) -> None:
    """fsync the finished temporary file ``tmp``, rename it onto ``path`` (atomic: a
    reader opens the old file or the new one) and fsync the folder."""
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    fsync_folder(Path(path).parent)


def write_dataset(ds: xr.Dataset, path: str | os.PathLike[str], checksum: bool = True,
                  finish: Callable[[Path], None] | None = None,
                  suffix: str = TMP_SUFFIX) -> None:
    """Write ``ds`` durably and atomically: to a temporary file of this call alone in the
    folder of ``path`` (:func:`temp_file`), fsync, rename onto ``path``, fsync the folder.
    A reader sees the old file or the new one, never a part of one; writers of the same
    path at the same time do not disturb each other (the last rename wins); an
    interrupted or failed write leaves the old file as it was and removes its temporary
    file (a killed one leaves it behind, matching :func:`temp_pattern`).

    Parameters
    ----------
    ds : the dataset
    path : the netCDF file to write (its folder is created)
    checksum : store every array variable with a Fletcher-32 checksum (netCDF4
        ``fletcher32``), so that damage is detected on read (:func:`verify_dataset`)
    finish : called with the temporary file once the dataset is written to it, before it
        is renamed into place (e.g. to add an attribute computed from the stored data)
    suffix : suffix of the temporary file

    Raises
    ------
    OutputError
        Naming the file and the cause (no space left on device, permission denied,
        read-only file system, ...); the temporary file is removed.
    """
    target = Path(path)
    make_folder(target)
    free_before = _free_bytes(target.parent)
    ds = _with_checksums(ds, checksum)
    tmp: Path | None = None
    try:
        tmp = temp_file(target, suffix)
        ds.to_netcdf(tmp, engine="netcdf4")
        if finish is not None:
            finish(tmp)
        commit(tmp, target)
    except BaseException as exc:
        if tmp is not None:
            discard(tmp)
        why = _write_failure(exc, target.parent, int(ds.nbytes), free_before)
        if why is None:
            raise
        raise OutputError(f"cannot write {target}: {why}") from exc


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Whether ``a`` and ``b`` name the same file: the same resolved path (symlinks and
    ``..`` followed) or, both existing, :func:`os.path.samefile` (hard links)."""
    a, b = Path(a), Path(b)
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_output(path: str | os.PathLike[str], *, inputs: Iterable[str | os.PathLike[str]] = (),
                 size: int = 0) -> Path:
    """Check, before computing, that ``path`` can be written.

    Its folder exists or is created, a file can be created there (a probe file is
    created and removed), it is not one of ``inputs`` (by resolved path and
    :func:`os.path.samefile`: another spelling, a symlink or a hard link of an input is
    refused), it is not a folder, and its file system has ``size`` bytes free.

    Parameters
    ----------
    path : the output file
    inputs : the files the run reads
    size : an estimate (an upper bound is fine) of the bytes the run will write there

    Returns
    -------
    Path of the output

    Raises
    ------
    OutputError
        Naming the output and the cause.
    """
    target = Path(path)
    if target.is_dir():
        raise OutputError(f"cannot write {target}: it is a folder; give the name of a file")
    for source in inputs:
        if same_file(target, Path(source)):
            raise OutputError(f"cannot write {target}: it is the input {source}; writing it "
                              "would destroy the input, choose another output file")
    make_folder(target)
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".probe",
                                     dir=target.parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"cannot write {target}: {cause(exc)}") from None
    free = _free_bytes(target.parent)
    if size > 0 and free is not None and free < size:
        raise OutputError(
            f"cannot write {target}: not enough free space on its file system "
            f"({_size_text(free)} free, the output needs about {_size_text(size)})")
    return target


def pack_size_bound(scene: Scene) -> int:
    """An upper bound, in bytes, of a pack file of ``scene``: the most particles of the
    smallest radius that fit below H_d plus one layer (at the densest packing of
    discs or spheres), 8 bytes for each of their variables, and the file's overhead."""
    dom = scene.domain
    dim = dom.dimension
    r = scene.particles.r_min
    height = dom.height + scene.layers.thickness
    if dim == 2:
        count = 0.9069 * dom.floor_area * height / (math.pi * r * r)
    else:
        count = 0.7405 * dom.floor_area * height / (4.0 / 3.0 * math.pi * r**3)
    variables = 2 * dim + 2 + (1 if dim == 2 else 3)
    layers = math.ceil(height / scene.layers.thickness) + 1
    return int(8 * math.ceil(count) * variables + 8 * len(_LAYER_VARS) * layers
               + 2048 * (variables + len(_LAYER_VARS)) + 64 * 1024)
