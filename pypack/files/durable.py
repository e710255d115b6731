"""Durable writes: through a temporary file of the writer's own, fsync, atomic rename.

:func:`write_dataset` writes a dataset so that a reader sees the old file or the new
one and concurrent writers do not disturb each other, with Fletcher-32 checksums on
every array; :func:`check_output` checks before a long computation that its output can
be written; :func:`temp_file`, :func:`commit` and :func:`remove_stale_temps` are the
steps, for writers of other files. The lock that keeps a second pypack run out of an
output is :class:`pypack.files.locks.OutputLock`.
"""

from __future__ import annotations

import errno
import glob
import os
import secrets
import shutil
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import xarray as xr

from ..errors import OutputError, ParameterError
from ..formats import cause, discard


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


#: The suffixes of the netCDF files that ``pypack pack -o`` and ``pypack study -o`` write.
NETCDF_SUFFIXES = (".nc",)


def check_suffix(command: str, option: str, path: str, allowed: Sequence[str],
                  writes: str) -> None:
    """Refuse an output whose suffix is not one of ``allowed``: ``writes`` names the
    format the command would write (ParameterError, one line)."""
    suffix = Path(path).suffix.lower()
    if suffix not in allowed:
        found = f"the suffix {suffix!r}" if suffix else "no suffix"
        stem = Path(path).stem if suffix else Path(path).name
        raise ParameterError(f"{option} {path}: {command} writes {writes}, but the name "
                             f"has {found}; name the file with "
                             + (f"the suffix {allowed[0]}" if len(allowed) == 1 else
                                f"one of the suffixes {', '.join(allowed)}")
                             + f" (e.g. {stem}{allowed[0]})")


def image_suffixes() -> tuple[str, ...]:
    """The image formats matplotlib writes (png first), as suffixes."""
    from matplotlib.backend_bases import FigureCanvasBase

    found = sorted(f".{k}" for k in FigureCanvasBase.get_supported_filetypes())
    return (".png", *(k for k in found if k != ".png"))
