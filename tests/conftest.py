import numpy as np
import pytest

import taisph


@pytest.fixture(autouse=True)
def _no_ranks_in_process(monkeypatch):
    """``taisph run --procs`` replaces its process by mpiexec (taisph.launch.relaunch): inside
    pytest that would end the test session, so a test that calls the command in-process on a
    scene large enough for ranks fails here instead (give it ``--procs 1``, or run the command
    as a subprocess, as tests/test_mpi_run.py does)."""
    from taisph import launch

    def refuse(config, command, argv):
        raise AssertionError(f"taisph {command} would start {config.processes} MPI ranks in the "
                             f"test process ({config.why}): pass --procs 1")

    monkeypatch.setattr(launch, "relaunch", refuse)


@pytest.fixture(params=["f32", "f64"])
def precision(request):
    return request.param


def tol(precision, f64, f32):
    return f64 if precision == "f64" else f32


def periodic_box(dim, n_side, *, rad_ratio=None, jitter=0.0, seed=0, **kw):
    """A periodic box [0, 1]^dim of n_side^dim lattice particles; with rad_ratio, half of
    the box (x > 0.5) has particles rad_ratio times larger (coarser lattice)."""
    rng = np.random.default_rng(seed)
    params = dict(dim=dim, domain=((0.0,) * dim, (1.0,) * dim), periodic=(True,) * dim,
                  rho0=1.0, c0=10.0, av_alpha=0.0)
    params.update(kw)
    s = taisph.Scene(**params)
    dx = 1.0 / n_side
    if rad_ratio is None:
        s.add_block((0.0,) * dim, (1.0,) * dim, dx)
    else:
        hi = (0.5,) + (1.0,) * (dim - 1)
        s.add_block((0.0,) * dim, hi, dx, block="fine")
        s.add_block((0.5,) + (0.0,) * (dim - 1), (1.0,) * dim, dx * rad_ratio, block="coarse")
    if jitter:
        for part in s._parts:
            part["x"] += rng.uniform(-jitter, jitter, part["x"].shape) * dx
            part["x"] %= 1.0
    return s


def refused_in_one_line(argv, capsys) -> str:
    """Run the taisph command on ``argv``; it must exit 2 (argparse's own exit included) with
    exactly one line on stderr, which is returned."""
    from taisph.cli import main

    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own checks
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def assert_rows_lanes_fused_agree(make, monkeypatch, steps=30) -> dict:
    """``make()``'s scene run with each pair evaluated from both sides row by row (lanes 0),
    then once, row by row and in lanes of 3 and 4, with the fused step and (lanes 4) with the
    separate kernels: every snapshot array equal bit for bit. Returns the first run's snapshot."""
    monkeypatch.setenv("TAISPH_LANES", "0")
    sim = taisph.Simulation(make(), precision="f64", half_pairs=False)
    sim.run(steps=steps)
    both = sim.snapshot()
    sim.close()
    for lanes, fuse in ((0, True), (3, True), (4, True), (4, False)):
        monkeypatch.setenv("TAISPH_LANES", str(lanes))
        sim = taisph.Simulation(make(), precision="f64", half_pairs=True)
        assert sim.solver.lanes == lanes
        sim._fuse = fuse
        sim.run(steps=steps)
        once = sim.snapshot()
        for k in once:
            if isinstance(once[k], np.ndarray):
                np.testing.assert_array_equal(once[k], both[k],
                                              err_msg=f"lanes {lanes} fuse {fuse}: {k}")
        sim.close()
    return both


def assert_resume_equals_uninterrupted(make, tmp_path, steps=20):
    """``make()``'s scene: 2 x ``steps`` in one go against ``steps``, a checkpoint, and a resume
    of ``steps`` more: every snapshot array equal bit for bit. Returns the resumed simulation."""
    full = taisph.Simulation(make(), precision="f64")
    full.run(steps=steps)
    ck = full.checkpoint(tmp_path / "c.npz")
    full.run(steps=steps)
    again = taisph.Simulation.from_checkpoint(ck)
    again.run(steps=steps)
    a, b = full.snapshot(), again.snapshot()
    for k in a:
        if isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    full.close()
    return again
