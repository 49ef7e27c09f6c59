"""Price's (2008) artificial conductivity (eq. (64) of docs/equations.md) and the Sod shock tube
that needs it (issue 15).

The term is checked against its formula evaluated independently in numpy, for its physics (heat
flows from hot to cold; the pair sums are antisymmetric, so total internal energy is conserved to
round-off) and in the scene that uses it: the Sod tube at its default 450 particles meets the
issue's L1 targets, with the total energy conserved as before. That the term gives the same bits
row by row, in SIMD lanes and from both sides of a pair is held by
``tests/test_neighbors.py::test_pairs_evaluated_once_equal_both_sides[sod]`` (the Sod scene has
the term on by default).
"""
import numpy as np
import pytest

import taisph
from conftest import periodic_box
from taisph import kernels
from taisph.validate import CASES, run_one


def gas_at_rest(conduction, dim=2):
    """A periodic ideal gas at rest (v = 0) with a hot and a cold region, jittered, with two
    radii (1:2): the pressure work and the viscosity vanish (v_ij = 0), so de/dt is the
    conduction alone."""
    s = periodic_box(dim, 16, rad_ratio=2, jitter=0.2, rho0=1.0, c0=1.0, eos="ideal_gas",
                     gamma=1.4, energy=True, density="summation", av_alpha=1.0, av_beta=2.0,
                     conduction=conduction)
    for part in s._parts:
        part["e"] = 1.0 + 0.5 * np.sin(2 * np.pi * part["x"][:, 0]) * np.cos(2 * np.pi * part["x"][:, -1])
    return s


def conduction_numpy(snap, alpha_u, alpha_h, dim):
    """de_i/dt of eq. (64) in numpy: sum_j m_j alpha_u sqrt(|p_i - p_j| / rho_ij) (e_i - e_j) /
    rho_ij (x_ij . grad_i W_ij) / r_ij, h_ij the pair mean, minimum image in the unit box."""
    x, m, rho, p, e = snap["x"], snap["m"], snap["rho"], snap["p"], snap["e"]
    h = alpha_h * snap["rad"]
    n = len(m)
    out = np.zeros(n)
    for i in range(n):
        d = x[i] - x
        d -= np.round(d)
        r = np.linalg.norm(d, axis=1)
        hij = 0.5 * (h[i] + h)
        gw = np.stack([kernels.grad_w(d[j:j + 1], hij[j], dim=dim)[0] for j in range(n)])
        near = (r > 0) & (r < 2 * hij)
        rho_m = 0.5 * (rho[i] + rho)
        xg = np.sum(d * gw, axis=1)
        c = alpha_u * np.sqrt(np.abs(p[i] - p) / rho_m) * (e[i] - e) / rho_m * xg / np.where(near, r, 1.0)
        out[i] = np.sum(np.where(near, m * c, 0.0))
    return out


def energy_rate(sim):
    """de/dt of the last evaluation, in scene (id) order."""
    raw = sim.state.to_numpy(["de", "id"])
    return raw["de"][np.argsort(raw["id"], kind="stable")]


def test_conduction_is_the_formula_and_conserves_energy():
    sim = taisph.Simulation(gas_at_rest(conduction=1.0), precision="f64")
    snap = sim.snapshot()  # the rates at t = 0 (v = 0: de/dt is the conduction alone)
    assert np.all(snap["v"] == 0) and sim.layout.m_field  # two masses
    de = energy_rate(sim)
    ref = conduction_numpy(snap, 1.0, sim.params.alpha, 2)
    scale = np.abs(ref).max()
    assert scale > 1e-3  # the term acts
    np.testing.assert_allclose(de, ref, rtol=0, atol=1e-10 * scale)
    m, e = snap["m"], snap["e"]
    # antisymmetric pair sums: the total internal energy does not change (round-off)
    assert abs(np.sum(m * de)) < 1e-13 * np.sum(m * np.abs(de)), np.sum(m * de)
    # heat flows from hot to cold: sum m e de/dt = -1/2 sum m m (e_i - e_j)^2 (...) < 0
    assert np.sum(m * e * de) < -0.1 * scale * np.sum(m * np.abs(e - np.mean(e)))
    sim.close()


def test_conduction_off_adds_nothing():
    sim = taisph.Simulation(gas_at_rest(conduction=0.0), precision="f64")
    assert "artificial_conduction" not in [t.name for t in sim.solver.terms]
    assert np.all(energy_rate(sim) == 0)  # at rest and without conduction: no heat moves
    sim.close()


@pytest.mark.parametrize("kw,field", [
    (dict(conduction=-1.0), "conduction"),
    (dict(conduction=1.0, energy=False, eos="tait"), "conduction"),
    (dict(av_form="von_neumann"), "av_form"),
])
def test_bad_conduction_and_av_form_are_refused(kw, field):
    s = taisph.Scene(dim=1, domain=((0.0,), (1.0,)), periodic=(True,), eos="ideal_gas",
                     energy=True, density="summation")
    s.add_block((0.0,), (1.0,), 0.05, e=1.0)
    with pytest.raises(taisph.TaisphError, match=field) as info:
        s.replace(**kw).validate()
    assert str(info.value).startswith(f"{field}=") and "is not allowed" in str(info.value)


def test_sod_meets_its_targets_at_the_default_resolution():
    """Issue 15, at the scene's default 450 particles (the ``medium`` row of ``taisph validate
    sod``): L1 errors rho <= 0.005, u <= 0.01 and p <= 0.005, energy conserved. Measured with the
    scene's defaults (h = dx, alpha_Pi = beta_Pi = 0.5, the right half 4.98 times coarser: one
    spacing in the star region): rho 0.00322, u 0.0086, p 0.00284, drift 1.1e-6, shock 0.00106,
    interface 0.00114, the density's crossing at the contact 0.0040 (half a spacing from the
    interface: the masses differ by 1.6). With one mass (``equal_mass``, the former default, the
    right half 8 times coarser) u is 0.0131 and fails: rho 0.00335, p 0.00322, drift 3.6e-6,
    shock 5e-5, interface 0.00098, crossing 0.0016."""
    row, _ = run_one(CASES["sod"], "medium")
    assert row["status"] == "ok" and row["particles"] == 450
    assert row["rho_l1"] < 0.0034, row["rho_l1"]
    assert row["p_l1"] < 0.0030, row["p_l1"]
    assert row["u_l1"] < 0.0095, row["u_l1"]
    assert row["energy_drift"] < 1.5e-6, row["energy_drift"]
    assert row["shock_err"] < 0.0013 and row["interface_err"] < 0.0013, (row["shock_err"],
                                                                        row["interface_err"])
    assert row["contact_err"] < 0.0045, row["contact_err"]


@pytest.mark.slow
def test_sod_error_converges_at_order_one():
    """Coarse -> medium -> fine (225, 450, 900 particles): every L1 error and the interface's
    position fall, at an observed mean order >= 0.8 (measured: rho 1.00, 0.92; u 1.02, 0.75;
    p 0.99, 0.91; interface 0.98, 1.00; with one mass: u 0.61, 1.40)."""
    rows = [run_one(CASES["sod"], res)[0] for res in ("coarse", "medium", "fine")]
    for metric in ("rho_l1", "u_l1", "p_l1", "interface_err"):
        errs = [r[metric] for r in rows]
        orders = [np.log2(a / b) for a, b in zip(errs, errs[1:])]
        assert all(o > 0 for o in orders), (metric, errs)
        assert np.log2(errs[0] / errs[2]) / 2 >= 0.8, (metric, errs)  # the mean order


def test_sod_with_signal_viscosity_and_conduction_conserves():
    """The two optional terms on a coarse tube: total energy and momentum conserved, and the
    conduction moves heat across the contact (the run differs from the one without it)."""
    out = {}
    for cond in (0.0, 1.0):
        sim = taisph.Simulation(taisph.scenes.sod_shock_tube(n=100, av_form="signal",
                                                             conduction=cond), precision="f64")
        names = [t.name for t in sim.solver.terms]
        assert ("artificial_conduction" in names) == (cond > 0)
        t0 = sim.totals()
        sim.run(0.1)
        t1 = sim.totals()
        e0, e1 = t0["kinetic"] + t0["internal"], t1["kinetic"] + t1["internal"]
        assert abs(e1 - e0) / e0 < 2e-5, (cond, e0, e1)
        assert np.all(np.abs(np.asarray(t1["momentum"]) - np.asarray(t0["momentum"])) < 1e-13), t1
        assert t1["kinetic"] > 0.01 * e0
        out[cond] = sim.snapshot()["e"]
        sim.close()
    assert np.abs(out[1.0] - out[0.0]).max() > 1e-3
