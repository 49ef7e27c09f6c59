#!/usr/bin/env python3
"""A teaching lab's Python loop of ``sim.step()`` against ``sim.run(steps=...)``, on one Simulation.

    python benchmarks/step_loop.py [--dim 2] [--dx 0.01] [--precision f32] [--steps 100] [--repeat 7]

The two take turns on the same Simulation (the 2-D dam break by default), ``--steps`` steps each
time, ``--repeat`` times; prints the median milliseconds a step of each and the median of the
per-turn ratios (loop / run).
"""
import argparse
import statistics
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=2, choices=[2, 3])
    ap.add_argument("--dx", type=float, default=None, help="default 0.01 (2-D), 1/37 (3-D)")
    ap.add_argument("--precision", default="f32", choices=["f32", "f64"])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    import taisph

    dx = a.dx or (0.01 if a.dim == 2 else 1 / 37)
    sim = taisph.Simulation(taisph.scenes.dam_break(dim=a.dim, dx=dx), precision=a.precision)
    sim.run(steps=20)  # compiled, lists built
    loop, run = [], []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        for _ in range(a.steps):
            sim.step()
        loop.append((time.perf_counter() - t0) / a.steps)
        t0 = time.perf_counter()
        sim.run(steps=a.steps)
        run.append((time.perf_counter() - t0) / a.steps)
    ml, mr = statistics.median(loop), statistics.median(run)
    ratio = statistics.median([x / y for x, y in zip(loop, run)])
    print(f"{sim.n} particles, {a.precision}, {taisph.runtime.cpu_threads()} thread(s): "
          f"step() loop {1e3 * ml:.3f} ms a step, run(steps) {1e3 * mr:.3f} ms; "
          f"loop / run {ratio:.3f} (median of {a.repeat} paired turns)")


if __name__ == "__main__":
    main()
