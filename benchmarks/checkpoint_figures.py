"""Figures of issue 6: memory over a long run, checkpoint size and time, watchdog overhead.

    PYTHONPATH=. python benchmarks/checkpoint_figures.py [--steps 10000] [--out /tmp/ckfig]

Memory: the 2-D dam break (dx = 0.05, 1418 particles, f64) for ``--steps`` steps, a snapshot
every 50 steps and a checkpoint every 500; RSS (/proc/self/statm) after each 50 steps.
Checkpoints: the ``taisph bench`` 2-D case (dx = 0.01) in f64 and f32: file size, write time
(median of 5), read + verify time, ``Simulation.from_checkpoint`` time (includes compiling).
Watchdog: steps per second of the dx = 0.02 dam break with the watchdog on and off.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

import taisph
from taisph.io.checkpoint import read_checkpoint
from taisph.io.snapshots import write_snapshot


def rss_mib():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * 4096 / 2 ** 20


def memory(steps, out):
    sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.05))
    rows = []
    for k in range(steps // 50):
        sim.run(steps=50)
        write_snapshot(out, k % 3, sim.snapshot())
        if k % 10 == 9:
            sim.checkpoint(out / "c.npz")
        rows.append((sim.step_count, rss_mib()))
    s = np.array(rows)
    warm = s[s[:, 0] >= min(1000, steps // 2)]
    slope = np.polyfit(warm[:, 0], warm[:, 1], 1)[0] * 1000 if len(warm) > 2 else float("nan")
    return {"particles": sim.n, "steps": sim.step_count, "snapshots": steps // 50,
            "checkpoints": steps // 500, "rss_mib_at_1000_steps": float(warm[0, 1]),
            "rss_mib_end": float(s[-1, 1]), "rss_mib_max": float(s[:, 1].max()),
            "rss_growth_mib_per_1000_steps_fit": float(slope)}


def checkpoint_cost(precision, out):
    sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.01), precision=precision)
    sim.run(steps=5)
    path = out / f"bench_{precision}.npz"
    times = []
    for _ in range(5):
        t = time.perf_counter()
        sim.checkpoint(path)
        times.append(time.perf_counter() - t)
    t = time.perf_counter()
    read_checkpoint(path)
    read_s = time.perf_counter() - t
    t = time.perf_counter()
    taisph.Simulation.from_checkpoint(path)
    resume_s = time.perf_counter() - t
    size = path.stat().st_size
    return {"precision": precision, "particles": sim.n, "fields": sim.fields, "bytes": size,
            "bytes_per_particle": size / sim.n, "state_bytes_per_particle": sim.state.bytes_per_particle(),
            "write_seconds_median": float(np.median(times)), "read_verify_seconds": read_s,
            "from_checkpoint_seconds": resume_s}


def watchdog_overhead(steps=300):
    out = {}
    for on in (True, False):
        sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.02), watchdog=on)
        sim.run(steps=20)
        t = time.perf_counter()
        sim.run(steps=steps)
        out["on" if on else "off"] = steps / (time.perf_counter() - t)
    out["overhead"] = out["off"] / out["on"] - 1.0
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--out", default="/tmp/taisph_ckfig")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = {"memory": memory(args.steps, out)}
    print(json.dumps(res["memory"], indent=1), flush=True)
    res["checkpoint"] = [checkpoint_cost(p, out) for p in ("f64", "f32")]
    print(json.dumps(res["checkpoint"], indent=1), flush=True)
    res["watchdog_steps_per_second"] = watchdog_overhead()
    print(json.dumps(res["watchdog_steps_per_second"], indent=1))
    (out / "figures.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
