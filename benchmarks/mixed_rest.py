"""Mixed-radius tank at rest (issue 15): displacement and speed at t_end for scheme variants.

python benchmarks/mixed_rest.py --dx 0.05 --ratio 2 --t 1.0 [--set key=value ...]
    [--attr key=value ...]
Prints p95 and max of |x(t) - x(0)| in the fine spacing dx, v_max / c0, wall seconds.
``--set``: keywords of ``taisph.scenes.mixed_radius_rest`` (e.g. ``grade=0
kernel_sum_correction=0``: the sharp jump without the correction, the scene before them);
``--attr``: Scene fields set after it is built (e.g. ``gradient_correction=true``).
"""
import argparse
import time

import numpy as np

import taisph
from taisph.values import parse_text


def relaxed(scene, t_relax, av):
    """The scene with its fluid moved to where a damped run (av_alpha = av) left it after
    t_relax, at rest, with that run's density (the walls as they were)."""
    import copy

    damp = copy.deepcopy(scene)
    damp.av_alpha = av
    sim = taisph.Simulation(damp, precision="f64")
    sim.run(t_relax)
    s = sim.snapshot()
    sim.close()
    out = copy.deepcopy(scene)
    out._parts = [p for p in out._parts if np.all(p["kind"] != taisph.FLUID)]
    f = s["kind"] == taisph.FLUID
    out.add_particles(s["x"][f], rad=s["rad"][f], m=s["m"][f], rho=s["rho"][f], block="relaxed")
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.05)
    ap.add_argument("--ratio", type=int, default=2)
    ap.add_argument("--t", type=float, default=1.0)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--relax", type=float, default=0.0,
                    help="first run this long with --relax-av, then restart at rest from there")
    ap.add_argument("--relax-av", type=float, default=1.0)
    ap.add_argument("--attr", action="append", default=[])
    a = ap.parse_args()
    kw = {}
    for item in a.set:
        k, v = item.split("=", 1)
        kw[k] = parse_text(v)
    scene = taisph.scenes.mixed_radius_rest(dx=a.dx, ratio=a.ratio, t_end=a.t, **kw)
    for item in a.attr:
        k, v = item.split("=", 1)
        setattr(scene, k, parse_text(v))
    t0 = time.perf_counter()
    if a.relax > 0:
        scene = relaxed(scene, a.relax, a.relax_av)
    sim = taisph.Simulation(scene, precision="f64")
    s0 = sim.snapshot()
    sim.run(a.t)
    wall = time.perf_counter() - t0
    s = sim.snapshot()
    f = s["kind"] == taisph.FLUID
    d = np.linalg.norm(s["x"][f] - s0["x"][f], axis=1) / a.dx
    v = np.linalg.norm(s["v"][f], axis=1) / sim.params.c0
    print(f"RESULT ratio={a.ratio} dx={a.dx} set={a.set} n={sim.n} steps={sim.step_count} "
          f"p95={np.percentile(d, 95):.3g} max={d.max():.3g} vmax={v.max():.3g} wall={wall:.1f}s")
    x0f, xf = s0["x"][f], s["x"][f]
    fine = s["rad"][f] <= s["rad"][f].min() * 1.0001
    for label, sel in (("fine", fine), ("coarse", ~fine)):
        dd = (xf[sel] - x0f[sel]) / a.dx
        print(f"{label}: mean displacement {np.round(dd.mean(axis=0), 3)} dx, surface "
              f"{xf[sel][:, -1].max():.4f} (t=0 {x0f[sel][:, -1].max():.4f}), p95 "
              f"{np.percentile(np.linalg.norm(dd, axis=1), 95):.3g}")
    top = np.argsort(d)[-6:][::-1]
    print("largest at x0 =", [tuple(np.round(s0["x"][f][k], 3)) for k in top],
          "d =", np.round(d[top], 2), "vector/dx =",
          [tuple(np.round((s["x"][f][k] - s0["x"][f][k]) / a.dx, 2)) for k in top[:3]])


if __name__ == "__main__":
    main()
