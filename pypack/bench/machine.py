"""What the figures of a benchmark or a workflow were measured on: the machine
(:func:`machine_info`, :func:`format_machine`) and the code (:func:`revision`)."""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import psutil

from .beds import available_cores

__all__ = ["format_machine", "machine_info", "revision"]


def _cpu_model() -> str:
    """The CPU's model name: psutil does not give it, so the first ``model name`` of
    ``/proc/cpuinfo`` on Linux, else :func:`platform.processor`."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                if key.strip() == "model name":
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine_info() -> dict[str, Any]:
    """The machine the figures come from: CPU model, cores, Python and platform.

    Returns
    -------
    dict
        ``cpu`` (model name), ``logical_cpus``, ``physical_cores`` (None where unknown),
        ``usable_cpus`` (this process's affinity), ``mhz`` (current clock, None where
        unknown), ``platform``, ``python``, ``numpy``, ``load_average`` (1 minute; other
        work on the machine makes the figures noisy; None where unknown).
    """
    try:
        freq = psutil.cpu_freq()
    except (NotImplementedError, OSError):
        freq = None
    try:
        load: float | None = psutil.getloadavg()[0]
    except (AttributeError, OSError):
        load = None
    return {
        "cpu": _cpu_model(), "logical_cpus": psutil.cpu_count(),
        "physical_cores": psutil.cpu_count(logical=False), "usable_cpus": available_cores(),
        "mhz": freq.current if freq is not None and freq.current else None,
        "platform": platform.platform(), "python": platform.python_version(),
        "numpy": np.__version__, "load_average": load,
    }


def format_machine(info: dict[str, Any] | None = None) -> str:
    """One line naming the machine.

    Parameters
    ----------
    info : dict, optional
        From :func:`machine_info`; this machine's, now, by default.

    Returns
    -------
    str
    """
    m = machine_info() if info is None else info
    cores = f"{m['physical_cores']} physical cores, " if m["physical_cores"] else ""
    mhz = f" at {m['mhz']:.0f} MHz" if m["mhz"] else ""
    load = f"; load average {m['load_average']:.2f}" if m.get("load_average") is not None \
        else ""
    return (f"{m['cpu']}{mhz}; {cores}{m['logical_cpus']} logical CPUs "
            f"({m['usable_cpus']} usable); {m['platform']}; Python {m['python']}, "
            f"NumPy {m['numpy']}{load}")


def revision(where: str | Path | None = None) -> str:
    """The git commit of the checkout that holds ``where`` (default: this package), with
    ``" + changes"`` when its tracked files differ from it.

    Parameters
    ----------
    where : path, optional
        A file or folder inside the checkout.

    Returns
    -------
    str
        E.g. ``"3c8b2d3"`` or ``"3c8b2d3 + changes"``; ``""`` outside a git checkout
        (an installed pypack) or without git.
    """
    folder = Path(where if where is not None else __file__).resolve()
    if not folder.is_dir():
        folder = folder.parent

    def git(*args: str) -> str:
        try:
            out = subprocess.run(["git", "-C", str(folder), *args], capture_output=True,
                                 text=True, check=False, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return ""
        return out.stdout.strip() if out.returncode == 0 else ""

    commit = git("rev-parse", "--short", "HEAD")
    if not commit:
        return ""
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return f"{commit} + changes" if dirty else commit
