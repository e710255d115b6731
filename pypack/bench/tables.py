"""Tables of the benchmark and the workflows: CSV files, markdown tables, numbers in a
few significant digits, and the command line that made them, all written one way."""

from __future__ import annotations

import csv
import math
import os
import shlex
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["command_line", "csv_value", "markdown_table", "significant", "write_csv",
           "write_report"]


def csv_value(value: Any, digits: int | None = 6) -> Any:
    """A value as a CSV cell: a float (not a bool or int) with ``digits`` significant
    digits (``None``: as Python writes it, every digit), anything else as it is."""
    if digits is not None and isinstance(value, float):
        return f"{value:.{digits}g}"
    return value


def write_csv(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]], *,
              fields: Sequence[str] | None = None, digits: int | None = 6,
              lead: Mapping[str, Any] | None = None, extra: str = "raise") -> Path | None:
    """Write ``rows`` as a CSV file with a header line.

    Parameters
    ----------
    path : the file (its folder must exist)
    rows : sequence of mappings, one per line
    fields : the columns, in order; default the keys of the first row (after ``lead``)
    digits : significant digits of the float cells (:func:`csv_value`); None: all
    lead : columns put before every row's own (e.g. the run a row belongs to)
    extra : ``"raise"`` (a row with a key not in ``fields`` is an error) or ``"ignore"``

    Returns
    -------
    Path of the file, or None when there are no rows (nothing is written).
    """
    if not rows:
        return None
    full = [{**(lead or {}), **row} for row in rows]
    columns = list(fields) if fields is not None else list(full[0])
    target = Path(path)
    with target.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, extrasaction=extra)  # type: ignore[arg-type]
        writer.writeheader()
        for row in full:
            writer.writerow({k: csv_value(v, digits) for k, v in row.items()})
    return target


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A markdown table: the header line, the rule and one line per row (cells written
    with ``str``; a ``|`` inside a cell becomes ``/``)."""
    def line(cells: Iterable[Any]) -> str:
        return "| " + " | ".join(str(c).replace("|", "/") for c in cells) + " |"

    return "\n".join([line(header), "|" + "---|" * len(header), *(line(r) for r in rows)])


def significant(value: float | None, digits: int = 2) -> str:
    """A number in ``digits`` significant digits, in exponent form below 1e-3 and from
    1e4 on; ``"0"`` for zero, ``"–"`` for None or NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if value == 0:
        return "0"
    if 1e-3 <= abs(value) < 1e4:
        return f"{value:.{digits}g}"
    return f"{value:.{max(digits - 1, 0)}e}"


def command_line(script: str | os.PathLike[str], argv: Sequence[str] | None = None) -> str:
    """The command that runs ``script`` with ``argv`` (default: this process's
    arguments), as a reader would type it from the top of the checkout:
    ``python workflows/scale/run.py --quick``. The script is named relative to the
    checkout (or by its file name outside one), so no machine's path is shown."""
    path = Path(script).resolve()
    shown = path.name
    for parent in path.parents:
        if (parent / ".git").exists() or (parent / "pyproject.toml").is_file():
            shown = path.relative_to(parent).as_posix()
            break
    args = list(sys.argv[1:] if argv is None else argv)
    return f"python {shown}" + (" " + shlex.join(args) if args else "")


def write_report(path: str | os.PathLike[str], lines: Sequence[str]) -> str:
    """Write the markdown ``lines`` (one per line) to ``path``, creating its folder, print
    them, and return the text."""
    text = "\n".join(lines) + "\n"
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    return text
