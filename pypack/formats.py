"""What kind of file a path holds, from its first bytes, for error messages that name the
kind of file expected and the kind found (a TOML scene given where a netCDF pack is
expected, a UTF-16 TOML file, a PNG given as a scene, ...)."""

from __future__ import annotations

import contextlib
import os
import re
import tomllib
from pathlib import Path
from typing import Any

from .errors import ParameterError

#: First bytes of HDF5 (netCDF-4) files; HDF5 also allows it at 512, 1024, 2048, ...
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: First bytes of classic, 64-bit offset and CDF-5 netCDF files.
CDF_SIGNATURES = (b"CDF\x01", b"CDF\x02", b"CDF\x05")

_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"PK\x03\x04", "a ZIP archive"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"%PDF", "a PDF document"),
    (b"\x7fELF", "an executable"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"\x93NUMPY", "a NumPy .npy file"),
)
_HEAD = 4096


def head(path: str | os.PathLike[str], size: int = _HEAD) -> bytes:
    """The first ``size`` bytes of the file at ``path`` (fewer if it is shorter)."""
    with open(path, "rb") as fh:
        return fh.read(size)


def is_netcdf(data: bytes) -> bool:
    """Whether ``data`` (the first bytes of a file) starts a netCDF or HDF5 file."""
    if data.startswith(CDF_SIGNATURES):
        return True
    return any(data[off:off + 8] == HDF5_SIGNATURE for off in (0, 512, 1024, 2048))


def utf16_encoding(data: bytes) -> str | None:
    """``"UTF-16"`` or ``"UTF-32"`` if ``data`` looks like text in that encoding (with a
    byte order mark, or without one but with a NUL byte beside every ASCII letter)."""
    if data.startswith((b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff")):
        return "UTF-32"
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        return "UTF-16"
    pairs = len(data) // 2
    if pairs >= 2:
        even, odd = data[0:2 * pairs:2], data[1:2 * pairs:2]
        if even.count(0) > 0.4 * pairs or odd.count(0) > 0.4 * pairs:
            return "UTF-16"
    return None


def describe(data: bytes) -> str:
    """The kind of file whose first bytes are ``data``, for a message: ``"an empty
    file"``, ``"a netCDF file"``, ``"a UTF-16 text file"``, ``"a TOML file"``, ``"a text
    file"``, ``"a text file not in UTF-8"``, ``"a PNG image"``, ... or ``"binary
    data"``."""
    if not data:
        return "an empty file"
    if is_netcdf(data):
        return "a netCDF file"
    for magic, kind in _MAGIC:
        if data.startswith(magic):
            return kind
    enc = utf16_encoding(data)
    if enc:
        return f"a {enc} text file"
    text = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if b"\x00" in text:
        return "binary data"
    try:
        decoded = text.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(text) - 4:      # not just a character cut by the head's end
            printable = sum(32 <= b < 127 or b in b"\t\r\n" for b in text)
            return "a text file not in UTF-8" if printable > 0.9 * len(text) else "binary data"
        decoded = text[:exc.start].decode("utf-8")
    if len(data) < _HEAD:
        try:
            tomllib.loads(decoded)
        except tomllib.TOMLDecodeError:
            return "a text file"
        return "a TOML file"
    return "a text file"


def describe_path(path: str | os.PathLike[str]) -> str:
    """:func:`describe` of the file at ``path`` (``"a folder"`` for a directory)."""
    if os.path.isdir(path):
        return "a folder"
    return describe(head(path))


def _position(text: str, index: int) -> tuple[int, int]:
    """1-based (line, column) of character ``index`` of ``text``."""
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


def _toml_error(path: str, text: str, exc: Exception) -> ParameterError:
    """A ParameterError naming the file, line and column of a TOML syntax error."""
    message = getattr(exc, "msg", None) or str(exc)
    line = getattr(exc, "lineno", None)
    column = getattr(exc, "colno", None)
    found = re.search(r"\s*\(at (?:line (\d+), column (\d+)|end of document)\)$", message)
    if found:
        message = message[:found.start()]
        if found.group(1):
            line, column = int(found.group(1)), int(found.group(2))
    end = line is None                     # at the end of the document
    if end:
        line, column = _position(text, len(text))
    lines = text.splitlines()
    source = lines[line - 1].strip() if 0 < line <= len(lines) else ""
    if message == "Cannot overwrite a value" or message.startswith("Duplicate inline table key"):
        key = re.match(r"\s*([^=\[\]]+?)\s*=", source)
        message = f"duplicate key {key.group(1)!r}" if key else "duplicate key"
    elif (declared := re.match(r"Cannot declare \((.*)\) twice", message)):
        names = re.findall(r"'([^']*)'", declared.group(1))
        message = f"duplicate table [{'.'.join(names)}]"
    else:
        message = message[:1].lower() + message[1:]
    where = f"line {line}, column {column}" + (" (the end of the file)" if end else "")
    shown = f" (the line reads {source!r})" if source and not end else ""
    return ParameterError(f"{path}, {where}: invalid TOML: {message}{shown}")


def read_toml(path: str | os.PathLike[str], what: str = "a TOML file"
              ) -> tuple[dict[str, Any], str]:
    """Read a TOML file: its tables and its text.

    UTF-8, with or without a byte order mark. Every failure is a ParameterError naming
    the file: not found, a folder, not readable, UTF-16 or other non-UTF-8 text, another
    kind of file (netCDF, image, ...), or a TOML syntax error or duplicate key (with the
    line and column).

    Parameters
    ----------
    path : the TOML file
    what : the kind of file expected, for the messages (e.g. ``"a scene TOML file"``)

    Returns
    -------
    (data, text) : the parsed tables and the decoded text (without the BOM)

    Raises
    ------
    ParameterError
    """
    name = os.fspath(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise ParameterError(f"{name}: no such file (expected {what})") from None
    except IsADirectoryError:
        raise ParameterError(f"{name}: is a folder, expected {what}") from None
    except OSError as exc:
        raise ParameterError(f"{name}: cannot read it: {cause(exc)}") from None
    kind = describe(raw[:_HEAD])
    if "UTF-16" in kind or "UTF-32" in kind:
        encoding = "UTF-32" if "UTF-32" in kind else "UTF-16"
        raise ParameterError(f"{name}: the file is {encoding} text; TOML files must be UTF-8 "
                             "(save it as UTF-8)")
    if kind not in ("an empty file", "a text file", "a TOML file", "a text file not in UTF-8"):
        raise ParameterError(f"{name}: expected {what}, found {kind}")
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = raw[:exc.start].decode("utf-8", "replace")
        line, column = _position(before, len(before))
        raise ParameterError(
            f"{name}, line {line}, column {column}: not UTF-8 text (byte "
            f"0x{raw[exc.start]:02x}); TOML files must be UTF-8 (save it as UTF-8)") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise _toml_error(name, text, exc) from None


def load_toml(path: str | os.PathLike[str], what: str = "a TOML file") -> dict[str, Any]:
    """The tables of a TOML file; errors as in :func:`read_toml`."""
    return read_toml(path, what)[0]


def cause(exc: OSError) -> str:
    """The cause of an OSError in words, e.g. ``"permission denied"``."""
    text = exc.strerror or str(exc)
    return text[:1].lower() + text[1:]


def discard(path: str | os.PathLike[str]) -> None:
    """Remove the file ``path`` if it exists; never raises (cleanup after a failure)."""
    with contextlib.suppress(OSError):
        os.unlink(path)
