"""The ``taisph`` command: ``list``, ``run``, ``bench``, ``validate``.

Every bad argument ends with a one-line reason on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from .errors import SimulationDiverged, TaisphError
from .runner import (CHECKPOINT_NAME, LAST_GOOD_NAME, Progress, RunDir,  # noqa: F401
                     _checkpointing, _diverged_files, _fresh_run_dir, _json_default,
                     _positive_interval, _RunOutputs, _watchdog_for, diverged_status, preflight_run,
                     resume_frames, resume_info, resume_loop, resume_plan, run_info,
                     run_times_and_out, write_text)


def _parse_value(text: str):
    """A --set value (the one typed parser, :func:`taisph.values.parse_text`)."""
    from .values import parse_text

    return parse_text(text)


def parse_sets(items) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise TaisphError(f"--set {item!r} is not allowed: write key=value (e.g. --set dx=0.02)")
        k, v = item.split("=", 1)
        k = k.strip()
        if not k:
            raise TaisphError(f"--set {item!r} is not allowed: the key is empty")
        out[k] = _parse_value(v)
    return out


def build_scene(name: str, overrides: dict):
    from . import scenes
    from .scene import Scene
    from .scenes import toml as scene_toml

    if scene_toml.is_scene_file(name):  # SCENE as a TOML file; --set overrides its parameters
        return scene_toml.load(name, overrides=overrides)
    if name not in scenes.SCENES:
        raise TaisphError(f"scene {name!r} is not known: one of {', '.join(sorted(scenes.SCENES))} "
                          "(see 'taisph list')")
    allowed = set(scenes.scene_parameters(name)) | set(Scene.parameter_names())
    unknown = sorted(set(overrides) - allowed)
    if unknown:
        raise TaisphError(f"--set {unknown[0]} is not a parameter of {name!r}: allowed are "
                          f"{', '.join(sorted(allowed))}")
    return scenes.get(name, **overrides)


def cmd_list(args) -> int:
    from . import scenes

    width = max(len(n) for n in scenes.SCENES)
    for name in sorted(scenes.SCENES):
        print(f"{name:<{width}}  {scenes.describe(name)}")
    return 0


def cmd_run(args) -> int:
    """``taisph run``. Every check comes first (arguments, scene, threads, memory, disk, the
    output directory); the previous run in DIR is replaced only once the new one has started
    (the Simulation is built: validated, pre-flighted, compiled), see :class:`runner.RunDir`."""
    from . import Simulation
    from .io.snapshots import write_snapshot
    from .render import render_snapshot, write_png

    from . import launch
    from .parallel import launched_size

    overrides = parse_sets(args.set)
    scene = build_scene(args.scene, overrides)
    args.configuration = _on_rank0(lambda: launch.choose(args, scene.n_particles,
                                                         lambda: _rank_limit(scene), scene))
    if args.configuration.processes > 1 and launched_size() == 1:
        # what one process would refuse is refused here, in one line, before any rank starts
        _check_output_args(args, scene)
        preflight_run(args, scene, *run_times_and_out(args, scene))
        if not args.no_preflight:  # the scene's own check, as Simulation makes it
            from . import preflight

            preflight.run(scene)
        _say_ranks(args)
        del scene
        launch.relaunch(args.configuration, "run", args.argv_text)
    if launched_size() > 1:  # started by mpiexec -n N: rank 0 writes, the others follow
        # frames and the live view draw the Taichi fields of one process in place
        unsupported = [flag for flag, on in (("--render", args.render), ("--live", args.live))
                       if on]
        if unsupported:
            raise TaisphError(f"{unsupported[0]} is not allowed under mpiexec yet: run with one "
                              "process, or render the snapshots afterwards")
        if args.vtk:
            from .io.vtk import _pyvista

            _pyvista()
        from .parallel.cli import run_distributed

        return run_distributed(args, scene, overrides)
    _check_output_args(args, scene)
    t_end, every, out = run_times_and_out(args, scene)
    preflight_run(args, scene, t_end, every, out)
    rundir = RunDir(out)
    snap_dir = out / "snapshots"

    wall0 = time.perf_counter()
    sim = Simulation(scene, arch=args.arch, precision=args.precision,
                     watchdog=_watchdog_for(out), preflight=not args.no_preflight)
    rundir.take_over()  # started: the previous run in DIR goes now, whole
    outputs = _RunOutputs(args, sim, out)
    frames = [0]
    saved_step = [-1]

    def save(s):
        write_snapshot(snap_dir, frames[0], s.snapshot())
        outputs.snapshot(s)
        frames[0] += 1
        saved_step[0] = s.step_count
        progress.update(s)

    progress = Progress(t_end, not args.quiet)
    status = "finished"
    try:
        save(sim)
        tick, on_tick = outputs.schedule(sim, every, save)
        sim.run(t_end, every=tick, callback=on_tick,
                **_checkpointing(args, out, {"scene": args.scene, "overrides": overrides,
                                             "every": every, "t_end": t_end}, frames))
        if saved_step[0] != sim.step_count:
            save(sim)  # the final state, when t_end is not a multiple of --every
    except SimulationDiverged as exc:
        status = diverged_status(exc)
        _diverged_files(out, exc)
    except TaisphError as exc:  # a write failed (disk full, ...): say so in run.json if possible
        _stopped(rundir, args, scene, overrides, sim, exc, t_end, frames[0],
                 time.perf_counter() - wall0)
        raise
    finally:
        progress.update(sim, force=True)
        progress.close()
        outputs.close()
    wall = time.perf_counter() - wall0
    steps = sim.step_count
    info = run_info(args, scene, overrides, sim, status, t_end, frames[0], wall)
    info.update(outputs.info())
    write_text(out / "run.json", json.dumps(info, indent=2, default=_json_default), "run.json")
    snap = sim.snapshot()
    try:
        write_png(out / "final.png", render_snapshot(snap, color_by="speed"))
    except OSError as exc:
        raise TaisphError(f"final.png {str(out / 'final.png')!r} cannot be written "
                          f"({exc.strerror or exc})") from None
    rundir.record()
    print(f"{args.scene}: {steps} steps to t={sim.t:.4g} in {wall:.1f} s "
          f"({info['particle_steps_per_second'] or 0:.3g} particle-steps/s); wrote {frames[0]} "
          f"snapshots, run.json and final.png to {out}")
    outputs.report()
    if status != "finished":
        print(f"taisph: {status}", file=sys.stderr)
        return 1
    return 0


def _on_rank0(make):
    """``make()``; under mpiexec a TaisphError every rank raises alike is said by rank 0 alone
    (the others exit 2 without a line)."""
    from .parallel import launched_rank

    try:
        return make()
    except TaisphError:
        if launched_rank() != 0:
            raise SystemExit(2) from None
        raise


def _say_ranks(args) -> None:
    """One line before the ranks start (not with --quiet)."""
    if not args.quiet:
        c = args.configuration
        print(f"taisph: running on {c.processes} MPI ranks ({c.why}); --procs 1 runs in this "
              "process", file=sys.stderr)


def _checkpoint_ranks_and_scene(path) -> tuple[int, object]:
    """The ranks of the run that wrote a checkpoint (1 for a one-process file; 0 where it
    cannot be read: the resume then says why, in one process) and its scene's parameters (a
    namespace, for what keeps a run in one process)."""
    import types

    from .io.checkpoint import read_checkpoint

    try:
        meta = read_checkpoint(path)[0]
        params = dict(meta.get("scene", {}).get("parameters", {}))
        return int(meta.get("ranks", 1)), types.SimpleNamespace(**params)
    except Exception:  # noqa: BLE001 - the resume itself then says what is wrong, in one line
        return 0, None


def _rank_limit(scene) -> int:
    from .parallel.driver import rank_limit

    return rank_limit(scene)


def _add_procs_argument(r, what: str) -> None:
    r.add_argument("--procs", default="auto", metavar="N|auto",
                   help=f"processes (MPI ranks) to run on: auto (default) = {what}; 1 = this "
                        "process on Taichi's threads; N = N ranks under the bundled mpiexec "
                        "(pip install \"taisph[mpi]\"). The results are the same bit for bit")


def _stopped(rundir, args, scene, overrides, sim, exc, t_end, frames, wall) -> None:
    """A run stopped by a fault of the machine: run.json says so when it can still be written
    (the complete snapshots and checkpoint stay as they are)."""
    try:
        info = run_info(args, scene, overrides, sim, f"stopped: {exc}", t_end, frames, wall)
        write_text(rundir.out / "run.json", json.dumps(info, indent=2, default=_json_default),
                   "run.json")
        rundir.record()
    except (TaisphError, OSError):
        pass


# ---------------------------------------------------------------------- rendering, VTK, live view
def _add_output_args(r):
    g = r.add_argument_group("frames, video, ParaView and live view")
    g.add_argument("--render", default=None, metavar="png,mp4,gif",
                   help="render a frame at every snapshot: DIR/frames/NNNNNN.png, DIR/movie.mp4, "
                        "DIR/movie.gif (any comma-separated choice)")
    g.add_argument("--color-by", default="speed", metavar="FIELD",
                   help="colour field: speed, pressure, density, radius, energy, kind (default speed)")
    g.add_argument("--size", default="1280x720", metavar="WxH", help="frame size in pixels")
    g.add_argument("--fps", default="25", metavar="N", help="frames per second of the videos")
    g.add_argument("--vtk", action="store_true",
                   help="ParaView output: DIR/vtk/NNNNNN.vtp per snapshot and DIR/run.pvd")
    g.add_argument("--live", action="store_true",
                   help="show the run in a window (space pause, n step, c colour, p screenshot)")


def _check_output_args(args, scene):
    """Refuse bad --render/--size/--color-by/--fps before anything is built."""
    from .render.colormap import check_color_by
    from .render.renderer import parse_size
    from .render.video import parse_formats

    args.render_formats = parse_formats(args.render) if args.render is not None else []
    args.size_wh = parse_size(args.size, "--size")
    args.color_by = check_color_by(args.color_by, bool(getattr(scene, "energy", False)),
                                   flag="--color-by")
    try:
        fps = float(args.fps)
    except ValueError:
        fps = float("nan")
    if not (0 < fps <= 240):
        raise TaisphError(f"--fps {args.fps!r} is not allowed: a number of frames per second, "
                          "above 0 and at most 240")
    args.fps_value = fps
    if "mp4" in args.render_formats or "gif" in args.render_formats:
        from .render.video import _ffmpeg

        _ffmpeg()  # a clear message now when imageio-ffmpeg is missing
    if args.vtk:
        from .io.vtk import _pyvista

        _pyvista()


def cmd_bench(args) -> int:
    from .bench import run_bench

    if args.steps < 3:
        raise TaisphError(f"--steps={args.steps} is not allowed: at least 3 (timed in 3 chunks)")
    if args.threads is not None:
        if args.threads < 1:
            raise TaisphError(f"--threads={args.threads} is not allowed: at least 1")
        os.environ["TAISPH_THREADS"] = str(args.threads)  # read when the runtime starts
    if args.particles is not None and args.particles < 100:
        raise TaisphError(f"--particles={args.particles} is not allowed: at least 100")
    from .parallel import launched_rank, launched_size

    configurations = "this" if args.threads is not None else args.configurations
    if launched_size() > 1:  # mpiexec -n N taisph bench: each rank its own row, rank 0 says it
        configurations = "this"
        if launched_rank() != 0:
            run_bench(dims=args.dim, precisions=args.precision, steps=args.steps, arch=args.arch,
                      particles=args.particles, configurations="this", printer=lambda *_: None)
            return 0
    rows = run_bench(dims=args.dim, precisions=args.precision, steps=args.steps, arch=args.arch,
                     particles=args.particles, configurations=configurations)
    if args.csv:
        import csv

        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


def cmd_validate(args) -> int:
    """``taisph validate``: the speed-versus-error sweep (see :mod:`taisph.validate`)."""
    from .validate import cases as vcases
    from .validate.report import print_table, write_report
    from .validate.runner import KERNELS, PRECISIONS, RESOLUTIONS, parse_list, sweep

    if args.report is not None:  # redraw a sweep's report from its results.csv, run nothing
        from .validate.report import redraw_report

        files = redraw_report(args.report)
        print(f"wrote {files['report']} and {files['speed']} again from "
              f"{Path(args.report) / 'results.csv'}")
        return 0
    picked = vcases.select(args.cases, args.variants)  # unknown names: an error naming them
    if args.list:  # the cases named (all without), each with its variants and their keywords
        for name in dict.fromkeys(n for n, _ in vcases.select(args.cases)):
            case = vcases.CASES[name]
            print(f"{name}: {case.reference}; primary {case.primary}")
            for v, var in case.variants.items():
                at = "" if var.resolutions is None else f"; {', '.join(var.resolutions)} only"
                keys = " ".join(f"{k}={val}" for k, val in var.overrides.items())
                print(f"  {name}:{v}  {var.about} [{keys}{at}]")
        return 0
    if args.out is None:
        raise TaisphError("--out is required to run the sweep: give a directory for results.csv, "
                          f"report.md and the plots (it would run {len(picked)} case setting(s))")
    resolutions = parse_list("--resolutions", args.resolutions, RESOLUTIONS, RESOLUTIONS)
    precisions = parse_list("--precision", args.precision, PRECISIONS, ["f64"])
    kernels = parse_list("--kernel", args.kernel, KERNELS, [None])  # None: the scene's own
    overrides = parse_sets(args.set)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise TaisphError(f"--out {str(out)!r} is not allowed: it is a file, give a directory")
    t0 = time.perf_counter()
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    rows, plots = sweep(args.cases or None, resolutions=resolutions, precisions=precisions,
                        kernels=kernels, quick=args.quick, arch=args.arch,
                        scene_overrides=overrides, log=log, variants=args.variants)
    elapsed = time.perf_counter() - t0
    command = "taisph validate " + " ".join(args.argv_text)
    write_report(rows, plots, out, command=command, elapsed=elapsed)
    print_table(rows)
    print(f"wrote results.csv, speed_vs_error.png, report.md and {len(plots)} case plot(s) to {out} "
          f"in {elapsed:.0f} s")
    return 1 if any(r["status"].startswith(("diverged", "refused")) for r in rows) else 0


def _one_process_names() -> str:
    """The scene options that keep a run in one process, for the --procs help."""
    from .parallel.decomposition import ONE_PROCESS_OPTIONS

    names = [o[0] for o in ONE_PROCESS_OPTIONS]
    return ", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0]


def _add_validate_parser(sub) -> None:
    v = sub.add_parser("validate", help="run the validation cases against their references, "
                                        "write results.csv, speed_vs_error.png, report.md")
    v.add_argument("cases", nargs="*", metavar="CASE",
                   help="cases to run (default: all), or CASE:VARIANT for one of a case's "
                        "alternative schemes (listed with --list)")
    v.add_argument("--variants", action="store_true",
                   help="also run every variant of the cases given (of all without CASE), "
                        "reported beside each case's default (--set applies to variants too, "
                        "over their own keywords)")
    v.add_argument("--report", default=None, metavar="DIR",
                   help="write DIR/report.md and DIR/speed_vs_error.png again from "
                        "DIR/results.csv (after editing a case's texts), and run nothing")
    v.add_argument("--list", action="store_true",
                   help="list the cases given (all without CASE), their variants and the scene "
                        "keywords each sets, and run nothing")
    v.add_argument("--resolutions", default=None, help="comma list of coarse,medium,fine")
    v.add_argument("--precision", default=None, help="comma list of f32,f64 (default f64)")
    v.add_argument("--kernel", default=None,
                   help="comma list of cubic,wendland (default: each scene's own kernel)")
    v.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scene parameter in every case (e.g. shifting=0)")
    v.add_argument("--out", default=None, help="output directory (required to run)")
    v.add_argument("--quick", action="store_true", help="the coarse setting of every case, shortened")
    v.add_argument("--arch", choices=["cpu", "gpu"], default="cpu")
    v.add_argument("--quiet", action="store_true", help="no line per run on stderr")


# ---------------------------------------------------------------------- checkpoints and resume
def _add_checkpoint_arguments(r) -> None:
    r.add_argument("--checkpoint-every", type=_positive_interval, default=None, metavar="DT",
                   help=f"write DIR/{CHECKPOINT_NAME} (atomically) every DT of simulated time "
                        "(under mpiexec: an index DIR/checkpoint.npz and a file per rank)")
    r.add_argument("--no-preflight", action="store_true",
                   help="run even if the pre-flight check of the scene finds errors")


def _add_resume_parser(sub) -> None:
    r = sub.add_parser("resume", help="continue a run from a checkpoint (bit-identical)")
    r.add_argument("checkpoint", help="a checkpoint file (DIR/checkpoint.npz of 'taisph run'; "
                                      "of an MPI run: the index of its per-rank files)")
    r.add_argument("--t-end", type=float, default=None, help="end time (default: the run's)")
    r.add_argument("--out", default=None, help="output directory (default: the run's)")
    r.add_argument("--arch", choices=["cpu", "gpu"], default=None)
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_procs_argument(r, "as many ranks as the run that wrote the checkpoint, at most one a "
                           "core, where mpi4py is installed (not with --arch gpu, "
                           f"TAISPH_THREADS set or a scene with {_one_process_names()})")


def cmd_resume(args) -> int:
    """Continue a run from its checkpoint: same snapshot series, checkpoints and run.json.
    The checkpoint may be a one-process file or the index of an MPI set (any rank count);
    under ``mpiexec -n M`` the run continues on M ranks."""
    from . import Simulation
    from .parallel import launched_size
    from .render import render_snapshot, write_png
    from .watchdog import Watchdog

    from . import launch

    if launched_size() == 1:
        ranks, scene = _checkpoint_ranks_and_scene(args.checkpoint)
        args.configuration = launch.choose_resume(args, ranks, scene)
        if args.configuration.processes > 1:
            resume_plan(args)  # the checkpoint and --t-end / --out: refused here, in one line
            _say_ranks(args)
            launch.relaunch(args.configuration, "resume", args.argv_text)
    else:
        args.configuration = _on_rank0(lambda: launch.choose(args, 0, lambda: 1))
    if launched_size() > 1:
        from .parallel.cli import resume_distributed

        return resume_distributed(args)
    plan = resume_plan(args)
    ckpt, meta, out, t_now = plan["ckpt"], plan["meta"], plan["out"], plan["t_now"]

    wall0 = time.perf_counter()
    sim = Simulation.from_checkpoint(ckpt, arch=args.arch, watchdog=Watchdog(
        save_to=str(out / LAST_GOOD_NAME)))
    frames = [resume_frames(plan)]  # started: DIR is prepared now
    first = frames[0]
    status = resume_loop(args, sim, plan, frames, write=True, show=not args.quiet,
                         on_diverged=lambda exc: _diverged_files(out, exc))
    wall = time.perf_counter() - wall0
    steps = sim.step_count - int(meta["step"])
    info = resume_info(plan, sim, status, frames[0], wall)
    write_text(out / "run.json", json.dumps(info, indent=2, default=_json_default), "run.json")
    try:
        write_png(out / "final.png", render_snapshot(sim.snapshot(), color_by="speed"))
    except OSError as exc:
        raise TaisphError(f"final.png {str(out / 'final.png')!r} cannot be written "
                          f"({exc.strerror or exc})") from None
    RunDir(out).record(plan.get("outputs_before", ()))
    print(f"resumed at t={t_now:.4g}: {steps} steps to t={sim.t:.4g} in {wall:.1f} s; "
          f"{_series_words(out, first, frames[0])}")
    if status != "finished":
        print(f"taisph: {status}", file=sys.stderr)
        return 1
    return 0


def _series_words(out, first: int, end: int) -> str:
    """What the resumed run wrote, counted on the disk: 'wrote 10 snapshots (000021-000030)
    to DIR, which holds 31 of the series' (the earlier ones may live in another directory)."""
    from .io.snapshots import list_snapshots

    have = len(list_snapshots(out))
    wrote = end - first
    span = f" ({first:06d}-{end - 1:06d})" if wrote > 0 else ""
    return (f"wrote {wrote} snapshot(s){span} to {out}, which holds {have} of the series' "
            f"{end}")


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"taisph: {message}\n")


def make_parser() -> argparse.ArgumentParser:
    from . import launch

    p = _Parser(prog="taisph", description="Weakly-compressible SPH in Taichi.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="the named scenes, a line each")
    r = sub.add_parser("run", help="run a scene, write snapshots, run.json and final.png")
    r.add_argument("scene", help="a scene name (see 'taisph list') or a TOML scene file")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter")
    r.add_argument("--t-end", type=float, default=None, help="end time (default: the scene's)")
    r.add_argument("--every", type=float, default=None, help="snapshot interval of simulated time")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--arch", choices=["cpu", "gpu"], default="cpu")
    r.add_argument("--precision", choices=["f32", "f64"], default="f64")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_procs_argument(r, f"one rank a core where mpi4py is installed and the scene has "
                           f"{launch.AUTO_MIN_PARTICLES} particles or more (not with --render, "
                           "--live, --arch gpu, TAISPH_THREADS set or a scene with "
                           f"{_one_process_names()}: the 2-D hydrostatic tank's and "
                           "mixed_radius_rest's defaults)")
    _add_output_args(r)
    _add_checkpoint_arguments(r)
    _add_resume_parser(sub)
    b = sub.add_parser("bench", help="particle-steps per second of the 2-D and 3-D dam breaks")
    b.add_argument("--dim", type=int, nargs="+", choices=[2, 3], default=[2, 3])
    b.add_argument("--precision", nargs="+", choices=["f32", "f64"], default=["f32", "f64"])
    b.add_argument("--steps", type=int, default=200)
    b.add_argument("--arch", choices=["cpu", "gpu"], default="cpu")
    b.add_argument("--threads", type=int, default=None,
                   help="CPU threads (as TAISPH_THREADS; 1: serial loops, pairs in SIMD lanes)")
    b.add_argument("--configurations", choices=["all", "this"], default="all",
                   help="all (default): this process on Taichi's threads, one thread and one MPI "
                        "rank a core (child processes), with the defaults' and the best figures; "
                        "this: this process only (what --threads N implies)")
    b.add_argument("--csv", default=None, help="also write the table as CSV")
    b.add_argument("--particles", type=float, default=None,
                   help="fluid particles of the dam break (e.g. 1e6), instead of the fixed dx")
    _add_validate_parser(sub)
    return p


def main(argv=None) -> int:
    args = make_parser().parse_args(argv)
    args.argv_text = list(sys.argv[1:] if argv is None else argv)[1:]
    handlers = {"list": cmd_list, "run": cmd_run, "bench": cmd_bench, "resume": cmd_resume,
                "validate": cmd_validate}
    try:
        return handlers[args.command](args)
    except TaisphError as exc:
        print(f"taisph: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a fault of the machine no check foresaw: one line naming the path
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"taisph: cannot read or write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("taisph: out of memory: choose a larger dx or a smaller scene", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        from .parallel import launched_rank

        if launched_rank() == 0:  # on ranks every one is interrupted: one line says it
            print("taisph: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
