#!/usr/bin/env python3
"""Neighbour-list headroom: the list entries and fluid pairs of every rebuild over a dam break,
against the build that sized the lists (what ``LIST_MARGIN`` and ``PAIR_MARGIN`` in
taisph/neighbors.py must cover; on MPI ranks ``RANK_LIST_MARGIN`` / ``RANK_PAIR_MARGIN``).

    TAISPH_THREADS=1 python benchmarks/list_headroom.py DIM DX T_END
    TAISPH_THREADS=1 mpiexec -n 2 python benchmarks/list_headroom.py DIM DX T_END

Prints one JSON line: the rebuilds, the largest entries / pairs of any rebuild over the sizing
build's, the most rows and pairs that did not fit at a rebuild (``most_rows_spilled``,
``most_pairs_spilled``: rows past the lists are not counted in the entries, so a run that
spills understates the ratio), and the first build's entries and pairs per particle (f64; one
thread stores the pairs). Under mpiexec each rank's lists are followed apart (a rank's lists are sized again when
its slab's state is reallocated: each list object counts from its own first build), and the
line gives the largest ratio over the ranks, and each rank's reallocations for lists that
did not fit (``list_reallocations``) and its rows and pairs past the lists at the end.
"""
import json
import os
import sys

import taisph
from taisph import neighbors

counts = {}  # id of the VerletList -> {"entries": [...], "pairs": [...]}
kept = []
_build = neighbors.VerletList.build


def build(self, support):
    """The lists' own build, then what it holds: entries of the rows that fitted, and pairs."""
    out = _build(self, support)
    if id(self) not in counts:
        kept.append(self)  # (each list object kept alive: no later one gets its id)
    got = counts.setdefault(id(self), {"entries": [], "pairs": [], "n": self.n, "spills": 0,
                                       "pair_spills": 0})
    got["spills"] = max(got["spills"], self.spills)  # rows past the lists (cell search)
    c = self.count.to_numpy()[: self.n]
    got["entries"].append(int(c[c > 0].sum()))
    if self.pairs is not None:
        got["pairs"].append(int(self.own_base.to_numpy()[self.n]))
        got["pair_spills"] = max(got["pair_spills"], self.pair_spills)  # pairs past the slots
    return out


def ratios(lists):
    e = max(max(v["entries"]) / v["entries"][0] for v in lists if v["entries"][0] > 0)
    p = [max(v["pairs"]) / v["pairs"][0] for v in lists if v["pairs"] and v["pairs"][0] > 0]
    return e, (max(p) if p else None)


def main():
    dim, dx, t_end = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    neighbors.VerletList.build = build
    scene = taisph.scenes.dam_break(dim=dim, dx=dx)
    ranks = int(os.environ.get("PMI_SIZE", os.environ.get("OMPI_COMM_WORLD_SIZE", "1")))
    if ranks > 1:
        from taisph.parallel import DistributedSimulation

        sim = DistributedSimulation(scene, precision="f64")
        sim.run(t_end=t_end)
        mine = list(counts.values())
        every = sim.comm.gather(mine, root=0)
        infos = sim.comm.gather(sim.decomposition(), root=0)
        if not sim.is_root:
            return
        lists = [v for part in every for v in part]
        e, p = ratios(lists)
        print(json.dumps({"dim": dim, "dx": dx, "t": sim.t, "n": sim.n, "ranks": ranks,
                          "lists": len(lists), "rebuilds": max(len(v["entries"]) for v in lists),
                          "entries_max_over_first": e, "pairs_max_over_first": p,
                          "most_rows_spilled": max(v["spills"] for v in lists),
                          "most_pairs_spilled": max(v["pair_spills"] for v in lists),
                          "list_reallocations": [i["list_reallocations"] for i in infos],
                          "spills_at_end": [i["list_spills"] for i in infos]}))
        return
    sim = taisph.Simulation(scene, precision="f64")
    sim.run(t_end=t_end)
    (v,) = counts.values()
    e, p = ratios([v])
    print(json.dumps({
        "dim": dim, "dx": dx, "t": sim.t, "n": sim.n, "rebuilds": len(v["entries"]),
        "entries_max_over_first": e, "pairs_max_over_first": p,
        "most_rows_spilled": v["spills"], "most_pairs_spilled": v["pair_spills"],
        "entries_first_per_particle": v["entries"][0] / sim.n,
        "pairs_first_per_particle": v["pairs"][0] / sim.n if v["pairs"] else None}))


if __name__ == "__main__":
    main()
