"""Runs under ``mpiexec -n 2`` (subprocesses with a timeout): the 2-rank state equals the
1-rank state particle by particle through ``id``, for a dam break (walls, continuity +
delta-SPH), a doubly periodic flow across the cuts (mixed radii, laminar viscosity, energy), and
through the command line (``mpiexec -n 2 taisph run``); checkpoints written on 2 ranks restart
on 2 ranks, on 1 and in one process, and a one-process one on 2 ranks, bit for bit; damaged
sets are refused on every rank, naming the file."""
import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import taisph

pytest.importorskip("mpi4py", reason="the MPI tests need the 'mpi' extra: pip install 'taisph[mpi]'")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def mpiexec():
    local = Path(sys.executable).parent / "mpiexec"  # the mpich wheel's, beside this Python
    found = str(local) if local.exists() else shutil.which("mpiexec")
    if found is None:
        pytest.skip("no mpiexec found (pip install mpich)")
    return found


def run_mpi(args, timeout=240, ranks=2):
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               TAISPH_THREADS="1")
    out = subprocess.run([mpiexec(), "-n", str(ranks), *args], capture_output=True, text=True,
                         timeout=timeout, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out


@pytest.mark.parametrize("case,steps,capacity", [("dam_break", 300, 1.4), ("periodic", 150, 1.0),
                                                 ("shifting", 60, 1.4), ("own_term", 60, 1.4),
                                                 ("dam_break_av_walls_normal", 150, 1.4),
                                                 ("dam_break_tight_lists", 300, 1.4)])
def test_two_ranks_equal_one_rank(case, steps, capacity, tmp_path):
    res = tmp_path / "result.json"
    out = run_mpi([sys.executable, str(HERE / "mpi_check.py"), case, str(steps), str(res), "f64",
                   str(capacity)])
    r = json.loads(res.read_text())
    assert r["ranks"] == 2 and r["ids_equal"] and r["kinds_equal"]
    if case == "dam_break_tight_lists":  # (while rows spill, their sums run in another order:
        # round-off in the forces, so in dt)
        assert r["t_dist"] == pytest.approx(r["t_ref"], rel=1e-12)
    else:
        assert r["t_dist"] == r["t_ref"]  # the same adaptive steps
    for field, d in r["max_rel_diff"].items():
        assert d <= 1e-12, (field, d)  # round-off at most (in practice: bit for bit)
    infos = r["ranks_info"]
    if case == "dam_break_tight_lists":  # the first lists overflowed (rows searched through
        # the cells, pairs evaluated from both rows): each rank that spilled rebuilt its state at
        # the next re-decomposition, and its new lists (sized then) fit
        assert "do not fit the neighbour lists" in out.stderr  # they did overflow
        # sized again at start-up and while stepping (with the watchdog's backup in place)
        assert max(i["list_reallocations_at_start"] for i in infos) > 0
        assert max(i["list_reallocations"] - i["list_reallocations_at_start"] for i in infos) > 0
        assert all(i["list_spills"] == [0, 0] for i in infos), infos
    owned = [i["owned"] for i in infos]
    assert sum(owned) == r["n"] and min(owned) > 0.3 * r["n"]  # balanced, both ranks work
    assert all(i["ghosts"] > 0 and i["bytes_sent"] > 0 for i in infos)
    if case in ("shifting", "own_term", "dam_break_av_walls_normal", "dam_break_tight_lists"):
        # shifting; a pair term of one's own (demos/); Pi_ij across the walls only (eq. 69)
        return
    if case == "periodic":  # the flow crosses both cuts (one through the periodic wrap)
        assert r["max_displacement"] > 0.1
        assert min(i["migrated"] for i in infos) > 0 and min(i["rebuilds"] for i in infos) > 2
        # no slack at the start (capacity factor 1): a rank outgrew its state and rebuilt it
        assert max(i["reallocations"] for i in infos) > 0


@pytest.mark.parametrize("case", ["periodic", "dam_break_coarse"])
def test_checkpoint_restarts_on_other_rank_counts(case, tmp_path):
    """2 ranks run 50 steps, checkpoint (a file per rank + an index), 50 more: the set
    restarted on 2 ranks, on 1 rank and in one process (Simulation), and a one-process
    checkpoint restarted on 2 ranks, give that state after 50 steps, bit for bit by id."""
    res = tmp_path / "result.json"
    run_mpi([sys.executable, str(HERE / "mpi_check.py"), "restart", case, "50", str(tmp_path),
             str(res)])
    r = json.loads(res.read_text())
    assert r["ranks"] == 2
    for key in ("restarted_equals_checkpointed", "n_to_n", "n_to_1_distributed",
                "n_to_1_simulation", "one_process_equals_n_ranks", "1_to_n"):
        assert r[key] and all(d == 0.0 for d in r[key].values()), (key, r[key])
    assert r["t_n_to_n"] == r["t_full"] and r["t_n_to_1"] == [r["t_full"]] * 2
    assert r["t_1_to_n"] == r["t_full"]
    assert sorted(r["files"]) == sorted(["set.npz", r["part1"], r["part1"].replace("rank0001",
                                                                                   "rank0000")])
    if case == "periodic":  # the continuation crossed the cuts: particles changed owner
        assert sum(i["migrated"] for i in r["after_restart"]) > 0
    needles = {"missing": "is missing", "truncated": "truncated or damaged",
               "foreign": "is not the file this index was written with"}
    for what, msgs in r["errors"].items():
        # both ranks and the one-process reader refuse, naming the index and rank 1's file
        assert len(msgs) == 3 and msgs[0] == msgs[1], msgs
        for m in msgs:
            assert m and needles[what] in m, (what, m)
            assert str(tmp_path / what / "set.npz") in m and str(tmp_path / what / r["part1"]) in m


def test_mpiexec_taisph_run_writes_one_set_of_snapshots(tmp_path):
    """taisph run --procs 2 (mpiexec -n 2 taisph run, started by the command; with
    --checkpoint-every and --vtk) writes the one-process files; its checkpoint resumes on 2
    ranks (taisph resume --procs 2) and in one process, bit for bit."""
    one, two = tmp_path / "one", tmp_path / "two"
    common = ["run", "dam_break", "--set", "dx=0.1", "--t-end", "0.04", "--every", "0.02",
              "--checkpoint-every", "0.03", "--quiet", "--precision", "f64"]
    if importlib.util.find_spec("pyvista") is not None:
        common.append("--vtk")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for k in [k for k in env if k.startswith(("PMI", "OMPI"))]:
        del env[k]
    subprocess.run([sys.executable, "-m", "taisph.cli", *common, "--out", str(one), "--procs",
                    "1"], check=True, timeout=180, env=env, capture_output=True)
    # the user's way to ranks: the command starts mpiexec -n 2 itself
    mpiexec()  # skips where there is none
    ran = subprocess.run([sys.executable, "-m", "taisph", *common, "--out", str(two), "--procs",
                          "2"], timeout=240, env=env, capture_output=True, text=True)
    assert ran.returncode == 0, ran.stderr[-3000:]
    assert "running on" not in ran.stderr  # --quiet: no line about the ranks either
    s1 = sorted((one / "snapshots").glob("*.npz"))
    s2 = sorted((two / "snapshots").glob("*.npz"))
    assert [p.name for p in s1] == [p.name for p in s2] and len(s2) == 3
    for a, b in zip(s1, s2):
        za, zb = np.load(a), np.load(b)
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:
            assert za[k].dtype == zb[k].dtype and za[k].shape == zb[k].shape, k
            np.testing.assert_allclose(zb[k], za[k], rtol=0, atol=1e-12 * max(1, np.abs(za[k]).max()))
    info = json.loads((two / "run.json").read_text())
    assert info["ranks"] == 2 and len(info["decomposition"]) == 2
    assert info["configuration"]["processes"] == 2 and info["configuration"]["chosen"] == "--procs 2"
    assert (two / "final.png").exists()
    if "--vtk" in common:
        from taisph.io.vtk import read_vtp

        for k in range(3):
            va, vb = (read_vtp(d / "vtk" / f"{k:06d}.vtp") for d in (one, two))
            assert sorted(va) == sorted(vb)
            for name in ("x", "v", "a", "rho", "p", "id", "kind"):
                assert np.array_equal(va[name], vb[name]), (k, name)
    # the checkpoint at t = 0.03: an index and one file per rank
    parts = sorted(p.name for p in two.glob("checkpoint.*.rank*.npz"))
    assert len(parts) == 2 and parts[0].endswith(".rank0000.npz"), parts
    for ranks, out in ((2, tmp_path / "resumed2"), (1, tmp_path / "resumed1")):
        argv = [sys.executable, "-m", "taisph.cli", "resume", str(two / "checkpoint.npz"),
                "--out", str(out), "--quiet"]
        if ranks > 1:
            out2 = subprocess.run(argv + ["--procs", "2"], timeout=240, env=env,
                                  capture_output=True, text=True)
            assert out2.returncode == 0, out2.stderr[-3000:]
        else:
            subprocess.run(argv + ["--procs", "1"], check=True, timeout=180, env=env,
                           capture_output=True)
        za, zb = np.load(one / "snapshots" / "000002.npz"), np.load(out / "snapshots" / "000002.npz")
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:
            assert np.array_equal(za[k], zb[k]), (ranks, k)
        info = json.loads((out / "run.json").read_text())
        assert info["resumed_at"]["ranks"] == 2 and info["t"] == 0.04
        assert info["configuration"]["processes"] == ranks


def test_mpiexec_refuses_more_ranks_than_the_ghost_layer_allows(tmp_path):
    # a tank 0.1 wide at dx = 0.02: the domain is 0.26 long along x and the ghost layer 0.10,
    # so 2 ranks fit and 3 do not; refused before Taichi starts, one line, from rank 0 only
    env = dict(os.environ, PYTHONPATH=str(ROOT), TAISPH_THREADS="1")
    out = subprocess.run([mpiexec(), "-n", "3", sys.executable, "-m", "taisph.cli", "run",
                          "hydrostatic_tank", "--set", "width=0.1", "--set", "depth=0.1",
                          "--set", "dx=0.02", "--set", "gradient_correction=false",
                          "--out", str(tmp_path / "x"), "--quiet"],
                         capture_output=True, text=True, timeout=120, env=env, cwd=ROOT)
    assert out.returncode == 2, out.stdout + out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.startswith("taisph:")]
    assert len(lines) == 1 and "cannot each hold the ghost layer" in lines[0], out.stderr
    # what taisph run --procs auto may start (rank_limit, without MPI) is what the ranks accept
    from taisph.parallel.driver import rank_limit

    assert rank_limit(taisph.scenes.hydrostatic_tank(width=0.1, depth=0.1, dx=0.02,
                                                     gradient_correction=False)) == 2
    assert rank_limit(taisph.scenes.dam_break(dx=0.1)) >= 2  # the scene the tests above run on 2


def test_watchdog_on_two_ranks_equals_one_process(tmp_path):
    """The one step schedule gives MPI runs the watchdog: a run that blows up stops at the same
    step, names the same particle and dominant term after rolling back to the same last good
    state, and writes that state as a checkpoint, on 2 ranks as in one process."""
    res = tmp_path / "diverge.json"
    run_mpi([sys.executable, str(HERE / "mpi_check.py"), "diverge", str(res), str(tmp_path)])
    r = json.loads(res.read_text())
    dist, one = r["dist"], r["one"]
    assert one is not None and one["dominant"] == "pair_damping"
    for key in ("kind", "step", "particle", "good_step", "good_t", "largest_acceleration",
                "at_good_state", "dominant", "neighbours", "t_after", "step_after"):
        assert dist[key] == one[key], key
    assert Path(dist["checkpoint"]).exists()


def _cli(argv, timeout=240):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for k in [k for k in env if k.startswith(("PMI", "OMPI"))]:
        del env[k]
    return subprocess.run([sys.executable, "-m", "taisph", *argv], timeout=timeout, env=env,
                          capture_output=True, text=True)


def test_mpiexec_taisph_run_that_diverges_writes_last_good_and_diagnosis(tmp_path):
    """A run that blows up (a fixed dt above the stable limit, the pre-flight check skipped) on
    2 ranks writes what one process writes: DIR/diagnosis.json with the same step, particle and
    dominant term, and DIR/last_good.npz (an index and a part per rank) holding the state one
    process rolled back to, bit for bit; one line says it diverged, exit status 1. A checkpoint
    of such a run, resumed on 2 ranks, diverges at the same step and writes the same files."""
    mpiexec()
    common = ["run", "dam_break", "--set", "dx=0.1", "--set", "dt=0.0036", "--t-end", "0.5",
              "--quiet", "--precision", "f64", "--no-preflight"]
    runs = {}
    for name, extra in (("1", ["--procs", "1"]), ("2", ["--procs", "2"]),
                        ("2c", ["--procs", "2", "--checkpoint-every", "0.01"])):
        out = tmp_path / f"p{name}"
        ran = _cli(common + ["--out", str(out)] + extra)
        assert ran.returncode == 1, ran.stderr[-3000:]
        lines = [ln for ln in ran.stderr.splitlines() if ln.startswith("taisph:")]
        assert len(lines) == 1 and "diverged" in lines[0], ran.stderr[-3000:]
        runs[name] = (out, json.loads((out / "diagnosis.json").read_text()))
        assert json.loads((out / "run.json").read_text())["status"].startswith("diverged")
    (one, d1), (two, d2) = runs["1"], runs["2"]
    for key in ("kind", "step", "particle", "good_step", "good_t"):
        assert d2[key] == d1[key], key
    assert d2["terms"]["dominant"] == d1["terms"]["dominant"]
    assert len(list(two.glob("last_good.*.rank*.npz"))) == 2
    assert (two / "last_good.diagnosis.json").exists()
    a = taisph.Simulation.from_checkpoint(one / "last_good.npz")
    b = taisph.Simulation.from_checkpoint(two / "last_good.npz")
    assert a.step_count == b.step_count == d1["good_step"]
    sa, sb = a.snapshot(), b.snapshot()
    for k in ("x", "v", "rho", "p", "id"):
        assert np.array_equal(sa[k], sb[k]), k
    # the checkpoints (every 0.01) cut a step short: this run fails at step 8, not 7
    ckpt, dc = runs["2c"]
    again = tmp_path / "resumed"
    ran = _cli(["resume", str(ckpt / "checkpoint.npz"), "--out", str(again), "--quiet",
                "--procs", "2"])
    assert ran.returncode == 1 and "diverged" in ran.stderr, ran.stderr[-3000:]
    d3 = json.loads((again / "diagnosis.json").read_text())
    for key in ("kind", "step", "particle", "good_step", "good_t"):
        assert d3[key] == dc[key], key
    c = taisph.Simulation.from_checkpoint(again / "last_good.npz")
    e = taisph.Simulation.from_checkpoint(ckpt / "last_good.npz")
    assert np.array_equal(c.snapshot()["x"], e.snapshot()["x"])


def test_a_failed_snapshot_write_on_rank_0_stops_every_rank(tmp_path):
    """Rank 0 cannot write a snapshot (the disk full): the other rank stops at the same step
    instead of waiting for it in the next collective; one line names the file, exit status 2."""
    out = tmp_path / "full"
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{HERE}", TAISPH_THREADS="1")
    ran = subprocess.run([mpiexec(), "-n", "2", sys.executable, str(HERE / "mpi_check.py"),
                          "write_fails", str(out)], capture_output=True, text=True, timeout=150,
                         env=env, cwd=ROOT)
    assert ran.returncode == 2, ran.stdout[-2000:] + ran.stderr[-2000:]
    lines = [ln for ln in ran.stderr.splitlines() if ln.startswith("taisph:")]
    assert len(lines) == 1 and "cannot be written" in lines[0] and "000002.npz" in lines[0], \
        ran.stderr[-2000:]
    assert sorted(p.name for p in (out / "snapshots").glob("*.npz")) == ["000000.npz", "000001.npz"]
