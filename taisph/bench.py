"""``taisph bench``: particle-steps per second of the standard dam breaks, compile time apart.

2-D: column 1 x 2 in a tank 4 wide, dx = 0.01 (20,000 fluid particles, the geometry of PySPH's
``dam_break_2d``). 3-D: column 1 x 2 x 1, dx = 1/37 (101,306 fluid particles).
"""
from __future__ import annotations

import time

import numpy as np

CASES = {2: dict(dim=2, dx=0.01), 3: dict(dim=3, dx=1.0 / 37)}


def dx_for_particles(dim: int, fluid: float) -> float:
    """The spacing that gives about ``fluid`` fluid particles in the dam break's column
    (a x 2a, a x 2a x a with a = 1: 2 / dx^dim of them)."""
    return (2.0 / float(fluid)) ** (1.0 / dim)


def bench_case(dim: int, precision: str, steps: int, arch: str = "cpu", repeats: int = 3,
               dx: float | None = None) -> dict:
    from . import Simulation, runtime, scenes

    case = dict(CASES[dim]) if dx is None else dict(dim=dim, dx=float(dx))
    t0 = time.perf_counter()
    sim = Simulation(scenes.dam_break(**case), arch=arch, precision=precision)
    sim.step()
    startup = time.perf_counter() - t0
    chunk = max(1, steps // repeats)
    rates = []
    for _ in range(repeats):
        t1 = time.perf_counter()
        sim.run(steps=chunk)
        rates.append(sim.n * chunk / (time.perf_counter() - t1))
    rate = float(np.median(rates))
    list_bytes = sim.neighbors.bytes_allocated()
    return {"case": f"dam_break_{dim}d", "precision": precision, "arch": arch,
            "threads": runtime.cpu_threads(),
            "actual_arch": runtime.actual_arch(), "dx": case["dx"],
            "particles": sim.n, "fluid": sim.n_fluid, "steps": 1 + chunk * repeats,
            "startup_seconds": round(startup, 3),
            "compile_seconds": round(sim.timing()["compile_seconds"], 3),
            "particle_steps_per_s": round(rate), "fluid_particle_steps_per_s": round(rate * sim.n_fluid / sim.n),
            "bytes_per_particle": sim.bytes_per_particle(),
            "neighbor_rebuilds": sim.neighbor_rebuilds, "half_pairs": sim.half_pairs,
            "pair_lanes": sim.solver.lanes,
            "list_bytes_per_particle": round(list_bytes / sim.n),
            # the particle fields and the neighbour lists (Taichi's own buffers apart)
            "memory_mb": round(sim.bytes_per_particle() * sim.n / 1e6, 1),
            "ms_per_step": round(1e3 * sim.n / rate, 3)}


def run_bench(dims=(2, 3), precisions=("f32", "f64"), steps=200, arch="cpu", printer=print,
              particles=None):
    """The table; ``particles`` (fluid particles wanted) sets dx per dim instead of CASES."""
    rows = []
    cols = ["case", "precision", "particles", "fluid", "steps", "startup_seconds", "compile_seconds",
            "particle_steps_per_s", "fluid_particle_steps_per_s", "neighbor_rebuilds", "half_pairs",
            "pair_lanes", "threads"] + (["actual_arch", "ms_per_step", "memory_mb"]
                                        if arch != "cpu" or particles else [])
    printer("  ".join(f"{c:>14}" for c in cols))
    for dim in dims:
        for prec in precisions:
            row = bench_case(dim, prec, steps, arch,
                             dx=None if particles is None else dx_for_particles(dim, particles))
            rows.append(row)
            printer("  ".join(f"{row[c]!s:>14}" for c in cols))
    if rows:
        printer(configuration_line(rows[0]))
    return rows


def configuration_line(row: dict) -> str:
    """What configuration the rows ran in, and the others there are (docs/performance.md)."""
    if row["actual_arch"] not in ("x64", "arm64"):
        return f"configuration: {row['actual_arch']} (GPU), pairs row by row"
    lanes = (f"fluid pairs stored once, {row['pair_lanes']} at a time in SIMD lanes"
             if row["pair_lanes"] else "pairs row by row")
    return (f"configuration: {row['threads']} CPU thread(s) in one process, {lanes}; "
            "others: --threads N, or MPI ranks (mpiexec -n N taisph run ...; docs/performance.md)")
