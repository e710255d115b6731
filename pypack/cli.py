"""The ``pypack`` command (``pypack --help``; every command has ``--help``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ._version import __version__
from .errors import PypackError


def _cmd_pack(args: argparse.Namespace) -> int:
    from .generate import generate
    from .scene import Scene

    scene = Scene.from_toml(args.scene)
    if args.rotations is not None:
        scene = scene.replace(**{"dynamics.rotations": args.rotations == "on"})
    if args.stop is not None:
        scene = scene.replace(**{"layers.stop": args.stop})
    if args.fast:
        scene = scene.fast()
    pack = generate(scene, seed=args.seed, progress=not args.quiet, threads=args.threads)
    info = pack.info
    dim = scene.domain.dimension
    unit = "m^2" if dim == 2 else "m^3"
    print(f"phi = {pack.phi:.4f}   (packing density below H_d = {scene.domain.height:g} m, "
          f"{'disc areas' if dim == 2 else 'sphere volumes'} per {unit})")
    print(f"N = {info['n_particles']} particles, {info['n_layers']} layers, bed height "
          f"{info['height']:.4f} m ({scene.layers.stop} rule), max(z + r) = "
          f"{info['height_max']:.4f} m")
    print(f"{info['steps']} steps of dt = {info['dt']:.3g} s, max overlap "
          f"{info['max_overlap']:.2e} r; wall time {info['wall_time_s']:.2f} s "
          f"({info['particle_steps'] / max(info['wall_time_s'], 1e-12) / 1e6:.2f} M "
          "particle-steps/s)")
    if args.output:
        pack.to_netcdf(args.output)
        print(f"wrote {args.output}")
    if args.plot:
        from .plot import save_pack_figure
        save_pack_figure(pack, args.plot, color_by=args.color_by)
        print(f"wrote {args.plot}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from .study import run_study, summary

    ds = run_study(args.study, args.output, workers=args.workers, scheduler=args.scheduler,
                   resume=args.resume, threads=args.threads)
    s = summary(ds)
    total = float(ds.wall_time.sum())
    print(f"wrote {args.output}: {int(ds.phi.size)} packs, {total:.1f} s of pack wall time "
          f"in all")
    dims = [d for d in ds.phi.dims if d != "pack"]
    for idx in np.ndindex(*[ds.sizes[d] for d in dims]):
        where = {d: ds[d].values[i].item() for d, i in zip(dims, idx, strict=True)}
        cell = s.sel(**where)
        label = ", ".join(f"{k}={v}" for k, v in where.items()) or "all"
        print(f"  {label}: phi = {float(cell['mean']):.4f} ± {float(cell['std']):.4f} "
              f"(CV {float(cell['cv']):.4f}), {float(cell['wall_time']):.1f} s per pack")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import write_report
    from .study import open_study

    for path in write_report(open_study(args.study), args.output):
        print(f"wrote {path}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .export import SUFFIXES, export
    from .results import Pack

    pack = Pack.from_netcdf(args.pack)
    out = args.output or str(Path(args.pack).with_suffix(SUFFIXES[args.format]))
    export(pack, args.format, out)
    print(f"wrote {out} ({args.format}, {pack.radii.size} particles)")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import format_table, run_bench

    rows = run_bench(quick=args.quick, repeats=args.repeats, progress=sys.stderr.isatty())
    print(format_table(rows))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pypack",
        description="Dense random packs of spheres (3D) and discs (2D) for DEM: layers "
                    "placed by random sequential addition, each settled by gravity "
                    "(Campello & Cassares 2016).")
    parser.add_argument("--version", action="version", version=f"pypack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("pack", help="generate one pack from a scene TOML",
                       description="Generate one pack (Algorithm 1) and print phi, N, "
                                   "layers, height and wall time.")
    p.add_argument("scene", help="scene TOML file (SI units)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("-o", "--output", help="write the pack to this netCDF file")
    p.add_argument("--plot", help="draw the pack into this PNG file")
    p.add_argument("--color-by", choices=("radius", "layer"), default="radius",
                   help="colour of 2D discs in --plot (default radius)")
    p.add_argument("--rotations", choices=("on", "off"),
                   help="override dynamics.rotations of the scene")
    p.add_argument("--stop", choices=("surface", "max"), help="override layers.stop")
    p.add_argument("--fast", action="store_true",
                   help="0.7 s settling per layer and dt = t_c/3.2 (about half the cost; "
                        "see README, accuracy)")
    p.add_argument("--threads", type=int, default=1, help="OpenMP threads (default 1)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_pack)

    st = sub.add_parser("study", help="run a parameter study into one netCDF ensemble",
                        description="Run every cell of a study TOML (packs per cell, sweeps) "
                                    "as independent tasks; each finished pack is written at "
                                    "once to OUT.parts/, so an interrupted study resumes.")
    st.add_argument("study", help="study TOML file")
    st.add_argument("-o", "--output", required=True, help="the ensemble netCDF file")
    st.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    st.add_argument("--scheduler", help="Dask scheduler address (runs on that cluster)")
    st.add_argument("--resume", action="store_true", help="keep finished packs, run the rest")
    st.add_argument("--threads", type=int, default=1, help="OpenMP threads per pack")
    st.set_defaults(func=_cmd_study)

    rp = sub.add_parser("report", help="markdown tables and figures of a study",
                        description="Write tables.md (like the paper's Tables 1-4, beside "
                                    "the paper's values where a cell is a paper example), "
                                    "phi.png and snapshots.png.")
    rp.add_argument("study", help="study netCDF file written by 'pypack study'")
    rp.add_argument("-o", "--output", default="report", help="output folder (default report/)")
    rp.set_defaults(func=_cmd_report)

    ex = sub.add_parser("export", help="write a pack for LAMMPS, ParaView (VTK) or as CSV",
                        description="Export a pack netCDF file: a LAMMPS data file "
                                    "(atom_style sphere), a VTK PolyData file (.vtp) with "
                                    "radius point data, or CSV.")
    ex.add_argument("pack", help="pack netCDF file written by 'pypack pack -o'")
    ex.add_argument("--format", required=True, choices=("lammps", "vtk", "csv"))
    ex.add_argument("-o", "--output", help="output file (default: the pack's name with the "
                                           "format's suffix)")
    ex.set_defaults(func=_cmd_export)

    b = sub.add_parser("bench", help="throughput in particle-steps per second",
                       description="Measure particle-steps per second on settled 2D and 3D "
                                   "beds, per physics term, per thread count and against N.")
    b.add_argument("--quick", action="store_true", help="smaller beds, fewer steps (~30 s)")
    b.add_argument("--repeats", type=int, default=3, help="repeats per figure (median)")
    b.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except PypackError as exc:
        print(f"pypack: error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError) as exc:
        print(f"pypack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
