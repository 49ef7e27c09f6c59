"""The kernel-gradient correction of the pressure term (``Scene.gradient_correction``,
Bonet & Lok 1999; eqs. (77)-(79) of docs/equations.md)."""
import numpy as np
import pytest

import taisph
from conftest import assert_resume_equals_uninterrupted, assert_rows_lanes_fused_agree, periodic_box
from taisph.errors import TaisphError
from taisph.scenes.water import stable_lattice_alpha


def _linear_block(gc, eps=1e-4, dx=0.05):
    """A lattice block at rest with a density (so a pressure, linear EOS) linear in x and y, no
    gravity, no walls: a_i = -grad p / rho_i exactly (up to O(eps) from p / rho^2)."""
    s = taisph.Scene(dim=2, rho0=1000.0, c0=20.0, eos="linear", density="continuity",
                     av_alpha=0.0, alpha=stable_lattice_alpha(2), gradient_correction=gc,
                     domain=((-0.5, -0.5), (1.5, 1.5)))

    def rho(x):
        return 1000.0 * (1.0 + eps * (x[:, 0] + 2.0 * x[:, 1]))

    s.add_block((0, 0), (1, 1), dx, rho=rho, m=lambda x: rho(x) * dx * dx)
    sim = taisph.Simulation(s, precision="f64")
    sn = sim.snapshot()
    x, a, r = sn["x"], sn["a"], sn["rho"]
    exact = -(20.0 ** 2 * 1000.0 * eps) * np.array([1.0, 2.0])[None, :] / r[:, None]
    inner = np.all((x > 5 * dx) & (x < 1 - 5 * dx), axis=1)
    return a[inner] / exact[inner]


def test_linear_pressure_gradient_is_exact_with_the_correction():
    """On the square lattice at h = 1.215 dx the plain symmetric form gives kappa grad p
    (kappa = 0.99365, eq. (57)); corrected (eq. (78)) the interior gradient is exact."""
    plain = _linear_block(False)
    corrected = _linear_block(True)
    print(f"FIGURE plain ratio {plain.min():.6f}..{plain.max():.6f}, corrected "
          f"{corrected.min():.9f}..{corrected.max():.9f}")
    np.testing.assert_allclose(plain, 0.99365, atol=2e-5)  # measured 0.993655 (both axes)
    np.testing.assert_allclose(corrected, 1.0, atol=1e-7)  # measured 1 to 1e-9


def _moving_tank():
    """The coarse tank with the correction, its surface row kicked (the blend of eq. (79)
    takes every branch: identity, blended and full L; walls, rows and lanes)."""
    s = taisph.scenes.hydrostatic_tank(dx=0.1).replace(gradient_correction=True)
    rng = np.random.default_rng(3)
    for part in s._parts:
        if part["label"] == "water":
            part["v"] = rng.normal(0.0, 0.05, part["v"].shape)
    return s


@pytest.mark.parametrize("make", [
    _moving_tank,
    lambda: taisph.scenes.dam_break(dx=0.1, density="summation").replace(gradient_correction=True),
], ids=["tank", "dam_break_summation"])
def test_rows_lanes_fused_and_separate_agree_bit_for_bit(make, monkeypatch):
    """With the correction: the pairs evaluated from both sides, once row by row (lanes 0), in
    lanes of 3 and 4, and the fused step against the separate kernels, give the same run."""
    assert make().gradient_correction
    both = assert_rows_lanes_fused_agree(make, monkeypatch)
    assert np.abs(both["a"]).max() > 0


def test_the_correction_changes_the_run():
    """(So that the equality tests above compare runs that use it.)"""
    runs = []
    for gc in (False, True):
        sim = taisph.Simulation(_moving_tank().replace(gradient_correction=gc), precision="f64")
        sim.run(steps=20)
        runs.append(sim.snapshot()["a"])
    assert np.abs(runs[0] - runs[1]).max() > 1e-4


def test_momentum_conserved_with_the_correction():
    """Lbar_ij grad_i W_ij is antisymmetric (eq. (78)): total linear momentum is conserved to
    round-off in a periodic box with mixed radii and random velocities; angular momentum is not
    (the pair force leaves the line of centres)."""
    scene = periodic_box(2, 24, rad_ratio=2, jitter=0.2, av_alpha=0.5, av_beta=0.5,
                         density="continuity", eos="tait", nu=0.01, gradient_correction=True)
    rng = np.random.default_rng(0)
    for part in scene._parts:
        part["v"] = rng.normal(0.0, 0.3, part["v"].shape)
    sim = taisph.Simulation(scene, precision="f64")
    p0 = sim.totals()["momentum"]
    snap = sim.snapshot()
    scale = float(np.sum(snap["m"] * np.linalg.norm(snap["v"], axis=1)))
    sim.run(steps=150)
    drift = float(np.abs(sim.totals()["momentum"] - p0).max() / scale)
    print(f"FIGURE momentum drift gradient_correction: {drift:.3g}")
    assert drift < 1e-14, drift  # measured 1.6e-17
    assert np.abs(sim.snapshot()["v"] - snap["v"]).max() > 0.05
    # the correction acted: L differs from the identity (the jittered mixed packing's M != I)
    L = sim.solver.kgc.to_numpy()[: sim.n]
    assert np.abs(L - np.eye(2)).max() > 0.01


def test_resume_reproduces_the_uninterrupted_run(tmp_path):
    """L is derived from the positions each evaluation (not checkpointed): a run resumed from a
    checkpoint equals the uninterrupted one bit for bit."""
    again = assert_resume_equals_uninterrupted(_moving_tank, tmp_path)
    assert again.solver.gradient_correction


def test_the_watchdog_diagnosis_sees_the_correction():
    """The diagnosis of eq. (5) term by term, at the state the first evaluation saw (t = 0),
    sums to that evaluation's acceleration with the correction, and its pressure differs from
    the plain one's."""
    pressure = []
    for gc in (True, False):
        sim = taisph.Simulation(_moving_tank().replace(gradient_correction=gc), precision="f64")
        s = sim.snapshot()
        pid = int(s["id"][np.flatnonzero(s["kind"] == 0)[len(s["id"]) // 4]])
        a = s["a"][int(np.flatnonzero(s["id"] == pid)[0])]
        terms = sim.guard.terms(sim, pid)
        total = np.sum([np.asarray(v) for v in terms["vectors"].values()], axis=0)
        np.testing.assert_allclose(total, a, rtol=1e-9, atol=1e-9)
        pressure.append(np.asarray(terms["vectors"]["pressure"]))
    assert np.abs(pressure[0] - pressure[1]).max() > 1e-3 * np.abs(pressure[1]).max()


def test_bad_settings_are_refused():
    with pytest.raises(TaisphError, match="gradient_correction"):
        taisph.scenes.dam_break(dx=0.1).replace(gradient_correction=True,
                                                pressure_form="difference").validate()
    with pytest.raises(TaisphError, match="gradient_correction"):
        taisph.scenes.dam_break(dx=0.1).replace(gradient_correction="yes")
    from taisph.parallel import DistributedSimulation

    with pytest.raises(TaisphError, match="gradient_correction.*MPI"):
        DistributedSimulation(taisph.scenes.dam_break(dx=0.1).replace(gradient_correction=True))


def test_compressible_hydrostatics_of_a_linear_eos():
    """Eq. (80) for the linear EOS, rho = rho0 + p / c0^2: dp/dd = g (rho0 + p / c0^2) gives
    p = rho0 c0^2 (exp(g d / c0^2) - 1); the surface lies where g * mass is reached."""
    from taisph.validate import exact

    rho0, c0, g, mass = 1000.0, 10.0, 9.81, 1002.0
    p = exact.compressible_hydrostatic_pressure(
        np.array([0.0, 0.3, 0.9, 5.0]), density=lambda p: rho0 + p / c0 ** 2, g=g, mass=mass)
    surface = c0 ** 2 / g * np.log(1.0 + g * mass / (rho0 * c0 ** 2))
    want = rho0 * c0 ** 2 * (np.exp(g * np.maximum(surface - np.array([0.0, 0.3, 0.9, 5.0]), 0.0)
                                    / c0 ** 2) - 1.0)
    np.testing.assert_allclose(p, want, rtol=1e-8, atol=1e-6)
    assert p[0] == pytest.approx(g * mass) and p[-1] == 0.0
