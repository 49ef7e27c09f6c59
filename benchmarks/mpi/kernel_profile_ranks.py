#!/usr/bin/env python3
"""Taichi's kernel profiler on each MPI rank over the 2-D dam break (dx = 0.01):

    TAISPH_THREADS=1 mpiexec -n 2 python benchmarks/mpi/kernel_profile_ranks.py [f64] [500]

After 20 steps the profiler is cleared, then the given steps run; each rank prints its step
kernels' lines (total, count, minimum, average, maximum). On a shared machine the minima are the
steadier figure; compare trees with ``PYTHONPATH=TREE``.
"""
import contextlib
import io
import os
import sys

os.environ["TAISPH_PROFILE"] = "1"  # ti.init(kernel_profiler=True)
import taichi as ti  # noqa: E402

import taisph  # noqa: E402
from taisph.parallel import DistributedSimulation  # noqa: E402


def main():
    prec = sys.argv[1] if len(sys.argv) > 1 else "f64"
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 500
    sim = DistributedSimulation(taisph.scenes.dam_break(dim=2, dx=0.01), precision=prec)
    sim.run(steps=20)
    ti.profiler.clear_kernel_profiler_info()
    sim.run(steps=steps)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        ti.profiler.print_kernel_profiler_info()
    lines = [ln for ln in buf.getvalue().splitlines() if "fused_step" in ln or "predict_pack" in ln]
    every = sim.comm.gather(lines, root=0)
    if sim.is_root:
        for rank, got in enumerate(every):
            for ln in got:
                print(f"rank {rank}: {ln.strip()}")


if __name__ == "__main__":
    main()
