"""The ``pypack`` command (``pypack --help``; every command has ``--help``).

One error style: a user's error (a wrong file, a bad TOML, an option out of range, an
output that cannot be written) prints ``pypack: error: ...`` and exits with 2, never a
traceback (``pypack --debug COMMAND`` shows it); warnings print as ``pypack: warning:
...``; an interrupt (Ctrl-C, SIGTERM or SIGHUP, from start-up on) prints one line, saying
how to resume a study, and exits with 128 + the signal's number (130, 143, 129).
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import dataclasses
import os
import signal
import sys
import tomllib
import traceback
import warnings
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from ._version import __version__
from .errors import PypackError, RunInterrupted

#: Exit status of a user's error and of an interrupted run (128 + SIGINT).
EXIT_ERROR = 2
EXIT_INTERRUPTED = 128 + signal.SIGINT


def _integer(low: int, what: str = "") -> Callable[[str], int]:
    """An argparse type: an integer >= ``low`` (``what`` names the values, e.g.
    ``"seeds"``; the message then reads "seeds are integers >= 0")."""
    rule = f"{what} are integers >= {low}" if what else f"must be an integer >= {low}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"{rule}, got {text!r}")
        return value

    return parse


def _threads(text: str) -> int | str:
    """An argparse type: an integer >= 1, or "auto" (the cores free now)."""
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be an integer >= 1 or "auto", got {text!r}')
    return value


def _say(args: argparse.Namespace, text: str, detail: bool = False) -> None:
    """A line of the command's normal output (not with --quiet), or of its detail (only
    with --verbose)."""
    if (args.verbose if detail else not args.quiet):
        print(text, flush=True)


def _wrote(args: argparse.Namespace, path: Any, what: str = "") -> None:
    """The result: ``wrote PATH (what)``, or with --quiet the path alone."""
    print(path if args.quiet else f"wrote {path}{f' ({what})' if what else ''}", flush=True)


def _cmd_pack(args: argparse.Namespace) -> int:
    if args.engine == "lammps":    # under mpiexec: rank 0 runs the command, the rest settle
        from .peer.stages import on_ranks

        return on_ranks(lambda: _pack(args))
    return _pack(args)


def _pack(args: argparse.Namespace) -> int:
    from .files import durable
    from .files.durable import OutputError, check_output, same_file
    from .files.schema import pack_size_bound
    from .scene.container import Scene

    if args.output:
        durable.check_suffix("pypack pack", "-o", args.output, durable.NETCDF_SUFFIXES,
                             "a netCDF pack file")
    if args.plot:
        durable.check_suffix("pypack pack", "--plot", args.plot, durable.image_suffixes(),
                             "an image in a format matplotlib writes (.png, .pdf, .svg, ...)")
    scene = Scene.from_toml(args.scene)
    if args.rotations is not None:
        scene = scene.replace(**{"dynamics.rotations": args.rotations == "on"})
    if args.stop is not None:
        scene = scene.replace(**{"layers.stop": args.stop})
    if args.fast:
        scene = scene.fast()
    if args.output and args.plot and same_file(args.output, args.plot):
        raise OutputError(f"-o and --plot name the same file {args.output}")
    if args.output:
        check_output(args.output, inputs=[args.scene], size=pack_size_bound(scene))
    if args.plot:
        check_output(args.plot, inputs=[args.scene])
    with contextlib.ExitStack() as held:
        if args.output:           # a second writer of the same file is refused
            from .files.durable import remove_stale_temps
            from .files.locks import OutputLock
            held.enter_context(OutputLock(args.output, _log, command="pypack pack"))
            remove_stale_temps(args.output)        # what a killed run left beside it
        return _run_pack(args, scene)


def _log(message: str) -> None:
    print(f"pypack: {message}", file=sys.stderr, flush=True)


def _run_pack(args: argparse.Namespace, scene: Any) -> int:
    from .bench.speed import measured_speed, needs_speed
    from .packing.estimate import check_cost, estimate
    from .packing.generate import generate

    if args.threads == "auto":       # decided once, from the cores free now
        from .native.threads import resolve_threads

        args.threads = resolve_threads("auto")
        _say(args, f"threads: auto -> {args.threads} (the cores free now)")
    est = estimate(scene, args.threads)
    if args.engine == "lammps":      # LAMMPS's speed is not this build's: no time estimate
        _say(args, f"about {est.n_particles} particles, {est.n_layers} layers; settled by LAMMPS")
    else:
        if needs_speed([est]):            # measured once per build, then stored
            est = estimate(scene, args.threads,
                           speed=measured_speed(scene.domain.dimension, args.threads))
        _say(args, str(est))
        _say(args, detail=True, text=f"  from {est.speed / 1e6:.2f} M particle-steps/s ("
                f"{'measured' if est.speed_measured else 'nominal'}), dt = {est.dt:.3g} s")
        check_cost(est, yes=args.yes)
    pack = generate(scene, seed=args.seed, threads=args.threads, cost=est, engine=args.engine,
                    progress=not (args.quiet or args.verbose),   # verbose: a line per stage
                    on_stage=(lambda st: print(st.summary(), flush=True)) if args.verbose
                    else None)
    info = pack.info
    dim = scene.domain.dimension
    unit = "m^2" if dim == 2 else "m^3"
    if args.quiet and not (args.output or args.plot):
        print(f"phi = {pack.phi:.4f}")          # the result, when no file is written
    _say(args, f"phi = {pack.phi:.4f}   (packing density below H_d = "
               f"{scene.domain.height:g} m, {'disc areas' if dim == 2 else 'sphere volumes'} "
               f"per {unit})")
    _say(args, f"N = {info['n_particles']} particles, {info['n_layers']} layers, bed height "
               f"{info['height']:.4f} m ({scene.layers.stop} rule), max(z + r) = "
               f"{info['height_max']:.4f} m")
    _say(args, f"{info['steps']} steps of dt = {info['dt']:.3g} s, max overlap "
               f"{info['max_overlap']:.2e} r; wall time {info['wall_time_s']:.2f} s "
               f"({info['particle_steps'] / max(info['wall_time_s'], 1e-12) / 1e6:.2f} M "
               "particle-steps/s)")
    if args.output:
        # A signal waits for the end of the write: it never raises inside netCDF I/O.
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _StopSignals.ALL)
        try:
            pack.to_netcdf(args.output)
            args.written.append(args.output)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        _wrote(args, args.output)
    if args.plot:
        from .plot import save_pack_figure
        save_pack_figure(pack, args.plot, color_by=args.color_by)
        args.written.append(args.plot)
        _wrote(args, args.plot)
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    import numpy as np

    from .files.durable import NETCDF_SUFFIXES, OutputError, check_output, check_suffix
    from .files.schema import pack_size_bound
    from .study import Study, parts_dir, run_study, summary
    from .study.plan import study_inputs

    check_suffix("pypack study", "-o", args.output, NETCDF_SUFFIXES, "a netCDF study file")
    inputs = study_inputs(args.study)
    study = Study.from_toml(args.study)
    if args.fast:
        study = dataclasses.replace(study, fast=True)
    cells = study.cells()
    parts = parts_dir(args.output)
    if parts.exists() and not parts.is_dir():
        raise OutputError(f"cannot write {args.output}: its part folder {parts} is a file")
    size = 2 * study.packs * sum(pack_size_bound(c.scene) for c in cells)
    check_output(args.output, inputs=inputs, size=size)
    scenes = {c.index: c.scene for c in cells}
    ds = run_study(study, args.output, workers=args.workers, scheduler=args.scheduler,
                   resume=args.resume, threads=args.threads,
                   confirm=lambda todo: _confirm_study(args, scenes, todo),
                   log=_study_log(args), progress=not (args.quiet or args.verbose),
                   on_pack=_pack_line if args.verbose else None)
    total = float(ds.wall_time.sum())
    if args.quiet:
        _wrote(args, args.output)
        return 0
    s = summary(ds)
    print(f"wrote {args.output}: {int(ds.phi.size)} packs, {total:.1f} s of pack wall time "
          f"in all")
    dims = [d for d in ds.phi.dims if d != "pack"]
    for idx in np.ndindex(*[ds.sizes[d] for d in dims]):
        where = {d: ds[d].values[i].item() for d, i in zip(dims, idx, strict=True)}
        cell = s.sel(**where)
        label = ", ".join(f"{k}={v}" for k, v in where.items()) or "all"
        spread = (f"± {float(cell['std']):.4f} (CV {float(cell['cv']):.4f})"
                  if ds.sizes["pack"] > 1 else "(1 pack)")
        print(f"  {label}: phi = {float(cell['mean']):.4f} {spread}, "
              f"{float(cell['wall_time']):.1f} s per pack")
    return 0


def _study_log(args: argparse.Namespace) -> Callable[[str], None] | None:
    """The study's messages: all of them (None: the study's own, beside its progress
    bar), or with --quiet its warnings only."""
    def log(message: str) -> None:
        if message.startswith("warning"):
            with contextlib.suppress(OSError):     # a closed terminal: the study goes on
                _log(message)
    return log if args.quiet else None


def _pack_line(task: Any, part: Any) -> None:      # pypack study -v, per finished pack
    from .study.parts import part_summary
    with contextlib.suppress(OSError):     # a closed terminal: the study goes on
        print(part_summary(task, part), flush=True)


def _confirm_study(args: argparse.Namespace, scenes: dict[Any, Any], todo: list[Any]) -> None:
    from .bench.speed import confirm_study_cost

    confirm_study_cost(scenes, todo, threads=args.threads, workers=args.workers,
                       yes=args.yes, say=lambda line: _say(args, line))


def _cmd_report(args: argparse.Namespace) -> int:
    from .files.schema import open_pypack_dataset
    from .study.report import check_report_folder, write_report

    ds = open_pypack_dataset(args.study, "study")
    out = check_report_folder(args.output, inputs=(args.study,))
    dims = [f"{d} ({ds.sizes[d]})" for d in ds.phi.dims if d != "pack"]
    _say(args, detail=True, text=f"read {args.study}: {int(ds.phi.size)} packs, dimensions "
                  f"{', '.join(dims) or '(one cell)'} and pack ({ds.sizes['pack']})")
    for path in write_report(ds, out):
        _wrote(args, path)
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .export.command import run_export

    run_export(args, lambda path, what: _wrote(args, path, what))
    return 0


def _cmd_deck(args: argparse.Namespace) -> int:
    from .export.deck import run_deck

    return run_deck(args, lambda path, what: _wrote(args, path, what))


def _cmd_import(args: argparse.Namespace) -> int:
    from .export.from_dump import run_import

    return run_import(args, lambda path, what: _wrote(args, path, what), _say)


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench.benchmark import format_table, run_bench

    progress = args.verbose or (sys.stderr.isatty() and not args.quiet)
    rows = run_bench(quick=args.quick, repeats=args.repeats, progress=progress)
    print(format_table(rows))
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors in pypack's style: ``pypack: error: ...``, exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_ERROR, f"pypack: error: {message} (see: {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pypack",
        description="Dense random packs of spheres (3D) and discs (2D) for DEM: layers "
                    "placed by random sequential addition, each settled by gravity "
                    "(Campello & Cassares 2016).")
    parser.add_argument("--version", action="version", version=f"pypack {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an error (give it before the command)")
    sub = parser.add_subparsers(dest="command", required=True)
    seed = _integer(0, "seeds")
    positive = _integer(1)

    p = sub.add_parser("pack", help="generate one pack from a scene TOML",
                       description="Generate one pack (Algorithm 1) and print phi, N, "
                                   "layers, height and wall time. The cost estimate is "
                                   "printed first; a run estimated above an hour needs --yes.")
    p.add_argument("scene", help="scene TOML file (SI units)")
    p.add_argument("--seed", type=seed, default=0, help="random seed, an integer >= 0 "
                                                        "(default 0)")
    p.add_argument("-o", "--output", help="write the pack to this netCDF file (.nc)")
    p.add_argument("--plot", help="draw the pack into this image file (.png, or another "
                                  "format matplotlib writes: .pdf, .svg, ...)")
    p.add_argument("--color-by", choices=("radius", "layer", "height"), default=None,
                   help="colour of the particles in --plot: radius, layer or height "
                        "(default: height for a cylinder's top view, radius otherwise; "
                        "3D box views are shaded by depth)")
    p.add_argument("--rotations", choices=("on", "off"),
                   help="override dynamics.rotations of the scene")
    p.add_argument("--stop", choices=("surface", "max"), help="override layers.stop")
    p.add_argument("--fast", action="store_true",
                   help="Scene.fast(): 0.5 s settling per layer, skin 0.4 r_max, "
                        "dt = t_c/3.2 (over the spring factor of a history law; "
                        "docs/performance.md, \"Scene.fast() re-derived\")")
    p.add_argument("--threads", type=_threads, default=1,
                   help='OpenMP threads, >= 1, or "auto": the cores free now (default 1)')
    p.add_argument("--yes", action="store_true",
                   help="run even if the estimate is above an hour")
    p.add_argument("--engine", choices=("fortran", "lammps"), default="fortran",
                   help="what settles the stages: the compiled core (default) or LAMMPS "
                        "(pypack[lammps]; mpiexec -n N python -m pypack pack ... for N ranks)")
    p.set_defaults(func=_cmd_pack)

    st = sub.add_parser("study", help="run a parameter study into one netCDF ensemble",
                        description="Run every cell of a study TOML (packs per cell, sweeps) "
                                    "as independent tasks; each finished pack is written at "
                                    "once to OUT.parts/, so an interrupted study resumes. "
                                    "The cost estimate is printed first; a study estimated "
                                    "above an hour needs --yes.")
    st.add_argument("study", help="study TOML file")
    st.add_argument("-o", "--output", required=True, help="the ensemble netCDF file (.nc)")
    st.add_argument("--workers", type=positive, default=1,
                    help="local worker processes, >= 1 (default 1)")
    st.add_argument("--scheduler", help="Dask scheduler address (runs on that cluster)")
    st.add_argument("--resume", action="store_true", help="keep finished packs, run the rest")
    st.add_argument("--threads", type=positive, default=1,
                    help="OpenMP threads per pack, >= 1 (default 1)")
    st.add_argument("--yes", action="store_true",
                    help="run even if the estimate is above an hour")
    st.add_argument("--fast", action="store_true",
                    help="every cell at its Scene.fast() settings (as the study key fast)")
    st.set_defaults(func=_cmd_study)

    rp = sub.add_parser("report", help="markdown tables and figures of a study",
                        description="Write tables.md (like the paper's Tables 1-4, beside "
                                    "the paper's values where a cell is a paper example), "
                                    "phi.png and snapshots.png.")
    rp.add_argument("study", help="study netCDF file written by 'pypack study'")
    rp.add_argument("-o", "--output", default="report", help="output folder (default report/)")
    rp.set_defaults(func=_cmd_report)

    ex = sub.add_parser(
        "export", help="write a pack for LAMMPS, LIGGGHTS, Yade, MercuryDPM, OVITO, "
                       "ParaView or as CSV",
        description="Export a pack netCDF file (or one pack of a study file, with --cell "
                    "and --pack): lammps (data file + input script), liggghts (data file "
                    "+ LIGGGHTS 3.8 script), yade (x y z r + Yade script), mercury "
                    "(MercuryDPM .data), dump (LAMMPS text dump for OVITO), vtk (.vtp) "
                    "or csv. docs/clients.md has a recipe per program.")
    ex.add_argument("pack", help="pack netCDF file written by 'pypack pack -o', or a study "
                                 "file written by 'pypack study' (with --cell/--pack)")
    ex.add_argument("--format", required=True,
                    choices=("lammps", "liggghts", "yade", "mercury", "dump", "vtk", "csv"))
    ex.add_argument("-o", "--output", help="output file, with the format's suffix (default: "
                                           "the pack's name with that suffix); the run "
                                           "script is written beside it")
    ex.add_argument("--law", choices=("mindlin", "sliding"), default="mindlin",
                    help="lammps: the tangential contact law; mindlin (default) keeps a bed "
                         "at rest, sliding is the paper's continuous sliding (it creeps)")
    ex.add_argument("--duration", type=float, metavar="SECONDS",
                    help="lammps, liggghts, yade: simulated time the script runs (default "
                         "dynamics.settle_time)")
    ex.add_argument("--no-velocities", action="store_true",
                    help="lammps, liggghts, mercury: leave the velocities and spins out "
                         "(written by default when the pack has them)")
    ex.add_argument("--cell", action="append", metavar="KEY=VALUE",
                    help="a study file: the cell, one --cell per sweep coordinate (values "
                         "true/false, numbers or labels)")
    ex.add_argument("--pack", dest="pack_index", type=int, metavar="I",
                    help="a study file: the pack's index in its cell (may be left out when "
                         "cells hold one pack)")
    ex.set_defaults(func=_cmd_export)

    dk = sub.add_parser("deck", help="a pure LAMMPS input that runs Algorithm 1 (clusters)",
                        description="Write a LAMMPS input that builds the scene's pack by "
                                    "itself: mpirun -np N lmp -in in.pack, then pypack "
                                    "import on its dump. docs/clients.md has the recipe.")
    dk.add_argument("scene", help="scene TOML file (a box, one radius)")
    dk.add_argument("-o", "--output", required=True, help="the deck to write (.pack or .in)")
    dk.add_argument("--seed", type=seed, default=0, help="the deck's default seed (>= 0)")
    dk.add_argument("--dump", default="pack.dump", help="the dump it writes (default pack.dump)")
    dk.set_defaults(func=_cmd_deck)
    im = sub.add_parser("import", help="a LAMMPS dump back into a pack file",
                        description="Read the last frame of a LAMMPS text dump (a deck's "
                                    "run) into a pack netCDF file, phi by pypack's rule.")
    im.add_argument("dump", help="LAMMPS text dump (columns id, x, y, z, radius, ...)")
    im.add_argument("-o", "--output", required=True, help="the pack netCDF file (.nc)")
    im.add_argument("--scene", help="scene TOML (default: DUMP.toml beside the dump)")
    im.set_defaults(func=_cmd_import)

    b = sub.add_parser("bench", help="throughput in particle-steps per second",
                       description="Measure particle-steps per second on settled 2D and 3D "
                                   "beds, per physics term, per thread count and against N.")
    b.add_argument("--quick", action="store_true", help="smaller beds, fewer steps (~30 s)")
    b.add_argument("--repeats", type=positive, default=3,
                   help="repeats per figure (median), >= 1")
    b.set_defaults(func=_cmd_bench)
    for command in sub.choices.values():     # -q/-v on every command
        _add_verbosity(command)
    return parser


def _add_verbosity(parser: argparse.ArgumentParser) -> None:
    """``-q/--quiet`` and ``-v/--verbose``, one or the other."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true",
                       help="print only errors, warnings and the result (the path written)")
    group.add_argument("-v", "--verbose", action="store_true",
                       help="print more detail (pack: a line per layer; study: a line per "
                            "pack)")


def _show_warning(message: Warning | str, category: type[Warning], filename: str,
                  lineno: int, file: Any = None, line: str | None = None) -> None:
    """warnings.showwarning in pypack's style: ``pypack: warning: <message>``."""
    print(f"pypack: warning: {message}", file=sys.stderr if file is None else file, flush=True)


def _fail(exc: BaseException | None, debug: bool, message: str, status: int) -> int:
    """Print the one line of an error or an interrupt (with ``--debug`` its traceback
    first) and return the exit status; a closed terminal (SIGHUP) changes neither."""
    try:
        if debug and exc is not None:
            traceback.print_exception(exc)
        print(message, file=sys.stderr, flush=True)
    except OSError:
        pass
    return status


def _os_error(exc: OSError) -> str:
    """An OSError in words: ``<file>: <cause>``."""
    from .formats import cause

    name = exc.filename if exc.filename is not None else ""
    text = cause(exc) if exc.strerror else str(exc)
    return f"{name}: {text}" if name else text


class _StopSignals:
    """While the command runs, SIGTERM and SIGHUP act as Ctrl-C does (KeyboardInterrupt,
    one line, no traceback); which signal came first is kept for the exit status. A
    signal ignored from the start (e.g. SIGHUP under nohup) stays ignored."""

    SIGNALS = (signal.SIGTERM, signal.SIGHUP)
    ALL = (signal.SIGINT, *SIGNALS)

    def __init__(self) -> None:
        self.signum = signal.SIGINT
        self.seen = False
        self.previous: dict[int, Any] = {}

    def _raise(self, signum: int, frame: Any) -> None:
        if not self.seen:
            self.signum, self.seen = signum, True
        raise KeyboardInterrupt

    def __enter__(self) -> _StopSignals:
        try:
            for sig in self.SIGNALS:
                if signal.getsignal(sig) is not signal.SIG_IGN:
                    self.previous[sig] = signal.signal(sig, self._raise)
        except ValueError:        # not the main thread: no signals here
            pass
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self.previous.items():
            signal.signal(sig, old)


def _interrupted(args: argparse.Namespace, signum: int) -> str:
    """The one line of a command stopped by a signal outside a study's own handling
    (start-up, planning, a pack): what is kept and how to go on."""
    how = _how(signum)
    if args.command == "study":
        from .study.resume import resume_command

        command = resume_command(args.study, args.output, workers=args.workers,
                                 scheduler=args.scheduler, threads=args.threads,
                                 fast=args.fast)
        return f"{how}; finished packs are kept, resume with: {command}"
    if args.command == "pack":
        written = getattr(args, "written", [])
        return f"{how}; " + (f"{' and '.join(written)} written" if written else
                             "nothing was written")
    return how


def _how(signum: int) -> str:
    return ("interrupted" if signum == signal.SIGINT else
            f"interrupted by {signal.Signals(signum).name}")


def _after_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while a KeyboardInterrupt unwound: a signal that stopped
    an import half-way can leave the imported module's own clean-up failing (SciPy's
    ``ndimage`` raises NameError then). The signal is what happened."""
    if isinstance(exc, OSError):           # a real I/O failure says more than the signal
        return False
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, KeyboardInterrupt):
            return True
        seen.add(id(link))
        link = link.__cause__ or (None if link.__suppress_context__ else link.__context__)
    return False


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pypack`` command with ``argv`` (default: ``sys.argv[1:]``); returns the
    exit status: 0, 2 for a user's error, 128 + the signal's number when stopped by
    SIGINT (130), SIGTERM (143) or SIGHUP (129)."""
    with _StopSignals() as signals:
        try:
            args = build_parser().parse_args(argv)
        except KeyboardInterrupt:
            return _fail(None, False, f"pypack: {_how(signals.signum)}", 128 + signals.signum)
        args.written = []             # the files a command has finished, for its messages
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            try:
                try:
                    return int(args.func(args))
                except Exception as exc:
                    # pypack's own errors (RunInterrupted too) say what happened.
                    if not isinstance(exc, PypackError) and _after_interrupt(exc):
                        raise KeyboardInterrupt from exc
                    raise
            except RunInterrupted as exc:
                return _fail(exc, args.debug, f"pypack: {exc}", 128 + exc.signum)
            except KeyboardInterrupt as exc:
                # A signal before a study has its own handler in place (while it plans),
                # or in any other command: say what is kept and what to do next.
                return _fail(exc, args.debug, f"pypack: {_interrupted(args, signals.signum)}",
                             128 + signals.signum)
            except PypackError as exc:
                return _fail(exc, args.debug, f"pypack: error: {exc}", EXIT_ERROR)
            except OSError as exc:
                return _fail(exc, args.debug, f"pypack: error: {_os_error(exc)}", EXIT_ERROR)
            except tomllib.TOMLDecodeError as exc:   # a TOML read without scene.load_toml
                return _fail(exc, args.debug, f"pypack: error: invalid TOML: {exc}",
                             EXIT_ERROR)


def entry() -> NoReturn:
    """The ``pypack`` program: :func:`main`, then exit with its status. Once the command
    has finished, a late Ctrl-C, SIGTERM or SIGHUP (while the interpreter shuts down,
    after Python has put the default actions back) would kill the process by the signal
    and hide a finished run's status; they are ignored from then on."""
    status = EXIT_INTERRUPTED

    def finished() -> None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, signal.SIG_IGN)

    try:
        status = main()
        finished()
    except KeyboardInterrupt:     # in the instant between the two: main's status stands
        finished()
    if status > EXIT_ERROR:
        # A KeyboardInterrupt that went through code CPython ran with PyRun_* (as some
        # imports do) marks it "unhandled" for good, even once caught, and the
        # interpreter's shutdown then kills the process by SIGINT: the exit-time
        # functions run here, and the status (128 + the signal) is the process's own.
        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)
    sys.exit(status)


if __name__ == "__main__":
    entry()
