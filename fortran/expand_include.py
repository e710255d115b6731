"""Write a Fortran source with its `include 'file'` lines replaced by the file's text.

meson does not track Fortran `include` files as dependencies, so the two dimension
modules (pypack_integrate_2d/3d) are expanded from their .f90.in wrapper and the shared
body pypack_integrate.inc at build time; both inputs are tracked.
usage: python expand_include.py WRAPPER.f90.in OUTPUT.f90
"""

import re
import sys
from pathlib import Path

wrapper, output = Path(sys.argv[1]), Path(sys.argv[2])
lines = []
for line in wrapper.read_text().splitlines(keepends=True):
    match = re.match(r"\s*include\s+'([^']+)'", line)
    if match:
        lines.append((wrapper.parent / match.group(1)).read_text())
    else:
        lines.append(line)
output.write_text("".join(lines))
