"""``taisph bench``: particle-steps per second of the standard dam breaks, compile time apart.

2-D: column 1 x 2 in a tank 4 wide, dx = 0.01 (20,000 fluid particles, the geometry of PySPH's
``dam_break_2d``). 3-D: column 1 x 2 x 1, dx = 1/37 (101,306 fluid particles).
"""
from __future__ import annotations

import time

import numpy as np

CASES = {2: dict(dim=2, dx=0.01), 3: dict(dim=3, dx=1.0 / 37)}


def bench_case(dim: int, precision: str, steps: int, arch: str = "cpu", repeats: int = 3) -> dict:
    from . import Simulation, scenes

    t0 = time.perf_counter()
    sim = Simulation(scenes.dam_break(**CASES[dim]), arch=arch, precision=precision)
    sim.step()
    startup = time.perf_counter() - t0
    chunk = max(1, steps // repeats)
    rates = []
    for _ in range(repeats):
        t1 = time.perf_counter()
        sim.run(steps=chunk)
        rates.append(sim.n * chunk / (time.perf_counter() - t1))
    rate = float(np.median(rates))
    return {"case": f"dam_break_{dim}d", "precision": precision, "arch": arch,
            "particles": sim.n, "fluid": sim.n_fluid, "steps": 1 + chunk * repeats,
            "startup_seconds": round(startup, 3),
            "compile_seconds": round(sim.timing()["compile_seconds"], 3),
            "particle_steps_per_s": round(rate), "fluid_particle_steps_per_s": round(rate * sim.n_fluid / sim.n),
            "bytes_per_particle": sim.bytes_per_particle(),
            "neighbor_rebuilds": sim.neighbor_rebuilds, "half_pairs": sim.half_pairs,
            "pair_lanes": sim.solver.lanes,
            "list_bytes_per_particle": round(sim.neighbors.capacity
                                             * sim.neighbors.bytes_per_entry() / sim.n)}


def run_bench(dims=(2, 3), precisions=("f32", "f64"), steps=200, arch="cpu", printer=print):
    rows = []
    cols = ["case", "precision", "particles", "fluid", "steps", "startup_seconds", "compile_seconds",
            "particle_steps_per_s", "fluid_particle_steps_per_s", "neighbor_rebuilds", "half_pairs",
            "pair_lanes"]
    printer("  ".join(f"{c:>14}" for c in cols))
    for dim in dims:
        for prec in precisions:
            row = bench_case(dim, prec, steps, arch)
            rows.append(row)
            printer("  ".join(f"{row[c]!s:>14}" for c in cols))
    return rows
