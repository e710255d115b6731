"""The command that resumes an interrupted study: light (the standard library only), so
that the command line can print it whatever was interrupted, even an import."""

from __future__ import annotations

import os
import shlex
from typing import Any


def resume_command(study: str | os.PathLike[str] | None, out: str | os.PathLike[str], *,
                   workers: int = 1, scheduler: Any = None, threads: int = 1,
                   fast: bool = False) -> str:
    """The command that resumes the study file ``study`` into ``out`` with the same
    options, quoted for a POSIX shell (or how to resume through the API when the study
    was not read from a file)."""
    if not study:
        return "run_study(..., resume=True) with the same study and output"
    cmd = ["pypack", "study", str(study), "-o", str(out)]
    if isinstance(scheduler, str):
        cmd += ["--scheduler", scheduler]
    elif workers > 1:
        cmd += ["--workers", str(workers)]
    if threads != 1:
        cmd += ["--threads", str(threads)]
    if fast:
        cmd += ["--fast"]
    return shlex.join([*cmd, "--resume"])
