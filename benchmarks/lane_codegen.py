#!/usr/bin/env python3
"""How Taichi's LLVM back end compiles a pair pass written in lanes, serially and in parallel loops.

    python benchmarks/lane_codegen.py [--threads 1] [--lanes 8] [--launches 50]

A 2-D lattice (150 x 150, jittered) and its ~220,000 pairs within 1.2 x the support; the terms
of taisph's stored pairs (cubic-spline gradient, Monaghan viscosity, continuity, delta-SPH)
are computed five ways, each timed as the median (and minimum) of ``--launches`` launches:

- ``scalar``: a pair an iteration, with branches;
- ``lanes serial``: ``--lanes`` pairs an iteration, component by component in lane vectors, the
  branches as selects, each term's lanes stored side by side, in a serialized loop;
- ``lanes parallel``: the same body in a parallel loop over ``--threads`` threads;
- ``lanes chunked``: a parallel loop over one chunk a thread, each a serial loop over blocks
  (a loop of ``--threads`` iterations: Taichi runs it on one thread, see
  ``taisph.runtime.loop_chunks``; it shows whether a serial loop inside a parallel body packs);
- ``blocked lanes parallel``: the parallel loop again, with the pair indices and the outputs
  placed in blocks of ``--lanes`` (``ti.root.dense(ti.i, n / L).dense(ti.i, L)``: the same 1-D
  index), as taisph's ``PairStore`` places the pair values where the loops are parallel (its
  pair indices stay flat).

On this project's 2-core VM (2026-12-15, a shared machine): with --threads 1, scalar 3.6-4.6
ms, lanes serial 0.81-1.32 ms, lanes parallel 2.9-4.5 ms; with --threads 2, 3.0, 0.82 and 1.68
ms. The flat parallel loop's body is not packed (its LLVM IR holds mostly 2-wide vectors), nor
the chunked one's: in Taichi's parallel-loop body LLVM cannot prove the lanes ``blk * L + l``
of a flat array adjacent (the index is an i32 sign-extended per lane), so it finds no SIMD
stores to start from. In blocks, the lanes of a block lie at constant offsets from one address:
measured 2026-12-20 (``--launches 300``, medians, the machine busy): 2 threads, lanes serial
1.01-1.10 ms, blocked lanes parallel 0.68-1.02 (minima 0.49-0.54); the LLVM IR
(``ti.init(print_kernel_llvm_ir_optimized=True)``) then holds the same 8-wide stores as the
serial loop. taisph therefore stores pairs in lanes on every CPU configuration
(``taisph.runtime.pair_lanes``), in blocks where the loops are parallel.
"""
import argparse
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--lanes", type=int, default=8)
    ap.add_argument("--launches", type=int, default=50)
    a = ap.parse_args()
    import taichi as ti

    ti.init(arch=ti.cpu, cpu_max_num_threads=a.threads, default_fp=ti.f32, fast_math=False,
            offline_cache=False, log_level=ti.WARN)
    L = a.lanes
    dx, nx = 0.01, 150
    rng = np.random.default_rng(0)
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(nx), indexing="ij"), -1).reshape(-1, 2) * dx
    g = g + rng.uniform(-0.1, 0.1, g.shape) * dx
    n, h = len(g), 1.3 * dx / 1.2
    sup, reach = 2.0 * h, 2.4 * h
    cells = {}
    for k, c in enumerate(map(tuple, (g // reach).astype(int))):
        cells.setdefault(c, []).append(k)
    pairs = []
    for (cx, cy), members in cells.items():
        near = [j for a_ in (-1, 0, 1) for b_ in (-1, 0, 1) for j in cells.get((cx + a_, cy + b_), [])]
        for i in members:
            d = g[near] - g[i]
            pairs += [(i, j) for j, r2 in zip(near, (d * d).sum(1)) if j > i and r2 < reach * reach]
    pairs = np.array(pairs, np.int32)
    m = len(pairs)
    mp = (m + L - 1) // L * L
    pad = np.concatenate([pairs, np.repeat(pairs[-1:], mp - m, 0)])
    pi, pj = ti.field(ti.i32, mp), ti.field(ti.i32, mp)
    pi.from_numpy(pad[:, 0].copy())
    pj.from_numpy(pad[:, 1].copy())
    x, v = ti.Vector.field(2, ti.f32, n), ti.Vector.field(2, ti.f32, n)
    rho, pr2 = ti.field(ti.f32, n), ti.field(ti.f32, n)
    x.from_numpy(g.astype(np.float32))
    v.from_numpy(rng.normal(size=(n, 2)).astype(np.float32))
    rho.from_numpy((1000 + rng.normal(size=n)).astype(np.float32))
    pr2.from_numpy(rng.uniform(0, 1, n).astype(np.float32))
    out = [ti.field(ti.f32, mp) for _ in range(4)]
    inv_h, cgw = 1.0 / h, 10.0 / (7 * np.pi) / h ** 4
    c0, alpha, delta, cut2, k0 = 40.0, 0.1, 0.1, sup * sup, 1000.0 / 1600.0
    V = ti.types.vector(L, ti.f32)

    @ti.kernel
    def scalar():
        for p in range(m):
            i, j = pi[p], pj[p]
            x_ij = x[i] - x[j]
            r2 = x_ij.dot(x_ij)
            o = ti.Vector.zero(ti.f32, 4)
            if r2 < cut2:
                r = ti.sqrt(r2)
                q = r * inv_h
                f = 0.0
                if q < 1.0:
                    f = -3.0 + 2.25 * q
                elif q < 2.0:
                    t = 2.0 - q
                    f = -0.75 * t * t / q
                gw = (f * cgw) * x_ij
                v_ij = v[i] - v[j]
                inv_d = 1.0 / (r2 + 0.01 * h * h)
                vx = v_ij.dot(x_ij)
                pij = 0.0
                if vx < 0.0:
                    pij = (-alpha * c0 * h * vx * inv_d) / (0.5 * (rho[i] + rho[j]))
                b = -(pr2[i] + pr2[j] + pij) * gw
                drt = (rho[i] - rho[j]) + k0 * 9.81 * x_ij[1]
                o = ti.Vector([b[0], b[1], v_ij.dot(gw), 2.0 * delta * h * c0 * drt * x_ij.dot(gw) * inv_d])
            for k in ti.static(range(4)):
                out[k][p] = o[k]

    @ti.func
    def lane_block(blk, pi: ti.template(), pj: ti.template(), out: ti.template()):
        x0, x1, v0, v1, ri, rj, pt = V(0.0), V(0.0), V(0.0), V(0.0), V(0.0), V(0.0), V(0.0)
        for l in ti.static(range(L)):
            i, j = pi[blk * L + l], pj[blk * L + l]
            d, w = x[i] - x[j], v[i] - v[j]
            x0[l], x1[l], v0[l], v1[l] = d[0], d[1], w[0], w[1]
            ri[l], rj[l], pt[l] = rho[i], rho[j], pr2[i] + pr2[j]
        r2 = x0 * x0 + x1 * x1
        r = ti.sqrt(r2)
        q = r * inv_h
        t = 2.0 - q
        f = ti.select(q < 1.0, -3.0 + 2.25 * q, ti.select(q < 2.0, -0.75 * t * t / q, 0.0))
        ok = r2 < cut2
        g0, g1 = ti.select(ok, (f * cgw) * x0, 0.0), ti.select(ok, (f * cgw) * x1, 0.0)
        inv_d = 1.0 / (r2 + 0.01 * h * h)
        vx = v0 * x0 + v1 * x1
        pij = ti.select(vx < 0.0, (-alpha * c0 * h * vx * inv_d) / (0.5 * (ri + rj)), 0.0)
        nb = -(pt + pij)
        drt = (ri - rj) + k0 * 9.81 * x1
        o = [nb * g0, nb * g1, v0 * g0 + v1 * g1,
             2.0 * delta * h * c0 * drt * (x0 * g0 + x1 * g1) * inv_d]
        for k in ti.static(range(4)):
            for l in ti.static(range(L)):
                out[k][blk * L + l] = o[k][l]

    nblk = mp // L
    # the same pairs and outputs in blocks of L (a dense of denses, the same 1-D index)
    bpi, bpj = ti.field(ti.i32), ti.field(ti.i32)
    bout = [ti.field(ti.f32) for _ in range(4)]
    for f in [bpi, bpj] + bout:
        ti.root.dense(ti.i, nblk).dense(ti.i, L).place(f)
    bpi.from_numpy(pad[:, 0].copy())
    bpj.from_numpy(pad[:, 1].copy())

    @ti.kernel
    def lanes_serial():
        ti.loop_config(serialize=True)
        for blk in range(nblk):
            lane_block(blk, pi, pj, out)

    @ti.kernel
    def lanes_parallel():
        for blk in range(nblk):
            lane_block(blk, pi, pj, out)

    @ti.kernel
    def lanes_chunked():
        for c in range(a.threads):  # the outer loop is the parallel one; each chunk is serial
            for blk in range(c * nblk // a.threads, (c + 1) * nblk // a.threads):
                lane_block(blk, pi, pj, out)

    @ti.kernel
    def blocked_lanes_parallel():
        for blk in range(nblk):
            lane_block(blk, bpi, bpj, bout)

    print(f"{n} particles, {m} pairs, {a.threads} thread(s), {L} lanes")
    for name, fn in (("scalar", scalar), ("lanes serial", lanes_serial),
                     ("lanes parallel", lanes_parallel), ("lanes chunked", lanes_chunked),
                     ("blocked lanes parallel", blocked_lanes_parallel)):
        fn()
        ts = []
        for _ in range(a.launches):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        print(f"{name}: {np.median(ts) * 1e3:.3f} ms (min {np.min(ts) * 1e3:.3f})")


if __name__ == "__main__":
    main()
