"""Write a Fortran source with its `include 'file'` lines replaced by the file's text.

meson does not track Fortran `include` files as dependencies, so the two dimension
modules (pypack_integrate_2d/3d) are expanded from their .f90.in wrapper and the shared
body pypack_integrate.inc (which includes pypack_pair_row.inc twice) at build time;
all inputs are tracked.
usage: python expand_include.py WRAPPER.f90.in OUTPUT.f90
"""

import re
import sys
from pathlib import Path

wrapper, output = Path(sys.argv[1]), Path(sys.argv[2])


def expand(path: Path) -> str:
    """The file's text with its include lines replaced, included files expanded too."""
    lines = []
    for line in path.read_text().splitlines(keepends=True):
        match = re.match(r"\s*include\s+'([^']+)'", line)
        lines.append(expand(path.parent / match.group(1)) if match else line)
    return "".join(lines)


output.write_text(expand(wrapper))
