"""Run every exported pack in its client and write results/clients.md.

Builds small settled packs (box, cylinder, periodic box, 2D box), exports each in every
format its client takes, runs LAMMPS (pip wheel), LIGGGHTS and Yade (Debian packages)
where installed, reads the viewer files in OVITO, and tabulates particles kept and the
median displacement over the run.

Usage::

    python workflows/clients/run.py [--duration 1.0]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent / "tests"))

from export_clients import displacement, lammps_env, lammps_exe, read_dump, run, settled_pack  # noqa: E402

import pypack  # noqa: E402
from pypack import export  # noqa: E402


def version(cmd: list[str], marker: str) -> str:
    """The first output line of ``cmd`` that holds ``marker``."""
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=60,
                             env=lammps_env()).stdout
    except (OSError, subprocess.TimeoutExpired):
        return "not installed"
    return next((line.strip() for line in out.splitlines() if marker in line), "unknown")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=1.0)
    args = parser.parse_args()
    rows = []
    for name in ("box", "cylinder", "periodic", "box2d"):
        pack = settled_pack(name)
        d = 2.0 * float(np.mean(pack.radii))
        jobs = []
        if lammps_env() is not None:
            for law in ("mindlin", "sliding"):
                jobs.append((f"LAMMPS {law}", "lammps", {"law": law, "velocities": True},
                             [lammps_exe() or "lmp", "-in", "pack.in", "-log", "none",
                              "-var", "duration", repr(args.duration)], "pack.final.dump"))
        if shutil.which("liggghts") and pack.scene.domain.dimension == 3:
            jobs.append(("LIGGGHTS", "liggghts", {"velocities": True},
                         ["liggghts", "-in", "pack.liggghts", "-log", "none", "-var",
                          "duration", repr(args.duration)], "pack.final.dump"))
        if shutil.which("yade") and pack.scene.domain.dimension == 3 \
                and not pack.scene.domain.periodic:
            jobs.append(("Yade", "yade", {}, ["yade", "-n", "-x", "pack.yade.py",
                                              repr(min(args.duration, 0.3))],
                         "pack.final.txt"))
        for label, fmt, options, cmd, result in jobs:
            with tempfile.TemporaryDirectory() as tmp:
                folder = Path(tmp)
                export.export(pack, fmt, folder / f"pack{export.SUFFIXES[fmt]}", **options)
                run(cmd, folder, env=lammps_env())
                if result.endswith(".dump"):
                    cols, _, _ = read_dump(folder / result)
                    after = np.column_stack([cols["x"], cols["y"], cols["z"]])
                else:
                    after = np.loadtxt(folder / result)[:, :3]
            moved = displacement(pack, after)
            rows.append(f"| {name} | {label} | {len(pack.radii)} | {len(after)} | "
                        f"{np.median(moved) / d:.2e} | {moved.max() / d:.2e} |")
            print(rows[-1], flush=True)
    versions = [f"pypack {pypack.__version__}",
                f"LAMMPS: {version([lammps_exe() or 'lmp', '-h'], 'Large-scale')}",
                f"LIGGGHTS: {version(['liggghts', '-log', 'none', '-h'], 'LIGGGHTS')}",
                f"Yade: {version(['yade', '--version'], 'Yade')}"]
    for dist in ("lammps", "ovito", "vtk"):
        try:
            versions.append(f"{dist} (pip) {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{dist}: not installed")
    out = HERE / "results" / "clients.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("# Exported packs in their clients\n\n" + "; ".join(versions) + "\n\n"
                   f"Run: `python workflows/clients/run.py --duration {args.duration:g}` "
                   "(Yade at most 0.3 s). Displacements in mean diameters d.\n\n"
                   "| pack | client | particles | kept | median displacement / d "
                   "| largest / d |\n|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
