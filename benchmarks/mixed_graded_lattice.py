"""Mixed-radius tank at rest (issue 15), a prototype: the band before the jump filled with
columns whose spacing grows from dx to the coarse one (h = alpha times each column's own
spacing), instead of the scene's graded radii on the fine lattice (``grade``).

python benchmarks/mixed_graded_lattice.py --dx 0.025 [--ratio 2] [--grade 3] [--relax 30]
    [--t 1] [--set key=value ...]

Columns k = 0 .. K-1 of widths s_k = dx ratio^((k + 1/2) / K), scaled to fill grade coarse
spacings, each with ny = round(depth / s_k) rows of height depth / ny (the surface stays flat)
and a floor of wall rows as thick as the fine walls; masses of each cell at the hydrostatic
density (eq. (58)); then the scene's relaxation sweeps. Prints p95, max (fine spacings) and
v_max / c0 at t.
"""
import argparse
import math
import time

import numpy as np

import taisph
from taisph.scene import FLUID, radius_for_spacing
from taisph.scenes.drops import _keep_part
from taisph.scenes.relax import relax_packing
from taisph.scenes.water import hydrostatic_density
from taisph.values import parse_text


def build(dx, ratio=2, grade=3.0, relax=30, width=1.0, depth=1.0, **kw):
    s = taisph.scenes.mixed_radius_rest(dx=dx, ratio=ratio, grade=0.0, relax=0, width=width,
                                        depth=depth, **kw)
    coarse = ratio * dx
    band = grade * coarse
    xa, xb = width / 2 - band, width / 2
    rho = hydrostatic_density(s, depth)
    thick = 0.0
    for p in s._parts:  # the fine fluid and the fine floor under the band go
        x, kind = p["x"], np.asarray(p["kind"])
        drop = (x[:, 0] > xa) & (x[:, 0] < xb) & ((kind == FLUID) | (x[:, -1] < 0))
        if (drop & (kind != FLUID)).any():
            thick = max(thick, -x[drop & (kind != FLUID), -1].min() + dx / 2)
        _keep_part(p, ~drop)
    k_cols = max(1, int(round(band / (0.5 * (dx + coarse)))))
    widths = np.array([dx * ratio ** ((k + 0.5) / k_cols) for k in range(k_cols)])
    widths *= band / widths.sum()
    edges = xa + np.concatenate([[0.0], np.cumsum(widths)])
    fluid, walls = [], []  # (x, y, cell)
    for k, sx in enumerate(widths):
        xc = 0.5 * (edges[k] + edges[k + 1])
        ny = max(2, int(round(depth / sx)))
        ty = depth / ny
        fluid += [(xc, (j + 0.5) * ty, sx * ty) for j in range(ny)]
        walls += [(xc, -(j + 0.5) * ty, sx * ty) for j in range(int(math.ceil(thick / ty - 1e-9)))]
    for rows, kind in ((fluid, "fluid"), (walls, "wall")):
        a = np.array(rows)
        x, cell = a[:, :2], a[:, 2]
        mass = rho(x) * cell if kind == "fluid" else np.maximum(rho(x), s.rho0) * cell
        s.add_particles(x, rad=np.array([radius_for_spacing(math.sqrt(c), 2) for c in cell]),
                        m=mass, rho=rho if kind == "fluid" else None, kind=kind,
                        block=f"graded {kind}")
    if relax:
        relax_packing(s, relax, beta=0.1, surface=depth, surface_layer=2.0 * coarse, rho=rho)
    return s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.025)
    ap.add_argument("--ratio", type=int, default=2)
    ap.add_argument("--grade", type=float, default=3.0)
    ap.add_argument("--relax", type=int, default=30)
    ap.add_argument("--t", type=float, default=1.0)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    kw = {k: parse_text(v) for k, v in (it.split("=", 1) for it in a.set)}
    scene = build(a.dx, a.ratio, a.grade, a.relax, **kw)
    sim = taisph.Simulation(scene, precision="f64")
    s0 = sim.snapshot()
    t0 = time.perf_counter()
    sim.run(a.t)
    s = sim.snapshot()
    f = s0["kind"] == FLUID
    d = np.linalg.norm(s["x"][f] - s0["x"][f], axis=1) / a.dx
    v = np.linalg.norm(s["v"][f], axis=1).max() / sim.params.c0
    print(f"RESULT graded lattice dx={a.dx} ratio={a.ratio} grade={a.grade} relax={a.relax} "
          f"set={a.set} n={sim.n} p95={np.percentile(d, 95):.3g} max={d.max():.3g} "
          f"vmax={v:.3g} wall={time.perf_counter() - t0:.1f}s")


if __name__ == "__main__":
    main()
