"""The cost of eq. (81)'s sweeps (issue 15): seconds per 300 steps of the 1:2 tank at dx = 0.025 with
0, 2 and 4 sweeps of Scene.kernel_sum_correction, five interleaved repeats (medians, the ratio to
no sweeps and each repeat's ratio).

TAISPH_THREADS=1 python benchmarks/mixed_cost.py
"""
import time

import numpy as np

import taisph

res = {k: [] for k in (0, 2, 4)}
sims = {}
for k in res:
    sc = taisph.scenes.mixed_radius_rest(dx=0.025).replace(kernel_sum_correction=k)
    sims[k] = taisph.Simulation(sc, precision="f64")
    sims[k].run(steps=20)
for rep in range(5):
    for k in res:
        t0 = time.perf_counter(); sims[k].run(steps=300); res[k].append(time.perf_counter() - t0)
base = np.median(res[0])
for k in res:
    print(k, "sweeps: median s/300 steps", round(np.median(res[k]), 3), "ratio", round(np.median(res[k]) / base, 3),
          "per-repeat", [round(a / b, 3) for a, b in zip(res[k], res[0])])
