"""The ``pypack`` command (``pypack --help``; every command has ``--help``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .errors import PypackError


def _cmd_pack(args: argparse.Namespace) -> int:
    from .generate import generate
    from .scene import Scene

    scene = Scene.from_toml(args.scene)
    if args.rotations is not None:
        scene = scene.replace(**{"dynamics.rotations": args.rotations == "on"})
    if args.stop is not None:
        scene = scene.replace(**{"layers.stop": args.stop})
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


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import format_table, run_bench

    rows = run_bench(quick=args.quick, repeats=args.repeats)
    print(format_table(rows))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pypack",
        description="Dense random packs of spheres (3D) and discs (2D) for DEM: layers "
                    "placed by random sequential addition, each settled by gravity "
                    "(Campello & Cassares 2016).")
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
    p.add_argument("--threads", type=int, default=1, help="OpenMP threads (default 1)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_pack)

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
