"""Conservation and convergence: momentum with mixed radii, energy with the energy equation,
second-order leap-frog."""
import numpy as np
import pytest

import taisph
from conftest import periodic_box, tol


def random_velocities(scene, amp, seed=0):
    rng = np.random.default_rng(seed)
    for part in scene._parts:
        part["v"] = rng.normal(0.0, amp, part["v"].shape)
    return scene


@pytest.mark.parametrize("density", ["summation", "continuity"])
def test_momentum_conserved_with_mixed_radii(precision, density):
    scene = periodic_box(2, 24, rad_ratio=2, jitter=0.2, av_alpha=0.5, av_beta=0.5,
                         density=density, eos="tait", nu=0.01)
    scene = random_velocities(scene, 0.3)
    sim = taisph.Simulation(scene, precision=precision)
    assert sim.layout.rad_field and sim.layout.m_field  # the mixed-radius path
    p0 = sim.totals()["momentum"]
    snap = sim.snapshot()
    scale = float(np.sum(snap["m"] * np.linalg.norm(snap["v"], axis=1)))
    sim.run(steps=150)
    p1 = sim.totals()["momentum"]
    print(f"FIGURE momentum drift {precision} {density}: {np.abs(p1 - p0).max() / scale:.3g} "
          "(relative to sum m|v|, 150 steps, mixed radii 1:2)")
    assert np.all(np.abs(p1 - p0) / scale < tol(precision, 1e-12, 2e-5)), (p0, p1)
    # the run did something: velocities changed a lot
    assert np.abs(sim.snapshot()["v"] - snap["v"]).max() > 0.05


def _mixed_momentum_drift(precision="f64", density="continuity", keep=None, **kw):
    """The periodic jittered 1:2 box with random velocities: the momentum change after 150
    steps relative to sum m |v| (``keep``: a list the simulation is appended to)."""
    scene = periodic_box(2, 24, rad_ratio=2, jitter=0.2, av_alpha=0.5, av_beta=0.5,
                         density=density, eos="tait", nu=0.01, **kw)
    scene = random_velocities(scene, 0.3)
    sim = taisph.Simulation(scene, precision=precision)
    p0 = sim.totals()["momentum"]
    snap = sim.snapshot()
    scale = float(np.sum(snap["m"] * np.linalg.norm(snap["v"], axis=1)))
    sim.run(steps=150)
    if keep is not None:
        keep.append(sim)
    return float(np.abs(sim.totals()["momentum"] - p0).max() / scale)


@pytest.mark.parametrize("h_pairing", ["max", "kernel_average", "geometric", "harmonic"])
def test_momentum_conserved_with_other_h_pairings(h_pairing):
    """eqs. (59)-(61): symmetric pairings keep the symmetric pressure form antisymmetric."""
    drift = _mixed_momentum_drift(h_pairing=h_pairing)
    print(f"FIGURE momentum drift h_pairing={h_pairing}: {drift:.3g}")
    # measured 9.3e-18 (max), 3.3e-17 (kernel_average), 4.6e-18 (geometric), 1.4e-17 (harmonic)
    assert drift < 1e-14, drift


@pytest.mark.parametrize("density", ["summation", "continuity"])
def test_momentum_conserved_with_the_grad_h_form(density):
    """eq. (71): -(P_i grad W(h_i) + P_j grad W(h_j)) is antisymmetric pair by pair, with the
    own-kernel density of eq. (72) (summation) or its rate (continuity)."""
    drift = _mixed_momentum_drift(h_pairing="kernel_average", pressure_form="grad_h",
                                  density=density)
    print(f"FIGURE momentum drift pressure_form=grad_h {density}: {drift:.3g}")
    assert drift < 1e-14, drift  # measured 1.2e-17 (summation), 4.6e-18 (continuity)


def test_difference_pressure_form_does_not_conserve_momentum():
    """eq. (62): the difference form's pair force is symmetric, so the total momentum drifts
    (the price of zero force from a uniform pressure at a resolution jump)."""
    drift = _mixed_momentum_drift(pressure_form="difference")
    print(f"FIGURE momentum drift pressure_form=difference: {drift:.3g}")
    assert drift > 1e-2, drift  # measured 0.105 (f64, 150 steps); the symmetric forms: 1e-17


def gas_blob(dim=2, n_side=30):
    scene = periodic_box(dim, n_side, jitter=0.0, rho0=1.0, eos="ideal_gas", gamma=1.4, energy=True,
                         density="summation", av_alpha=1.0, av_beta=2.0, radvary=True)
    for part in scene._parts:
        r2 = np.sum((part["x"] - 0.5) ** 2, axis=1)
        part["e"] = 0.1 + 10.0 * np.exp(-r2 / 0.01)  # a hot spot drives a blast wave
    return scene


def test_total_energy_conserved_in_isolated_gas(precision):
    sim = taisph.Simulation(gas_blob(), precision=precision)
    t0 = sim.totals()
    e0 = t0["kinetic"] + t0["internal"]
    sim.run(0.3)
    t1 = sim.totals()
    assert t1["kinetic"] > 0.1 * e0  # a real blast: a good share of the heat became motion
    drift = abs(t1["kinetic"] + t1["internal"] - e0) / e0
    print(f"FIGURE energy drift {precision}: {drift:.3g} (KE + IE, isolated blast, "
          f"{sim.step_count} steps, kinetic share {t1['kinetic'] / e0:.3f})")
    assert drift < tol(precision, 2e-4, 1e-3), drift
    assert np.all(np.isfinite(sim.snapshot()["e"]))


@pytest.mark.parametrize("form", [dict(), dict(pressure_form="grad_h")])
def test_total_energy_conserved_with_mixed_radii(form):
    """eqs. (71), (72): the grad-h form and the own-kernel density exchange energy exactly (as
    eq. (5) does with the pair density): a blast in a 1:2 periodic box of gas, fixed radii."""
    scene = periodic_box(2, 24, rad_ratio=2, rho0=1.0, eos="ideal_gas", gamma=1.4, energy=True,
                         density="summation", av_alpha=1.0, av_beta=2.0,
                         h_pairing="kernel_average", **form)
    for part in scene._parts:
        r2 = np.sum((part["x"] - 0.5) ** 2, axis=1)
        part["e"] = 0.1 + 10.0 * np.exp(-r2 / 0.01)
    sim = taisph.Simulation(scene, precision="f64")
    t0 = sim.totals()
    e0 = t0["kinetic"] + t0["internal"]
    sim.run(0.1)
    t1 = sim.totals()
    drift = abs(t1["kinetic"] + t1["internal"] - e0) / e0
    print(f"FIGURE energy drift mixed radii {form}: {drift:.3g} ({sim.step_count} steps, "
          f"kinetic share {t1['kinetic'] / e0:.3f})")
    assert t1["kinetic"] > 0.05 * e0
    assert drift < 1e-4, drift  # measured 5.5e-5 (eq. (5), kernel_average), 3.3e-5 (grad_h)


def wave_scene(density, eos):
    kw = dict(eos=eos, density=density, av_alpha=0.5, av_beta=0.0, rho0=1.0, c0=1.0)
    if eos == "ideal_gas":
        kw.update(energy=True, gamma=1.4, c0=1.0)
    scene = periodic_box(2, 16, jitter=0.0, **kw)
    for part in scene._parts:
        x = part["x"]
        part["v"] = 0.1 * np.stack([np.sin(2 * np.pi * x[:, 1]), np.cos(2 * np.pi * x[:, 0])], axis=1)
        if eos == "ideal_gas":
            part["e"] = np.full(len(x), 1.0)
    return scene


@pytest.mark.parametrize("density,eos", [("summation", "tait"), ("continuity", "linear"),
                                         ("summation", "ideal_gas")])
def test_leapfrog_is_second_order(density, eos):
    t_end = 0.1
    results = []
    for k in range(3):
        scene = wave_scene(density, eos)
        nsteps = 10 * 2 ** k
        scene.dt = t_end / nsteps
        sim = taisph.Simulation(scene, precision="f64")
        sim.run(steps=nsteps)
        s = sim.snapshot()
        results.append(np.concatenate([s["x"].ravel(), s["v"].ravel(), s["rho"]]))
        if k < 2:  # dt is a run-time value: the next Simulation takes these compiled parts
            sim.close()
    e1 = np.linalg.norm(results[0] - results[1])
    e2 = np.linalg.norm(results[1] - results[2])
    ratio = e1 / e2
    print(f"FIGURE leap-frog error ratio (dt, dt/2, dt/4) {density}/{eos}: {ratio:.3f}")
    assert 3.5 < ratio < 4.6, ratio


def _angular_momentum_drift(steps=150, **kw):
    """An isolated spinning disc of radius 0.5 (no walls, no gravity, not periodic): its left
    half on the lattice 1/40, its right half on 1/20 (radius ratio 2), rigid rotation at
    omega = 2 plus random velocities (0.1), jittered positions. Returns the change of
    L = sum m (x v_y - y v_x) about the origin relative to sum m |x| |v|, after ``steps``."""
    rng = np.random.default_rng(5)
    params = dict(dim=2, domain=((-1.5, -1.5), (1.5, 1.5)), rho0=1.0, c0=15.0, eos="tait",
                  av_alpha=0.5, av_beta=0.5)
    params.update(kw)
    s = taisph.Scene(**params)
    for dx, side in ((1 / 40, -1.0), (1 / 20, 1.0)):
        s.add_sphere((0.0, 0.0), 0.5, dx, block=f"half {side}")
        part = s._parts[-1]
        keep = part["x"][:, 0] * side > 0
        for key, val in part.items():
            if isinstance(val, np.ndarray) and len(val) == len(keep):
                part[key] = val[keep]
        part["x"] += rng.uniform(-0.2, 0.2, part["x"].shape) * dx
        x = part["x"]
        part["v"] = 2.0 * np.stack([-x[:, 1], x[:, 0]], axis=1) + rng.normal(0.0, 0.1, x.shape)
    sim = taisph.Simulation(s, precision="f64")
    assert sim.layout.rad_field and sim.n_wall == 0

    def ang(sn):
        return float(np.sum(sn["m"] * (sn["x"][:, 0] * sn["v"][:, 1] - sn["x"][:, 1] * sn["v"][:, 0])))

    s0 = sim.snapshot()
    scale = float(np.sum(s0["m"] * np.linalg.norm(s0["x"], axis=1) * np.linalg.norm(s0["v"], axis=1)))
    sim.run(steps=steps)
    s1 = sim.snapshot()
    assert np.abs(s1["v"] - s0["v"]).max() > 0.05  # the forces did something
    return abs(ang(s1) - ang(s0)) / scale


@pytest.mark.parametrize("kw", [
    {},
    {"density": "summation"},
    {"h_pairing": "kernel_average", "pressure_form": "grad_h"},
    {"h_pairing": "max", "av_form": "signal"},
], ids=["mean_continuity", "mean_summation", "grad_h", "max_signal"])
def test_angular_momentum_conserved_with_mixed_radii(kw):
    """Central pair forces (eq. (5) with the artificial viscosity, eqs. (25)-(27) or (63); eq.
    (71)): each pair force lies along x_ij, so sum_i x_i x F_i = 0 and the leap-frog (a kick at
    fixed positions, a drift along v) keeps L to round-off, with two radii in one fluid."""
    drift = _angular_momentum_drift(**kw)
    print(f"FIGURE angular momentum drift {kw}: {drift:.3g} (relative to sum m|x||v|, 150 steps)")
    assert drift < 1e-13, drift  # measured 0 to 2.8e-16


@pytest.mark.parametrize("kw", [{"nu": 0.01}, {"gradient_correction": True},
                                {"kernel_sum_correction": 2}],
                         ids=["morris_viscosity", "gradient_correction", "kernel_sum_correction"])
def test_angular_momentum_is_not_conserved_by_non_central_forces(kw):
    """Morris et al.'s (1997) viscosity (eq. (29): the force along v_ij), the kernel-gradient
    correction (eq. (78): Lbar_ij grad W_ij off x_ij) and the zeroth-order correction (eq. (81):
    (psi_i - psi_j) W_ij off x_ij) break angular momentum: the same disc
    drifts by many orders more than round-off (and this test shows the measure can fail)."""
    drift = _angular_momentum_drift(**kw)
    print(f"FIGURE angular momentum drift {kw}: {drift:.3g}")
    assert drift > 1e-9, drift  # measured 0.0092 (nu = 0.01), 6.9e-6 (the correction)
