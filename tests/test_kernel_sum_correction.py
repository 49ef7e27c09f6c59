"""The zeroth-order (kernel-sum) correction of the symmetric pressure term
(``Scene.kernel_sum_correction``, eq. (81) of docs/equations.md; issue 15)."""
import numpy as np
import pytest

import taisph
from conftest import assert_resume_equals_uninterrupted, assert_rows_lanes_fused_agree
from taisph.errors import TaisphError
from test_operators import C0, DX, RHO0, _block


def _moving_mixed_tank(sweeps=2):
    """The coarse 1:2 tank at rest on its plain lattices, kicked (random velocities), with the
    correction: fluid and wall pairs, the free-surface blend, rows and lanes all take part."""
    s = taisph.scenes.mixed_radius_rest(dx=0.05, relax=0).replace(kernel_sum_correction=sweeps)
    rng = np.random.default_rng(4)
    for part in s._parts:
        if np.all(part["kind"] == taisph.FLUID):
            part["v"] = rng.normal(0.0, 0.05, part["v"].shape)
    return s


# sweeps -> (largest |S~_i| h_i at the jump, largest |a| / scale on the fine half, on the coarse
# half); measured 0.0415 / 2.7e-15 / 2.3e-4 (one sweep), 0.0190 / 4.2e-5 / 5.4e-3 (four); the
# plain form's 0.0959 is tests/test_operators.py's. psi spreads about one support per sweep
# from where S != 0: the jump and the block's outer rows, where the kernel sum passes 0.9-0.95
# and the scaled steps correct part of the edge's S (the coarse half's largest: the particle 3
# coarse spacings from two outer edges, at (0.825, 0.825)).
SWEEPS = {1: (0.045, 1e-12, 5e-4), 4: (0.02, 1e-4, 0.01)}


@pytest.mark.parametrize("sweeps", list(SWEEPS))
def test_a_uniform_pressure_at_the_jump(sweeps):
    """The 1:2 block of tests/test_operators.py under a uniform pressure: the symmetric form
    leaves -2 p S_i / rho_i at the jump, |S_i| h_i up to 0.0959; the sweeps of eq. (81) drive
    the residual S~_i down (as the numpy benchmarks/mixed_psi.py), the halves stay near zero."""
    at_jump, fine_half, coarse_half = SWEEPS[sweeps]
    p = C0 ** 2 * 0.01 * RHO0
    x, a, rho, (left, right, jump) = _block(rho=lambda x: np.full(len(x), 1.01 * RHO0),
                                            kernel_sum_correction=sweeps)
    scale = p / (rho[0] * 1.215 * DX)  # |2 p S / rho| for |S| h_fine = 1/2
    for side, bound in ((left, fine_half), (right, coarse_half)):
        assert np.abs(a[side]).max() < bound * scale, np.abs(a[side]).max() / scale
    h = np.where(x[:, 0] < 0.5, 1.215 * DX, 2.43 * DX)
    s_h = np.linalg.norm(a[jump], axis=1) * rho[jump] * h[jump] / (2.0 * p)
    print(f"FIGURE uniform pressure, {sweeps} sweeps: largest |S~_i| h_i at the jump "
          f"{s_h.max():.4g}")
    assert s_h.max() < at_jump, s_h.max()


def test_a_linear_pressure_away_from_the_jump_is_nearly_unchanged():
    """On the fine half S_i = 0 and psi = 0 after one sweep: the gradient is the plain form's
    kappa grad p (eq. (57)) to 3e-7 (measured); on the coarse half up to 0.0133 at the particle
    3 coarse spacings from two outer edges (the scaled steps' share of the edge, see above)."""
    from test_operators import EPS, KAPPA, _linear_rho

    x, a, rho, (left, right, jump) = _block(rho=_linear_rho, kernel_sum_correction=1)
    exact = -(C0 ** 2 * RHO0 * EPS) * np.array([1.0, 2.0])[None, :] / rho[:, None]
    q = a / exact
    assert np.abs(q[left] - KAPPA).max() < 1e-6, np.abs(q[left] - KAPPA).max()
    assert np.abs(q[right] - KAPPA).max() < 0.02, np.abs(q[right] - KAPPA).max()


def test_momentum_conserved_with_the_correction():
    """(psi_i - psi_j) W_ij is antisymmetric: total linear momentum is conserved to round-off
    in the periodic jittered 1:2 box of tests/test_conservation.py with random velocities (150
    steps)."""
    from test_conservation import _mixed_momentum_drift

    sims = []
    drift = _mixed_momentum_drift(kernel_sum_correction=3, keep=sims)
    print(f"FIGURE momentum drift kernel_sum_correction: {drift:.3g}")
    assert drift < 1e-14, drift
    sim = sims[0]
    assert np.abs(sim.solver.psi.to_numpy()[: sim.n]).max() > 1e-3  # the correction acted


def test_rows_lanes_fused_and_separate_agree_bit_for_bit(monkeypatch):
    """With the correction: the pairs evaluated from both sides, once row by row (lanes 0), in
    lanes of 3 and 4, and the fused step against the separate kernels, give the same run."""
    assert _moving_mixed_tank().kernel_sum_correction == 2
    both = assert_rows_lanes_fused_agree(_moving_mixed_tank, monkeypatch)
    assert np.abs(both["a"]).max() > 0


def test_the_correction_changes_the_run_and_more_sweeps_change_it_again():
    runs = []
    for sweeps in (0, 1, 2):
        sim = taisph.Simulation(_moving_mixed_tank(sweeps), precision="f64")
        sim.run(steps=20)
        runs.append(sim.snapshot()["a"])
        sim.close()
    assert np.abs(runs[0] - runs[1]).max() > 1e-3 and np.abs(runs[1] - runs[2]).max() > 1e-4


def test_resume_reproduces_the_uninterrupted_run(tmp_path):
    """psi is derived from the state at each evaluation (from 0, not checkpointed): a resumed
    run equals the uninterrupted one bit for bit."""
    again = assert_resume_equals_uninterrupted(_moving_mixed_tank, tmp_path)
    assert again.solver.kernel_sum_correction == 2


def test_the_watchdog_diagnosis_sees_the_correction():
    """The diagnosis of eq. (5) term by term sums to the first evaluation's acceleration of a
    particle next to the jump, with the correction; its pressure differs from the plain one's."""
    pressure = []
    for sweeps in (2, 0):
        sim = taisph.Simulation(_moving_mixed_tank(sweeps), precision="f64")
        s = sim.snapshot()
        fluid = np.flatnonzero((s["kind"] == 0) & (np.abs(s["x"][:, 0] - 0.475) < 1e-6)
                               & (np.abs(s["x"][:, 1] - 0.475) < 1e-6))
        pid = int(s["id"][fluid[0]])
        a = s["a"][fluid[0]]
        terms = sim.guard.terms(sim, pid)
        total = np.sum([np.asarray(v) for v in terms["vectors"].values()], axis=0)
        np.testing.assert_allclose(total, a, rtol=1e-9, atol=1e-9)
        pressure.append(np.asarray(terms["vectors"]["pressure"]))
        sim.close()
    assert np.abs(pressure[0] - pressure[1]).max() > 1e-3 * np.abs(pressure[1]).max()


@pytest.mark.parametrize("value", [-1, 17, 1.5, True, "two"])
def test_bad_sweep_counts_are_refused(value):
    with pytest.raises(TaisphError, match="kernel_sum_correction"):
        taisph.scenes.dam_break(dx=0.1).replace(kernel_sum_correction=value).validate()


def test_bad_combinations_are_refused():
    for kw in ({"pressure_form": "difference"}, {"gradient_correction": True}):
        with pytest.raises(TaisphError, match="kernel_sum_correction"):
            taisph.scenes.dam_break(dx=0.1).replace(kernel_sum_correction=2, **kw).validate()
    from taisph.parallel import DistributedSimulation
    from taisph.parallel.driver import rank_limit

    scene = taisph.scenes.dam_break(dx=0.1).replace(kernel_sum_correction=2)
    with pytest.raises(TaisphError, match="kernel_sum_correction.*MPI"):
        DistributedSimulation(scene)
    assert rank_limit(scene) == 1
