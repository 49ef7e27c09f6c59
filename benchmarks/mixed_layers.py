"""Mixed radius at rest with a horizontal interface (issue 15): a tank of water at rest, its lower
half on one lattice and its upper half on the other (the fine one on top, or with --coarse-top
the coarse one), each with walls on its own lattice, h = 1.215 times each spacing, cell masses
(eq. (58)) and the scene's 30 relaxation sweeps; as benchmarks/mixed_rest.py but with the jump
along a line of constant pressure.

python benchmarks/mixed_layers.py --dx 0.025 --ratio 2 [--coarse-top] [--t 1.0] [--relax 30]
"""
import argparse, math, time
import numpy as np
import taisph
from taisph.scene import Scene, hydrostatic_density
from taisph.scenes.water import lattice_masses, stable_lattice_alpha
from taisph.scenes.drops import _keep_part
from taisph.scenes.relax import relax_packing

ap = argparse.ArgumentParser()
ap.add_argument("--dx", type=float, default=0.025)
ap.add_argument("--ratio", type=int, default=2)
ap.add_argument("--t", type=float, default=1.0)
ap.add_argument("--coarse-top", action="store_true")
ap.add_argument("--relax", type=int, default=30)
ap.add_argument("--periodic", action="store_true", help="periodic in x: no side walls")
a = ap.parse_args()
dx, r = a.dx, a.ratio
c = r * dx
g, depth, width, rho0 = 9.81, 1.0, 1.0, 1000.0
alpha = stable_lattice_alpha(2)
layers_c = 3; layers_f = 3 * r
pad = layers_c * c + dx
s = Scene(dim=2, name="layers", rho0=rho0, c0=10 * math.sqrt(2 * g * depth), gravity=(0, -g), eos="tait",
          density="continuity", delta=0.1, av_alpha=0.1, alpha=alpha, t_end=a.t,
          domain=((0.0, -pad), (width, 1.5 + pad)) if a.periodic else ((-pad, -pad), (width + pad, 1.5 + pad)),
          periodic=(True, False) if a.periodic else None)
rho = hydrostatic_density(s, depth)
yi = 0.5
lo_d, hi_d = (c, dx) if not a.coarse_top else (dx, c)   # spacing below / above yi
s.add_block((0, 0), (width, yi), lo_d, rho=rho, m=lattice_masses(rho, rho0, lo_d, 2)[0], block="below")
s.add_block((0, yi), (width, depth), hi_d, rho=rho, m=lattice_masses(rho, rho0, hi_d, 2)[0], block="above")
for d, keep in ((lo_d, lambda x: x[:, 1] < yi), (hi_d, lambda x: x[:, 1] > yi)):
    s.add_wall_box((0, 0), (width, 1.5), d, layers=max(3, math.ceil(2 * 1.215 * c / d)), open_top=True,
                   m=lattice_masses(rho, rho0, d, 2)[1])
    xw = s._parts[-1]["x"]
    _keep_part(s._parts[-1], keep(xw) & ((xw[:, 0] > 0) & (xw[:, 0] < width) if a.periodic else True))
if a.relax:
    relax_packing(s, a.relax, beta=0.1, surface=depth, surface_layer=2 * c, rho=rho)
t0 = time.perf_counter()
sim = taisph.Simulation(s, precision="f64")
s0 = sim.snapshot()
for t in (0.25, 0.5, 1.0):
    if t > a.t: break
    sim.run(t)
    sn = sim.snapshot(); f = sn["kind"] == 0
    d = np.linalg.norm(sn["x"][f] - s0["x"][f], axis=1) / dx
    v = np.linalg.norm(sn["v"][f], axis=1) / sim.params.c0
    print(f"t={t}: p95={np.percentile(d,95):.3g} max={d.max():.3g} vmax={v.max():.3g}")
fine = sn["rad"][f] <= sn["rad"][f].min() * 1.0001
for lab, sel in (("fine", fine), ("coarse", ~fine)):
    dd = (sn["x"][f][sel] - s0["x"][f][sel]) / dx
    print(lab, "mean disp", np.round(dd.mean(axis=0), 3), "p95", np.round(np.percentile(np.linalg.norm(dd, axis=1), 95), 3))
top = np.argsort(d)[-4:]
print("largest at", np.round(s0["x"][f][top], 3), np.round(d[top], 2), f"wall {time.perf_counter()-t0:.0f}s")
