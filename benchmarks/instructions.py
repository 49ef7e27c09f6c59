#!/usr/bin/env python3
"""Instructions a step of the compiled kernels, counted by valgrind, for one or more checkouts:
a figure the machine's load cannot move (this VM has no hardware counters for ``perf``, and its
speed moves by up to 2x between timed runs; docs/performance.md).

    python benchmarks/instructions.py TREE [TREE ...] [--precision f64] [--dx 0.02]
        [--short 20] [--long 120] [--simulation] [--dim 2] [--both-sides]
        [--kernel forces|pressure_and_walls]

For each TREE (a directory holding ``taisph``: a ``git worktree`` of a commit) the dam break
(``--dim`` 2 or 3) runs as a one-rank ``DistributedSimulation`` (``--simulation``: a
``Simulation``; with ``--both-sides`` one that evaluates each pair from both of its particles,
``half_pairs=False``: the pair evaluation of the 3-D rows on Taichi's threads, here on one
thread; with ``--dim 3`` pass a ``--dx`` such as 0.1, the 2-D default is slow in 3-D) with
``TAISPH_THREADS=1``, first once natively to fill a private Taichi offline cache (so that neither
counted run compiles), then twice under ``valgrind --tool=cachegrind --cache-sim=no
--smc-check=all``, for ``--short`` and ``--long`` steps. The instructions of the JIT-compiled
kernels (cachegrind's ``???:???``: Taichi's code has no symbols) of the long run less the short
one's, over the steps between, are the kernels' instructions a step (set-up, compilation and
the first steps cancel). Prints them per tree and the ratio to the first tree. ``--kernel
NAME`` (with ``--simulation`` or ``--both-sides``): after 3 steps, the solver's kernel NAME
launched alone ``--short`` and ``--long`` times instead of the steps (instructions a launch:
which pass a difference lies in). Needs valgrind (Debian's package); each tree takes some
minutes.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

STEPPER = r"""
import sys
sys.path.insert(0, sys.argv[1])
import taisph
n, prec, dx, which = int(sys.argv[2]), sys.argv[3], float(sys.argv[4]), sys.argv[5]
dim, kernel = int(sys.argv[6]), sys.argv[7]
if which == "distributed":
    # (before the scene: MPI's start-up under valgrind aborts once the heap has grown,
    # "brk segment overflow")
    from taisph.parallel.driver import DistributedSimulation
scene = taisph.scenes.dam_break(dim=dim, dx=dx)
if which == "both-sides":
    sim = taisph.Simulation(scene, arch="cpu", precision=prec, half_pairs=False)
elif which == "simulation":
    sim = taisph.Simulation(scene, arch="cpu", precision=prec)
else:
    sim = DistributedSimulation(scene, arch="cpu", precision=prec)
if kernel == "-":
    for _ in range(n):
        sim.step()
else:
    for _ in range(3):
        sim.step()
    ns, cut = sim.neighbors.search_range(sim.max_support), sim.max_support
    launch = getattr(sim.solver, kernel)
    for _ in range(n):
        launch(ns, cut)
    import taichi as ti
    ti.sync()
"""


def jit_instructions(out_file: Path) -> int:
    """The ``???:???`` line of cg_annotate: the instructions of code without symbols."""
    text = subprocess.run(["cg_annotate", str(out_file)], capture_output=True, text=True,
                          check=True).stdout
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+)\s.*\?\?\?:\?\?\?\s*$", line)
        if m:
            return int(m.group(1).replace(",", ""))
    raise RuntimeError(f"no ???:??? line in cg_annotate {out_file}")


# what the counted run is, by its name in STEPPER
MODES = {"distributed": "DistributedSimulation on 1 rank", "simulation": "Simulation",
         "both-sides": "Simulation, pairs from both sides"}


def mode(args) -> str:
    return "both-sides" if args.both_sides else "simulation" if args.simulation else "distributed"


def count(tree: Path, args, work: Path) -> float:
    script = work / "stepper.py"
    script.write_text(STEPPER)
    key = abs(hash(str(tree)))  # the tree's own cache and counts in the shared directory
    env = dict(os.environ, TAISPH_THREADS="1", OMP_NUM_THREADS="1",
               TI_OFFLINE_CACHE_FILE_PATH=str(work / f"cache-{key}"))
    base = [sys.executable, str(script), str(tree)]
    tail = [args.precision, str(args.dx), mode(args), str(args.dim), args.kernel or "-"]
    warm = subprocess.run(base + ["2"] + tail, env=env, capture_output=True, text=True)  # the cache
    if warm.returncode != 0:
        sys.exit(f"instructions: {tree} does not run (exit {warm.returncode}):\n{warm.stderr[-3000:]}")
    jit = {}
    for n in (args.short, args.long):
        out = work / f"cg.{key}.{n}"
        run = subprocess.run(["valgrind", "--tool=cachegrind", "--cache-sim=no",
                              "--smc-check=all", f"--cachegrind-out-file={out}"]
                             + base + [str(n)] + tail, env=env, capture_output=True, text=True)
        if run.returncode != 0:
            sys.exit(f"instructions: {tree}, {n} steps under valgrind failed (exit "
                     f"{run.returncode}):\n{run.stderr[-3000:]}")
        jit[n] = jit_instructions(out)
    return (jit[args.long] - jit[args.short]) / (args.long - args.short)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+", type=Path)
    ap.add_argument("--precision", default="f64", choices=["f32", "f64"])
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--short", type=int, default=20)
    ap.add_argument("--long", type=int, default=120)
    ap.add_argument("--simulation", action="store_true",
                    help="a one-process Simulation instead of a one-rank DistributedSimulation")
    ap.add_argument("--both-sides", action="store_true",
                    help="a Simulation that evaluates each pair from both sides (half_pairs=False)")
    ap.add_argument("--dim", type=int, default=2, choices=[2, 3])
    ap.add_argument("--kernel", choices=["forces", "pressure_and_walls"], default=None,
                    help="count one kernel's launches instead of the steps")
    a = ap.parse_args(argv)
    if a.kernel and not (a.simulation or a.both_sides):
        ap.error("--kernel needs --simulation or --both-sides (a Simulation's solver)")
    if a.long <= a.short:
        ap.error(f"--long ({a.long}) must be larger than --short ({a.short})")
    for tool in ("valgrind", "cg_annotate"):
        if shutil.which(tool) is None:
            ap.error(f"{tool} not found: install Debian's valgrind package")
    for tree in a.trees:
        if not (tree / "taisph" / "__init__.py").is_file():
            ap.error(f"{tree} holds no taisph package (a worktree of a commit is expected)")
    unit = f"launch of {a.kernel}" if a.kernel else "step"
    with tempfile.TemporaryDirectory() as tmp:
        per_step = {}
        for tree in a.trees:
            per_step[tree] = count(tree.resolve(), a, Path(tmp))
            print(f"{tree}: {per_step[tree] / 1e6:.4f} M instructions a {unit}", flush=True)
    first = per_step[a.trees[0]]
    counted = f"launches of {a.kernel}" if a.kernel else "steps"
    print(f"\n{a.dim}-D dam break dx={a.dx}, {a.precision}, {MODES[mode(a)]}, 1 thread, "
          f"{counted} {a.short}..{a.long}")
    print(f"| tree | M instructions a {unit} | against the first |\n|---|---|---|")
    for tree, v in per_step.items():
        print(f"| {tree} | {v / 1e6:.3f} | {v / first:.3f} |")


if __name__ == "__main__":
    main()
