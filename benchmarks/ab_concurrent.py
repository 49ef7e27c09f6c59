#!/usr/bin/env python3
"""Two checkouts' one-thread rows at the same time, one on each core, swapping cores each repeat:
on a shared machine whose speed drifts by tens of percent within a minute, two runs side by side
see the same drift in time (not the two cores' own differences: measured on this 2-core VM,
2026-12-21, 389a1d0 against main with eq. (33) off, f64, the 6 pairs still spread 0.86-1.24).

    python benchmarks/ab_concurrent.py TREE_A TREE_B [--dim 2] [--precision f64] [--repeat 6]

Each run is run_peers.py's taisph script (the 2-D or 3-D dam break, ``--steps`` steps after
one), ``TAISPH_THREADS=1``, pinned with ``taskset``. Prints each pair's rates (M particle-steps/s)
and B / A, and the median of the ratios. Needs two cores, and nothing else running.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "peers"))
from run_peers import TAISPH_SCRIPT  # noqa: E402


def start(tree: Path, core: int, dx: float, steps: int, precision: str, dim: int):
    env = dict(os.environ, PYTHONPATH=str(tree), TAISPH_THREADS="1")
    for k in [k for k in env if k.startswith(("PMI", "OMPI"))]:
        del env[k]
    cmd = ["taskset", "-c", str(core), sys.executable, "-c", TAISPH_SCRIPT, str(dx), str(steps),
           precision, str(dim)]
    return subprocess.Popen(cmd, env=env, cwd=tree, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)


def rate(proc, steps: int) -> float:
    out, _ = proc.communicate()
    res = json.loads(out.split("RESULT ", 1)[1].splitlines()[0])
    return res["particles"] * (steps - 1) / res["loop"] / 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--dim", type=int, default=2, choices=[2, 3])
    ap.add_argument("--precision", default="f64", choices=["f32", "f64"])
    ap.add_argument("--steps", type=int, default=None, help="default 500 (2-D), 40 (3-D)")
    ap.add_argument("--repeat", type=int, default=6)
    a = ap.parse_args(argv)
    steps = a.steps or (500 if a.dim == 2 else 40)
    dx = 0.01 if a.dim == 2 else 1 / 37
    ratios = []
    for rep in range(a.repeat):
        core_a, core_b = (0, 1) if rep % 2 == 0 else (1, 0)
        pa = start(a.a.resolve(), core_a, dx, steps, a.precision, a.dim)
        pb = start(a.b.resolve(), core_b, dx, steps, a.precision, a.dim)
        ra, rb = rate(pa, steps), rate(pb, steps)
        ratios.append(rb / ra)
        print(f"repeat {rep + 1}: A (core {core_a}) {ra:.3f} M, B (core {core_b}) {rb:.3f} M, "
              f"B / A {rb / ra:.3f}", flush=True)
    print(f"{a.dim}-D, {a.precision}, one thread each: median B / A {statistics.median(ratios):.3f} "
          f"(of {a.repeat}; range {min(ratios):.3f}-{max(ratios):.3f})")


if __name__ == "__main__":
    sys.exit(main())
