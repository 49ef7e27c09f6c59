#!/usr/bin/env python3
"""Taichi's kernel profiler over the 2-D dam break: each loop of the fused step apart.

    TAISPH_THREADS=2 python benchmarks/kernel_loops.py [--precision f32] [--steps 500] [--dx 0.01]

After 20 steps (compiled, lists built) the profiler is cleared and ``--steps`` steps are run;
Taichi prints each kernel's loops (``fused_step_..._kernel_N``: one line a loop of the fused
step) with their total, count, minimum, average and maximum. On a shared machine the minima
are the stable figure; compare trees with ``PYTHONPATH=TREE``.
"""
import argparse


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--precision", default="f32", choices=["f32", "f64"])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--dx", type=float, default=0.01)
    a = ap.parse_args()
    import os

    os.environ["TAISPH_PROFILE"] = "1"  # ti.init(kernel_profiler=True)
    import taichi as ti

    import taisph

    sim = taisph.Simulation(taisph.scenes.dam_break(dx=a.dx), precision=a.precision)
    sim.run(steps=20)
    ti.profiler.clear_kernel_profiler_info()
    sim.run(steps=a.steps)
    ti.profiler.print_kernel_profiler_info()


if __name__ == "__main__":
    main()
