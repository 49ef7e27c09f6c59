"""Mixed-radius tank at rest (issue 15): how the displacement grows in time, by region.

python benchmarks/mixed_settling.py --dx 0.025 [--set key=value ...] [--attr key=value ...]
    [--times 0.125,0.25,0.5,1,1.5,2,3] [--graded-lattice]

At each time: p95 and max of |x(t) - x(0)| in the fine spacing, v_max / c0, and the mean
vertical displacement (in fine spacings) of the fine fluid far from the jump (x < 0.3), of the
graded band (0.35 < x < 0.5) and of the coarse fluid far from it (x > 0.7): a settling levels
off, a circulation keeps growing. ``--set``: ``mixed_radius_rest`` keywords; ``--attr``: Scene
fields set afterwards (e.g. ``gradient_correction=true``); ``--graded-lattice``: the band filled
by columns of graded spacing instead (benchmarks/mixed_graded_lattice.py).
"""
import argparse

import numpy as np

import taisph
from taisph.values import parse_text


def pairs(items):
    return {k: parse_text(v) for k, v in (it.split("=", 1) for it in items)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.025)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--attr", action="append", default=[])
    ap.add_argument("--times", default="0.125,0.25,0.5,1,1.5,2,3")
    ap.add_argument("--graded-lattice", action="store_true")
    a = ap.parse_args()
    if a.graded_lattice:
        from mixed_graded_lattice import build

        scene = build(a.dx, **pairs(a.set))
    else:
        scene = taisph.scenes.mixed_radius_rest(dx=a.dx, **pairs(a.set))
    if a.attr:
        scene = scene.replace(**pairs(a.attr))
    sim = taisph.Simulation(scene, precision="f64")
    s0 = sim.snapshot()
    f = s0["kind"] == taisph.FLUID
    x0 = s0["x"][f]
    X = x0[:, 0]
    regions = {"fine (x < 0.3)": X < 0.3, "band (0.35 < x < 0.5)": (X > 0.35) & (X < 0.5),
               "coarse (x > 0.7)": X > 0.7}
    for t in (float(v) for v in a.times.split(",")):
        sim.run(t)
        s = sim.snapshot()
        d = s["x"][f] - x0
        n = np.linalg.norm(d, axis=1) / a.dx
        v = np.linalg.norm(s["v"][f], axis=1).max() / sim.params.c0
        dy = "  ".join(f"{k} {d[m, -1].mean() / a.dx:+.3f}" for k, m in regions.items())
        print(f"t {t:5.3f}  p95 {np.percentile(n, 95):.3f}  max {n.max():.3f}  v_max/c0 {v:.2e}  "
              f"mean dy: {dy}", flush=True)


if __name__ == "__main__":
    main()
