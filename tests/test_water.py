"""Water with walls: the hydrostatic tank settles to p = rho0 g (H - y); the dam break keeps its
water inside the tank; 2-D and 3-D."""
import numpy as np
import pytest

import taisph


def pressure_error(sim, depth=1.0):
    s = sim.snapshot()
    f = s["kind"] == taisph.FLUID
    y = s["x"][f, -1]
    p_ref = sim.params.rho0 * 9.81 * (depth - y)
    p = s["p"][f]
    scale = sim.params.rho0 * 9.81 * depth
    return np.abs(p - p_ref).max() / scale, np.linalg.norm(p - p_ref) / np.linalg.norm(p_ref)


def test_hydrostatic_tank_settles(precision):
    sim = taisph.Simulation(taisph.scenes.hydrostatic_tank(dx=0.05, t_end=2.0), precision=precision)
    sim.run()
    err_max, err_l2 = pressure_error(sim)
    print(f"FIGURE hydrostatic tank 2-D {precision} dx=0.05 t=2: pressure error max "
          f"{err_max:.4f}, L2 {err_l2:.4f} (of rho0 g H)")
    assert err_l2 < 0.03, err_l2        # within a few percent
    assert err_max < 0.05, err_max
    s = sim.snapshot()
    f = s["kind"] == 0
    assert np.abs(s["v"][f]).max() < 0.1  # at rest (c0 = 44 m/s)
    # no fluid particle inside the walls
    assert s["x"][f, 1].min() > 0 and s["x"][f, 0].min() > 0 and s["x"][f, 0].max() < 1.0


def test_hydrostatic_tank_stays_at_rest():
    """Water at rest stays put (issue 15): the coarse 2-D tank (dx = 0.05) to t = 0.5 s, every
    particle's displacement from its start. Measured: 95th percentile 0.0036 dx, largest 0.019 dx
    (a top corner), top row sinking 8e-5 dx. With h = 1.128 dx (alpha = 2) the square lattice
    sheared away under pressure (eq. (57)) along the side walls: 0.33 dx and 0.38 dx at t = 0.5
    (0.49, 0.65 dx at t = 1), and the fine tank 1.8 dx."""
    from taisph.validate import CASES, run_one

    row, _ = run_one(CASES["hydrostatic_tank"], "coarse", quick=True, precision="f64")
    assert row["status"] == "ok" and row["t_end"] == 0.5
    print(f"FIGURE hydrostatic tank at rest dx=0.05 t=0.5: displacement p95 {row['disp_p95_dx']:.4f} dx, "
          f"max {row['drift_dx']:.4f} dx, sinking {row['sinking_dx']:.2e} dx")
    assert row["disp_p95_dx"] < 0.006, row["disp_p95_dx"]
    assert row["drift_dx"] < 0.03, row["drift_dx"]
    assert abs(row["sinking_dx"]) < 0.005, row["sinking_dx"]


def test_hydrostatic_tank_3d():
    """The 3-D tank (dx = 0.1, f32) at t = 0.6 s: the pressure and, issue 15, the water at rest
    (every particle's displacement from its start, in dx)."""
    sim = taisph.Simulation(taisph.scenes.hydrostatic_tank(dim=3, dx=0.1, t_end=0.6), precision="f32")
    x0 = sim.snapshot()["x"]
    sim.run()
    err_max, err_l2 = pressure_error(sim)
    s = sim.snapshot()
    f = s["kind"] == taisph.FLUID
    d = np.linalg.norm(s["x"][f] - x0[f], axis=1) / 0.1
    print(f"FIGURE hydrostatic tank 3-D dx=0.1 t=0.6: pressure L2 {err_l2:.4f}, displacement p95 "
          f"{np.percentile(d, 95):.4f} dx, max {d.max():.4f} dx")
    assert err_l2 < 0.06, err_l2
    # measured p95 0.0119 dx, max 0.0424 dx, L2 0.0229 (issue 15's targets: 0.1 dx, 0.5 dx)
    assert np.percentile(d, 95) < 0.02 and d.max() < 0.06, (np.percentile(d, 95), d.max())


def _balance_at_t0(dim, dx):
    """|a| / g of the tank's fluid at t = 0 (a includes gravity: 0 in balance), within 3 dx of a
    wall and in the interior (both below the top 3 rows)."""
    sim = taisph.Simulation(taisph.scenes.hydrostatic_tank(dim=dim, dx=dx), precision="f64")
    s = sim.snapshot()
    f = s["kind"] == taisph.FLUID
    x, a = s["x"][f], np.linalg.norm(s["a"][f], axis=1) / 9.81
    width = x[:, 0].max() + dx / 2
    wall = np.min(np.concatenate([x[:, :-1], width - x[:, :-1], x[:, -1:]], axis=1), axis=1)
    below = x[:, -1].max() - x[:, -1] > 2.5 * dx
    return a[below & (wall < 3 * dx)], a[below & (wall >= 3 * dx)]


@pytest.mark.parametrize("dim,dx,bound", [(2, 0.05, 0.006), (3, 0.1, 0.03)])
def test_static_force_balance_of_the_tank_at_its_walls(dim, dx, bound):
    """Issue 15: one evaluation of the hydrostatic state. Beside the walls (Adami et al. 2012,
    eq. (33)) the fluid is in balance as in the interior. Measured max |a| / g: 2-D (with the
    gradient correction, eqs. (77)-(79)) 0.0044 at the walls, 0.0041 inside (without it 0.0107,
    0.0104); 3-D 0.0232, 0.0224."""
    walls, inside = _balance_at_t0(dim, dx)
    print(f"FIGURE tank {dim}-D dx={dx} t=0: |a|/g at walls max {walls.max():.4g}, inside max "
          f"{inside.max():.4g}")
    assert walls.max() < bound and inside.max() < bound, (walls.max(), inside.max())
    assert walls.max() < 1.15 * inside.max(), (walls.max(), inside.max())


@pytest.mark.parametrize("dim", [2, 3])
def test_dam_break_stays_in_tank(dim):
    a = 1.0
    dx = 0.05 if dim == 2 else 0.1
    t_end = 0.5 if dim == 2 else 0.4
    sim = taisph.Simulation(taisph.scenes.dam_break(dim=dim, dx=dx, t_end=t_end), precision="f32")
    sim.run()
    s = sim.snapshot()
    f = s["kind"] == 0
    x = s["x"][f]
    assert np.all(np.isfinite(x))
    assert x[:, 0].min() > 0 and x[:, 0].max() < 4 * a and x[:, -1].min() > 0
    if dim == 3:
        assert x[:, 1].min() > 0 and x[:, 1].max() < a
    # the surge front: Martin & Moyce (1952) give x/a = 2.56 at t sqrt(2 g / a) = 2.20 (t = 0.5)
    # and 2.11 at 1.83 (t = 0.41)
    front = x[:, 0].max() / a
    print(f"FIGURE dam break {dim}-D dx={dx} t={t_end}: front x/a = {front:.3f}")
    lo, hi = (2.3, 2.9) if dim == 2 else (1.8, 2.5)
    assert lo < front < hi, front
