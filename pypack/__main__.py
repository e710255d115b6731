"""``python -m pypack``: the ``pypack`` command."""

import sys

from .cli import main

sys.exit(main())
