"""Run under ``mpiexec -n N``: a scene on N ranks against the same scene in one process.

    mpiexec -n 2 python tests/mpi_check.py CASE STEPS OUT.json [PRECISION [CAPACITY_FACTOR]]
    mpiexec -n 2 python tests/mpi_check.py restart CASE STEPS DIR OUT.json

Rank 0 gathers the distributed snapshot, runs the one-process Simulation of the same scene for
the same steps and writes the largest differences per field (matched through ``id``) with the
decomposition counters to OUT.json. Used by tests/test_mpi_run.py; not collected by pytest.
"""
import json
import sys
import time

import numpy as np

import taisph
from taisph import neighbors
from taisph.parallel import DistributedSimulation

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent.parent / "demos"))


def make_terms(name):
    """Pair terms of one's own for a case (the demo's pair damping: a user-defined term runs
    on the ranks as in one process)."""
    if name == "own_term":
        from own_pair_term import PairDamping

        return (PairDamping(gamma=0.05),)
    return ()


def make_case(name):
    if name == "dam_break":
        return taisph.scenes.dam_break(dx=0.05)
    if name == "own_term":
        return taisph.scenes.dam_break(dx=0.05)
    if name == "shifting":  # particle shifting across the cuts (periodic both ways)
        return taisph.scenes.taylor_green(n=24)
    if name == "dam_break_tight_lists":  # lists that overflow at first (see main)
        return taisph.scenes.dam_break(dx=0.05)
    if name == "dam_break_coarse":
        return taisph.scenes.dam_break(dx=0.1)
    if name == "dam_break_av_walls_normal":  # Pi_ij across the wall only, eq. (69)
        return taisph.scenes.dam_break(dx=0.05).replace(av_walls="normal")
    if name == "dam_break_summation":
        return taisph.scenes.dam_break(dx=0.06, density="summation")
    if name == "periodic":  # periodic along the cut axis, mixed radii, laminar viscosity, energy
        s = taisph.Scene(dim=2, domain=((0.0, 0.0), (2.0, 0.5)), periodic=(True, True), rho0=1.0,
                         c0=10.0, eos="tait", density="continuity", energy=True, nu=0.01,
                         av_alpha=0.5)
        s.add_block((0.0, 0.0), (1.0, 0.5), 1 / 40, block="fine")
        s.add_block((1.0, 0.0), (2.0, 0.5), 1 / 20, block="coarse")
        rng = np.random.default_rng(1)
        for part in s._parts:
            part["v"] = np.column_stack([1.5 + 0.3 * rng.standard_normal(len(part["x"])),
                                         0.3 * rng.standard_normal(len(part["x"]))])
        return s
    if name == "radvary":
        s = taisph.Scene(dim=2, domain=((0.0, 0.0), (2.0, 0.5)), periodic=(True, True), rho0=1.0,
                         c0=10.0, eos="ideal_gas", gamma=1.4, energy=True, radvary=True,
                         density="summation", av_alpha=1.0, av_beta=2.0)
        s.add_block((0.0, 0.0), (2.0, 0.5), 1 / 40)
        for part in s._parts:
            r2 = np.sum((part["x"] - (0.6, 0.25)) ** 2, axis=1)
            part["e"] = 1.0 + 9.0 * np.exp(-r2 / 0.01)
        return s
    raise SystemExit(f"unknown case {name}")


def tighten_first_lists():
    """The lists of a rank's first two local states hold half of what they count (as on a slab
    of walls that the water fills later; the second one, made at start-up, without the share's
    minimum), the next ones have the usual margins: the ranks must size them again
    (DistributedSimulation._lists_outgrown), once while stepping."""
    allocate = DistributedSimulation._allocate
    margins = neighbors.RANK_LIST_MARGIN, neighbors.RANK_PAIR_MARGIN

    def first_tight(self, *args, **kw):
        tight = self.local is None or self.reallocations == 0
        if tight:
            neighbors.RANK_LIST_MARGIN = neighbors.RANK_PAIR_MARGIN = 0.5
        try:
            allocate(self, *args, **kw)
        finally:
            neighbors.RANK_LIST_MARGIN, neighbors.RANK_PAIR_MARGIN = margins
        if tight:
            self.local.neighbors.least_entries = self.local.neighbors.least_pairs = 0

    DistributedSimulation._allocate = first_tight


FIELDS = ("x", "v", "a", "rho", "p", "rad", "m", "e")


def max_diff(snap, ref):
    """The largest absolute difference per field, particles matched through id."""
    assert np.array_equal(snap["id"], ref["id"]) and np.array_equal(snap["kind"], ref["kind"])
    return {k: float(np.abs(np.asarray(snap[k], float) - np.asarray(ref[k], float)).max())
            for k in FIELDS if k in ref}


def restart(case, steps, outdir, out):
    """Checkpoints across rank counts: N ranks run STEPS, checkpoint, run STEPS more; the set
    restarted on 2 ranks, on 1 rank (DistributedSimulation on COMM_SELF) and in one process
    (Simulation) runs STEPS; a one-process checkpoint restarts on the 2 ranks. Every result is
    compared particle by particle with the uninterrupted run. Then the damaged sets."""
    import shutil
    from pathlib import Path

    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    root = comm.Get_rank() == 0
    outdir = Path(outdir)
    scene = make_case(case)
    t0 = time.perf_counter()
    a = DistributedSimulation(scene)
    a.run(steps=steps)
    at_ckpt = a.snapshot()
    index = a.checkpoint(outdir / "set.npz")
    a.run(steps=steps)
    full = a.snapshot()
    res = {"case": case, "steps": steps, "ranks": a.size, "t_full": a.t}
    b = DistributedSimulation.from_checkpoint(index)
    restarted = b.snapshot()
    b_info = b.decomposition()
    b.run(steps=steps)
    on_n = b.snapshot()
    after = comm.gather(b.decomposition(), root=0)
    comm.barrier()
    if root:
        res["restarted_equals_checkpointed"] = max_diff(restarted, at_ckpt)
        res["n_to_n"] = max_diff(on_n, full)
        res["t_n_to_n"] = b.t
        res["restart_decomposition"] = b_info
        res["after_restart"] = after
        res["files"] = sorted(p.name for p in outdir.iterdir())
    comm.barrier()  # (the files listed before one.npz is written)
    # the uninterrupted one-process run (its checkpoint restarts on N ranks below) runs on the
    # last rank while rank 0 restarts the set on one rank: the two Simulations compile side by
    # side instead of one after the other
    worker = comm.Get_size() - 1
    if comm.Get_rank() == worker:
        e = taisph.Simulation(scene)
        e.run(steps=steps)
        e.checkpoint(outdir / "one.npz")
        e.run(steps=steps)
        one_full = e.snapshot()
        if not root:
            comm.send(one_full, dest=0, tag=7)
    if root:
        c = DistributedSimulation.from_checkpoint(index, comm=MPI.COMM_SELF)
        c.run(steps=steps)
        res["n_to_1_distributed"] = max_diff(c.snapshot(), full)
        d = taisph.Simulation.from_checkpoint(index)
        d.run(steps=steps)
        res["n_to_1_simulation"] = max_diff(d.snapshot(), full)
        res["t_n_to_1"] = [c.t, d.t]
        if worker != 0:
            one_full = comm.recv(source=worker, tag=7)
        res["one_process_equals_n_ranks"] = max_diff(one_full, full)
    comm.barrier()
    f = DistributedSimulation.from_checkpoint(outdir / "one.npz")
    f.run(steps=steps)
    one_to_n = f.snapshot()
    if root:
        res["1_to_n"] = max_diff(one_to_n, full)
        res["t_1_to_n"] = f.t
    # damaged sets: every rank must raise the same TaisphError (no rank left in a collective)
    meta = taisph.io.checkpoint.read_checkpoint(index)[0]
    part1 = meta["parts"][1]["file"]
    errors = {}
    for what in ("missing", "truncated", "foreign"):
        d = outdir / what
        if root:
            d.mkdir()
            for p in outdir.glob("set*.npz"):
                shutil.copy(p, d / p.name)
            if what == "missing":
                (d / part1).unlink()
            elif what == "truncated":
                data = (d / part1).read_bytes()
                (d / part1).write_bytes(data[:len(data) // 2])
        if what == "foreign":  # rank 1's file of another checkpoint of the same run
            other = a.checkpoint(outdir / "other" / "set.npz")
            if root:
                ometa = taisph.io.checkpoint.read_checkpoint(other)[0]
                shutil.copy(other.parent / ometa["parts"][1]["file"], d / part1)
        comm.barrier()
        try:
            DistributedSimulation.from_checkpoint(d / "set.npz")
            msg = None
        except taisph.TaisphError as exc:
            msg = str(exc)
        errors[what] = comm.gather(msg, root=0)
        if root:  # the one-process reader refuses it alike
            try:
                taisph.Simulation.from_checkpoint(d / "set.npz")
                errors[what].append(None)
            except taisph.TaisphError as exc:
                errors[what].append(str(exc))
    res["errors"] = errors
    res["part1"] = part1
    res["seconds"] = time.perf_counter() - t0
    if root:
        with open(out, "w") as fh:
            json.dump(res, fh, indent=1)
        print(json.dumps({k: res[k] for k in res
                          if k not in ("errors", "restart_decomposition", "after_restart")}))


def diverge(out, save_to):
    """A run that blows up (a pair damping of the wrong sign): on N ranks the watchdog stops it with the
    diagnosis of the one-process run, rolls back and writes the last good state."""
    from own_pair_term import PairDamping

    from mpi4py import MPI

    rank = MPI.COMM_WORLD.rank
    scene = taisph.scenes.dam_break(dx=0.1)
    terms = (PairDamping(gamma=-1e3),)  # anti-damping: energy grows
    diags = []
    for make in ("dist", "one") if rank == 0 else ("dist",):
        wd = taisph.Watchdog(save_to=f"{save_to}/{make}_last_good.npz")
        if make == "dist":
            sim = DistributedSimulation(scene, precision="f64", terms=terms, watchdog=wd)
        else:
            sim = taisph.Simulation(scene, precision="f64", terms=terms, watchdog=wd)
        try:
            sim.run(steps=400)
            diags.append(None)
        except taisph.SimulationDiverged as exc:
            d = exc.diagnosis
            diags.append({k: d.get(k) for k in ("kind", "step", "particle", "good_step", "good_t",
                                                  "largest_acceleration", "at_good_state")}
                         | {"dominant": d["terms"]["dominant"],
                            "neighbours": d["terms"]["neighbours"],
                            "checkpoint": d.get("checkpoint"), "t_after": sim.t,
                            "step_after": sim.step_count})
    if rank == 0:
        with open(out, "w") as fh:
            json.dump({"dist": diags[0], "one": diags[1]}, fh, indent=1)


def write_fails(out):
    """``taisph run`` on N ranks whose rank 0 cannot write its third snapshot (the disk full):
    every rank stops at that step, rank 0 says why in one line, the exit status is 2."""
    import errno

    from mpi4py import MPI

    from taisph.cli import main as cli_main
    from taisph.io import snapshots

    if MPI.COMM_WORLD.rank == 0:
        real, calls = snapshots.np.savez, [0]

        def savez(fh, **arrays):
            calls[0] += 1
            if calls[0] == 3:
                raise OSError(errno.ENOSPC, "No space left on device")
            return real(fh, **arrays)

        snapshots.np.savez = savez
    return cli_main(["run", "dam_break", "--set", "dx=0.1", "--t-end", "0.05", "--every", "0.01",
                     "--out", out, "--quiet"])


def main():
    if sys.argv[1] == "write_fails":
        return write_fails(sys.argv[2])
    if sys.argv[1] == "diverge":
        return diverge(sys.argv[2], sys.argv[3])
    if sys.argv[1] == "restart":
        return restart(sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5])
    case, steps, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    precision = sys.argv[4] if len(sys.argv) > 4 else "f64"
    scene = make_case(case)
    t0 = time.perf_counter()
    capacity = float(sys.argv[5]) if len(sys.argv) > 5 else 1.4
    if case == "dam_break_tight_lists":
        tighten_first_lists()
    dist = DistributedSimulation(scene, precision=precision, capacity_factor=capacity,
                                 terms=make_terms(case))
    cuts0 = dist.slabs.cuts.tolist()
    reallocations0 = dist.list_reallocations  # (at start-up)
    dist.run(steps=steps)
    dist_seconds = time.perf_counter() - t0
    snap = dist.snapshot()
    info = dict(dist.decomposition(), list_reallocations_at_start=reallocations0)
    infos = dist.comm.gather(info, root=0)
    if not dist.is_root:
        return
    sim = taisph.Simulation(scene, precision=precision, terms=make_terms(case))
    sim.run(steps=steps)
    ref = sim.snapshot()
    diff = {}
    for k in ("x", "v", "a", "rho", "p", "rad", "m", "e"):
        if k in ref:
            scale = max(1.0, float(np.abs(ref[k]).max()))
            diff[k] = float(np.abs(np.asarray(snap[k], float) - np.asarray(ref[k], float)).max()) / scale
    moved = float(np.abs(ref["x"] - scene.arrays()["x"]).max())
    result = {"case": case, "steps": steps, "precision": precision, "ranks": dist.size,
              "n": int(sim.n), "ids_equal": bool(np.array_equal(snap["id"], ref["id"])),
              "kinds_equal": bool(np.array_equal(snap["kind"], ref["kind"])),
              "t_dist": dist.t, "t_ref": sim.t, "max_rel_diff": diff,
              "max_displacement": moved, "cuts_initial": cuts0, "ranks_info": infos,
              "dist_seconds": dist_seconds}
    with open(out, "w") as fh:
        json.dump(result, fh, indent=1)
    print(json.dumps({k: result[k] for k in ("case", "n", "t_dist", "t_ref", "max_rel_diff")}))


if __name__ == "__main__":
    sys.exit(main())
