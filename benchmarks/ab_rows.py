#!/usr/bin/env python3
"""The taisph rows of ``benchmarks/peers/run_peers.py`` for two or more checkouts, interleaved in
one sitting (the before/after table of a change that must not cost speed):

    python benchmarks/ab_rows.py TREE_BEFORE TREE_AFTER [--dim 2] [--steps 500] [--repeat 3]
        [--only "f32 1 thread" ...] [--abba]    (--only may be given more than once)

Each TREE is a directory holding ``taisph`` and ``benchmarks/peers/run_peers.py`` (a ``git
worktree`` of a commit); each row (f32/f64 on 1 thread, on all cores as Taichi threads, on
``--ranks`` MPI ranks) runs as in run_peers, in a fresh process, the trees taking turns within
each repeat. Prints the median rate (M particle-steps/s) per tree and row and the ratio of each
tree to the first, and the median of the per-repeat ratios (the pairs of runs minutes apart on a
shared machine). ``--abba``: each repeat runs the trees forwards, then backwards (A B B A),
against a drift of the machine's speed within a repeat.
"""
import argparse
import importlib.util
import json
import os
import statistics
import sys
from pathlib import Path


def load(tree: Path):
    spec = importlib.util.spec_from_file_location(f"run_peers_{abs(hash(str(tree)))}",
                                                  tree / "benchmarks" / "peers" / "run_peers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.ROOT = tree
    return mod


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+", type=Path)
    ap.add_argument("--dim", type=int, default=2, choices=[2, 3])
    ap.add_argument("--steps", type=int, default=None, help="default 500 (2-D), 40 (3-D)")
    ap.add_argument("--dx", type=float, default=None, help="default 0.01 (2-D), 1/37 (3-D)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ranks", type=int, default=os.cpu_count())
    ap.add_argument("--out", type=Path, default=None, help="JSON of every measurement")
    ap.add_argument("--only", nargs="+", action="extend", default=None, help="rows whose name holds one of these")
    ap.add_argument("--abba", action="store_true", help="each repeat forwards then backwards")
    a = ap.parse_args(argv)
    steps = a.steps or (500 if a.dim == 2 else 40)
    dx = a.dx or (0.01 if a.dim == 2 else 1 / 37)
    mods = [load(t.resolve()) for t in a.trees]
    rows = [("f32 1 thread", "f32", 1, 1), ("f64 1 thread", "f64", 1, 1),
            (f"f32 {a.ranks} ranks", "f32", a.ranks, None), (f"f64 {a.ranks} ranks", "f64", a.ranks, None),
            (f"f32 {os.cpu_count()} threads", "f32", 1, None), (f"f64 {os.cpu_count()} threads", "f64", 1, None)]
    if a.only:
        rows = [r for r in rows if any(o in r[0] for o in a.only)]
    got = {(str(t), r[0]): [] for t in a.trees for r in rows}
    order = list(zip(a.trees, mods))
    if a.abba:
        order = order + order[::-1]
    for rep in range(a.repeat):
        for name, prec, ranks, threads in rows:
            for tree, mod in order:
                res = mod.run_taisph(dx, steps, prec, a.dim, ranks=ranks, threads=threads)
                got[(str(tree), name)].append(res["rate"] / 1e6)
                print(f"repeat {rep + 1} {tree}: taisph {name}: {res['rate'] / 1e6:.3f} M "
                      f"(peak RSS {res['peak_rss_mib']:.0f} MiB)", flush=True)
    print(f"\nmedians of {a.repeat} interleaved repeats, {a.dim}-D dam break dx={dx:.4g}, {steps} steps")
    print("| row | " + " | ".join(str(t) for t in a.trees) + " | ratio | paired ratio |")
    print("|---|" + "---|" * (len(a.trees) + 2))
    for name, *_ in rows:
        runs = [got[(str(t), name)] for t in a.trees]
        med = [statistics.median(r) for r in runs]
        ratio = " / ".join(f"{m / med[0]:.3f}" for m in med[1:])
        paired = " / ".join(f"{statistics.median([y / x for x, y in zip(runs[0], r)]):.3f}"
                            for r in runs[1:])
        print(f"| {name} | " + " | ".join(f"{m:.2f}" for m in med) + f" | {ratio} | {paired} |")
    if a.out:
        a.out.write_text(json.dumps({f"{t}|{n}": v for (t, n), v in got.items()}, indent=1))


if __name__ == "__main__":
    sys.exit(main())
