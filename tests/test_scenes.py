"""The named scenes: registered, keyword-only, only the fields they need, and their physics against
analytic references (short runs at coarse resolution); TOML scene files."""
import inspect
import json
import math

import numpy as np
import pytest

import taisph
from taisph import TaisphError
from taisph.cli import main
from taisph.scenes import reference
from taisph.scenes import toml as scene_toml

NEW = ("taylor_green", "poiseuille", "sod_shock_tube", "elliptical_drop", "mixed_radius_rest",
       "drop_impact")


# ---------------------------------------------------------------- registry (no Taichi)
@pytest.mark.parametrize("name", sorted(taisph.scenes.SCENES))
def test_registered_keyword_only_with_a_line(name):
    fn = taisph.scenes.SCENES[name]
    params = inspect.signature(fn).parameters.values()
    assert all(p.kind == p.KEYWORD_ONLY for p in params), name
    assert len(taisph.scenes.describe(name)) > 20
    scene = fn()
    assert isinstance(scene, taisph.Scene) and scene.name == name
    a = scene.validate()  # the defaults are a valid scene
    assert np.all(np.isfinite(a["x"]))


def test_every_new_scene_is_listed(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in NEW:
        line = [ln for ln in out.splitlines() if ln.startswith(name)]
        assert line and len(line[0].split(None, 1)[1]) > 20


@pytest.mark.parametrize("name,kw,field", [
    ("taylor_green", dict(n=3), "n"), ("taylor_green", dict(re=-1), "re"),
    ("poiseuille", dict(nu=0), "nu"), ("poiseuille", dict(ny=2.5), "ny"),
    ("sod_shock_tube", dict(gamma=1.0), "gamma"), ("sod_shock_tube", dict(n=4), "n"),
    ("sod_shock_tube", dict(spacing_ratio=0.5), "spacing_ratio"),
    ("sod_shock_tube", dict(spacing_ratio=float("nan")), "spacing_ratio"),
    ("sod_shock_tube", dict(spacing_ratio=True), "spacing_ratio"),
    ("sod_shock_tube", dict(n=100, spacing_ratio=101), "spacing_ratio"),
    ("sod_shock_tube", dict(n=100, particles=450), "n"),
    ("sod_shock_tube", dict(particles=10), "particles"),
    ("elliptical_drop", dict(dx=0.6), "dx"), ("elliptical_drop", dict(c0=-1), "c0"),
    ("mixed_radius_rest", dict(dx=0.03), "dx"), ("mixed_radius_rest", dict(dim=1), "dim"),
    ("drop_impact", dict(dim=1), "dim"), ("drop_impact", dict(gap=0.0), "gap"),
    ("drop_impact", dict(drop_radius=0.6), "drop_radius"),
    ("taylor_green", dict(n="abc"), "n"), ("sod_shock_tube", dict(n=100.5), "n"),
    ("mixed_radius_rest", dict(ratio="2"), "ratio"), ("drop_impact", dict(v0="fast"), "v0"),
    ("elliptical_drop", dict(omega="x"), "omega"), ("poiseuille", dict(force="x"), "force"),
    ("taylor_green", dict(dim=3), "dim"), ("poiseuille", dict(dim=1), "dim"),
    ("sod_shock_tube", dict(dim=2), "dim"), ("elliptical_drop", dict(dim=3), "dim"),
    ("mixed_radius_rest", dict(h_pairing="avg"), "h_pairing"),
    ("mixed_radius_rest", dict(pressure_form="weak"), "pressure_form"),
    ("mixed_radius_rest", dict(relax=-1), "relax"),
    ("dam_break", dict(column_height=-1.0), "column_height"),
    ("dam_break", dict(column_height=0.01, dx=0.05), "column_height"),
    ("dam_break", dict(column_height=4.0, tank_height=3.0), "column_height"),
    ("dam_break", dict(tank_length=0.5), "tank_length"),
    ("dam_break", dict(alpha=-2.0), "alpha"), ("dam_break", dict(cell_masses="x"), "cell_masses"),
    ("elliptical_drop", dict(alpha=0.0), "alpha"), ("elliptical_drop", dict(alpha="3"), "alpha"),
    ("dam_break", dict(av_walls=True), "av_walls"), ("dam_break", dict(av_walls="off"), "av_walls"),
])
def test_bad_scene_keywords_name_the_field(name, kw, field):
    with pytest.raises(TaisphError, match=field):
        taisph.scenes.get(name, **kw)


def test_shifting_out_of_range_is_refused():
    with pytest.raises(TaisphError, match="shifting"):
        taisph.scenes.taylor_green(shifting=-0.1).validate()
    with pytest.raises(TaisphError, match="shifting"):
        taisph.scenes.taylor_green(shifting=3.0).validate()


# ---------------------------------------------------------------- reference solutions
def test_references_are_consistent():
    # Sod: Toro (2009), table 4.3, test 1: p* = 0.30313, u* = 0.92745
    ex = reference.sod_exact(np.array([0.0]), 0.2)
    assert ex["p_star"] == pytest.approx(0.30313, abs=2e-5)
    assert ex["u_star"] == pytest.approx(0.92745, abs=2e-5)
    # Poiseuille: at rest at t = 0, u_max = F L^2 / (8 nu) = 2.5e-5 m/s when steady
    y = np.array([0.5e-3])
    assert abs(reference.poiseuille_velocity(y, 0.0)[0]) < 1e-9
    assert reference.poiseuille_velocity(y, 50.0)[0] == pytest.approx(2.5e-5, rel=1e-9)
    # the drop keeps its area a b = R^2 and stretches
    a, b = reference.elliptical_drop_axes(0.0076, steps=2000)
    assert a * b == pytest.approx(1.0, rel=1e-9) and 1.8 < b < 2.1


def run(scene, **kw):
    sim = taisph.Simulation(scene, **kw)
    sim.run()
    snap = sim.snapshot()
    f = snap["kind"] == taisph.FLUID
    assert np.all(np.isfinite(snap["x"])) and np.all(np.isfinite(snap["v"]))
    return sim, snap, f


# ---------------------------------------------------------------- physics, short runs
def test_taylor_green_decay_rate():
    """The amplitude of the TG mode decays at 8 pi^2 nu (within 5 % at n = 32 over t = 0.4)."""
    scene = taisph.scenes.taylor_green(n=32, t_end=0.4)
    sim = taisph.Simulation(scene)
    assert set(sim.fields) >= {"drho"} and not {"e", "rad", "m", "vw"} & set(sim.fields)
    amps, times = [], []

    def amplitude(s):
        snap = s.snapshot()
        ref = reference.taylor_green_velocity(snap["x"], 0.0, nu=scene.nu)
        amps.append(np.sum(snap["v"] * ref) / np.sum(ref * ref))
        times.append(s.t)

    amplitude(sim)
    sim.run(every=0.1, callback=amplitude)
    rate = -np.polyfit(times, np.log(amps), 1)[0]
    exact = 8 * math.pi ** 2 * scene.nu
    assert abs(rate / exact - 1) < 0.05, (rate, exact)
    assert amps[-1] == pytest.approx(math.exp(-exact * 0.4), rel=0.03)


@pytest.mark.xfail(strict=True, raises=AssertionError, reason="plain WCSPH without shifting: the tensile instability "
                   "clumps the particles and the vortex decays far too fast (the reason the "
                   "scene turns shifting on); a scheme that fixes it makes this pass: then "
                   "drop the mark")
def test_taylor_green_without_shifting_decays_at_the_exact_rate():
    """The same decay as with shifting (within 5 % of exp(-8 pi^2 nu t) at n = 32, t = 0.4),
    asked of plain WCSPH. Known to fail: measured amplitude 0.555 of exact (issue 15)."""
    scene = taisph.scenes.taylor_green(n=32, t_end=0.4, shifting=0.0)
    sim, snap, _ = run(scene)
    ref = reference.taylor_green_velocity(snap["x"], 0.0, nu=scene.nu)
    amp = np.sum(snap["v"] * ref) / np.sum(ref * ref)
    exact = math.exp(-8 * math.pi ** 2 * scene.nu * 0.4)
    print(f"FIGURE Taylor-Green without shifting n=32 t=0.4: amplitude {amp / exact:.3f} of exact")
    assert amp == pytest.approx(exact, rel=0.05), amp / exact


def test_poiseuille_centreline_vs_series():
    scene = taisph.scenes.poiseuille(ny=20, t_end=0.3)
    sim, snap, f = run(scene)
    assert set(sim.fields) >= {"drho", "vw"} and not {"e", "rad", "m"} & set(sim.fields)
    y, u = snap["x"][f, 1], snap["v"][f, 0]
    ref = reference.poiseuille_velocity(y, sim.t, width=1e-3, nu=scene.nu, force=2e-4)
    centre = np.abs(y - 0.5e-3) < 0.75e-3 / 20
    assert abs(u[centre].mean() / ref[centre].mean() - 1) < 0.01
    assert np.linalg.norm(u - ref) / np.linalg.norm(ref) < 0.015
    assert 0 < y.min() and y.max() < 1e-3  # nobody enters a wall
    assert np.abs(snap["v"][f, 1]).max() < 1e-3 * ref.max()


def test_sod_shock_tube_vs_exact():
    scene = taisph.scenes.sod_shock_tube(n=200)
    sim, snap, _ = run(scene)
    assert set(sim.fields) >= {"e", "de", "rad", "m"} and not {"drho", "vw"} & set(sim.fields)
    assert sim.layout.m_field and sim.layout.rad_field  # two masses, variable radius
    one_mass = taisph.Simulation(taisph.scenes.sod_shock_tube(n=32, spacing_ratio=8.0))
    assert not one_mass.layout.m_field and one_mass.layout.rad_field  # a mass is a constant
    one_mass.close()
    x = snap["x"][:, 0]
    c = np.abs(x) < 0.5
    ex = reference.sod_exact(x[c], sim.t)
    dxi = snap["m"][c] / snap["rho"][c]
    l1 = np.sum(np.abs(snap["rho"][c] - ex["rho"]) * dxi)  # integral over [-0.5, 0.5]
    assert l1 < 0.012, l1
    plateau = (x > 0.05) & (x < 0.12)  # the left star state: the rarefaction's tail to the contact
    assert snap["p"][plateau].mean() == pytest.approx(ex["p_star"], rel=0.03)
    assert snap["v"][plateau, 0].mean() == pytest.approx(ex["u_star"], rel=0.03)
    # radii followed the density (eq. 8): the plateau's particles started left (rad = dx_L / 2 =
    # 1 / (2 n)) and grew by rho_L / rho*_L = 2.35 in the rarefaction
    grown = snap["rad"][plateau] / (0.5 / 200)
    assert grown.mean() == pytest.approx(1.0 / ex["star"].rho_left, rel=0.03)


def test_elliptical_drop_semi_axis():
    """The major semi-axis follows Monaghan's (1994) ODE within 2 % at dx = R/20."""
    scene = taisph.scenes.elliptical_drop(dx=0.05)
    sim = taisph.Simulation(scene)
    y0 = np.abs(sim.snapshot()["x"][:, 1]).max()  # the outermost lattice row, R - dx/2
    sim.run()
    snap = sim.snapshot()
    assert sim.n_wall == 0 and not {"vw", "e", "rad", "m"} & set(sim.fields)
    assert np.all(np.isfinite(snap["x"]))
    b = np.abs(snap["x"][:, 1]).max() * 1.0 / y0  # that row stretched, scaled to the surface
    a_ref, b_ref = reference.elliptical_drop_axes(sim.t, steps=2000)
    assert b == pytest.approx(b_ref, rel=0.02), (b, b_ref)
    assert np.linalg.norm(snap["v"], axis=1).max() < 1.5 * 100.0 * b_ref  # no blow-up


def test_elliptical_drop_kernel_spans_the_stretched_lattice():
    """Eq. (65) on the drop's lattice as the ODE stretches it to (a dx, b dx) at t = 0.0076 s: the
    scene's h keeps the gradient-consistency matrix near I (h = 1.693 dx: diag(1.003, 0.949)).
    The former h = 1.128 dx gave diag(1.187, 0.159), and the minor axis lagged by 11-15 %."""
    import math

    from taisph import kernels

    dx = 0.05
    scene = taisph.scenes.elliptical_drop(dx=dx)
    rad = float(scene.validate()["rad"][0])
    assert rad == pytest.approx(dx / math.sqrt(math.pi), rel=1e-12)
    a, b = reference.elliptical_drop_axes(scene.t_end, steps=2000)
    m = kernels.lattice_moment((a * dx, b * dx), scene.alpha * rad)
    assert np.abs(np.diag(m) - 1.0).max() < 0.06, m  # measured 0.051 (alpha = 2: 0.84)
    assert abs(m[0, 1]) < 1e-12
    # the unstretched lattice is near I for both h
    assert np.allclose(kernels.lattice_moment((dx, dx), 2.0 * rad), np.eye(2), atol=0.02)


def test_mixed_radius_tank_stays_at_rest():
    scene = taisph.scenes.mixed_radius_rest(dx=0.05, t_end=0.5)
    sim = taisph.Simulation(scene)
    assert sim.layout.rad_field and sim.layout.m_field and not sim.params.radvary
    x0 = sim.snapshot()["x"]
    sim.run()
    snap = sim.snapshot()
    f = snap["kind"] == taisph.FLUID
    x = snap["x"][f]
    fine = x0[f][:, 0] < 0.5
    depth, g = 1.0, 9.81
    p_ref = scene.rho0 * g * (depth - x[:, 1])
    # measured (t = 0.5 s): p error 0.0121, v_max 0.0136 sqrt(g H); the fine particles stay
    # 0.46 dx before x = 0.5 (they start 0.5 dx before it), the coarse ones 0.91 dx beyond it
    # (start: 1.0 dx). Without grade and eq. (81): 0.0265, 0.0453, the fine ones 0.91 dx past it;
    # issue 15: fine particles once crossed 2.5 dx into the coarse half
    assert np.linalg.norm(snap["p"][f] - p_ref) / np.linalg.norm(p_ref) < 0.016
    assert np.linalg.norm(snap["v"][f], axis=1).max() < 0.02 * math.sqrt(g * depth)
    # the halves do not mix and nobody enters a wall
    dx = 0.05
    assert x[fine, 0].max() < 0.5 - 0.3 * dx and x[~fine, 0].min() > 0.5 + 0.8 * dx, (
        (x[fine, 0].max() - 0.5) / dx, (x[~fine, 0].min() - 0.5) / dx)
    assert x[:, 0].min() > 0 and x[:, 0].max() < 1.0 and x[:, 1].min() > 0


def test_mixed_radius_tank_holds_still_issue15_bounds():
    """The drift of the 1:2 tank by t = 1 s at dx = 0.05, bounds just above what the scene's
    fixes give (h = 1.215 dx for both radii, cell masses, eq. (58), walls on the lattice of the
    fluid they face, 30 relaxation sweeps, radii graded over 3 coarse spacings before the jump
    and 2 sweeps of the zeroth-order correction, eq. (81): measured p95 0.348 dx, max 0.565 dx,
    v_max 4.72e-4 c0; without the last two (grade=0, kernel_sum_correction=0) 0.686, 1.51,
    0.00179, and the scene before all of them 1.48, 2.37, 0.00262: both fail all three). Issue
    15's targets (p95 <= 0.25, max <= 0.5, v_max <= 1e-3): v_max is met, the drift is not
    (docs/validation/mixed_radius_issue15.md)."""
    dx = 0.05
    sim = taisph.Simulation(taisph.scenes.mixed_radius_rest(dx=dx, t_end=1.0))
    s0 = sim.snapshot()
    sim.run()
    s = sim.snapshot()
    f = s["kind"] == taisph.FLUID
    d = np.linalg.norm(s["x"][f] - s0["x"][f], axis=1) / dx
    v = np.linalg.norm(s["v"][f], axis=1).max() / sim.params.c0
    print(f"FIGURE mixed rest dx={dx}: p95 {np.percentile(d, 95):.3g} dx, max {d.max():.3g} dx, "
          f"v_max {v:.3g} c0")
    assert np.percentile(d, 95) <= 0.40 and d.max() <= 0.65 and v <= 6.0e-4, (
        np.percentile(d, 95), d.max(), v)


def test_drop_impact_stays_in_tank_and_falls_freely():
    scene = taisph.scenes.drop_impact(dx=0.025, t_end=0.12)
    sim = taisph.Simulation(scene)
    assert not {"e", "rad", "m", "vw"} & set(sim.fields)
    snap0 = sim.snapshot()
    drop = (snap0["kind"] == taisph.FLUID) & (snap0["x"][:, 1] > 0.4 + 0.05)  # above the pool
    y0 = snap0["x"][drop, 1].mean()
    assert y0 == pytest.approx(0.6, abs=1e-3)
    t_free = 0.02  # before the drop touches the pool (gap 0.1 at 2 m/s: t ~ 0.045)
    sim.run(t_free)
    y = sim.snapshot()["x"][drop, 1].mean()
    assert y == pytest.approx(y0 - 2.0 * t_free - 0.5 * 9.81 * t_free ** 2, abs=2e-3)
    sim.run()
    snap = sim.snapshot()
    f = snap["kind"] == taisph.FLUID
    x = snap["x"][f]
    assert np.all(np.isfinite(x))
    assert x[:, 0].min() > 0 and x[:, 0].max() < 1.0 and x[:, 1].min() > 0
    # the drop has entered the pool: its centre is below the initial surface
    assert snap["x"][drop, 1].mean() < 0.4 + 0.05


# ---------------------------------------------------------------- TOML scene files
def test_toml_base_scene_with_overrides(tmp_path):
    path = tmp_path / "tank.toml"
    path.write_text('base = "hydrostatic_tank"\n[parameters]\ndx = 0.1\nkernel = "wendland"\n'
                    't_end = 0.3\n')
    scene = scene_toml.load(path)
    ref = taisph.scenes.hydrostatic_tank(dx=0.1, kernel="wendland", t_end=0.3)
    assert scene.parameters() == ref.parameters()
    np.testing.assert_array_equal(scene.arrays()["x"], ref.arrays()["x"])
    assert scene_toml.load(path, overrides={"dx": 0.05}).n_particles == \
        taisph.scenes.hydrostatic_tank(dx=0.05).n_particles


EXPLICIT = """
[scene]
dim = 2
rho0 = 1000.0
c0 = 30.0
gravity = [0.0, -9.81]
domain = [[-0.5, -0.5], [2.5, 3.0]]
delta = 0.1
t_end = 0.05
[[block]]
name = "column"
lo = [0.0, 0.0]
hi = [0.5, 1.0]
dx = 0.1
hydrostatic_surface = 1.0
[[wall_box]]
lo = [0.0, 0.0]
hi = [2.0, 1.5]
dx = 0.1
layers = 3
"""


def test_toml_explicit_scene_runs_from_the_command_line(tmp_path):
    path = tmp_path / "column.toml"
    path.write_text(EXPLICIT)
    scene = scene_toml.load(path)
    assert scene.c0 == 30.0 and scene.gravity == (0.0, -9.81) and scene.name == "column"
    a = scene.validate()
    assert int(np.sum(a["kind"] == 0)) == 50
    out = tmp_path / "out"
    rc = main(["run", str(path), "--out", str(out), "--quiet", "--every", "0.025",
               "--set", "c0=40.0", "--precision", "f32"])
    assert rc == 0
    info = json.loads((out / "run.json").read_text())
    assert info["parameters"]["c0"] == 40.0 and info["particles"]["fluid"] == 50
    assert len(list((out / "snapshots").glob("*.npz"))) == 3


@pytest.mark.parametrize("text,needle", [
    ('base = "dam_brake"\n', "dam_brake"),
    ('base = "dam_break"\n[parameters]\ndxx = 0.1\n', "dxx"),
    ('base = "dam_break"\n[parameters]\ndx = "fine"\n', "dx"),
    ('base = "dam_break"\n[parameters]\ndx = -0.1\n', "dx"),
    ('base = "dam_break"\n[parameters]\nkernel = "gauss"\n', "kernel"),
    ('basis = "dam_break"\n', "basis"),
    ('[scene]\ndim = 2\n', "particles"),
    ('[scene]\ndim = 2\nrho = 3\n[[block]]\nlo=[0,0]\nhi=[1,1]\ndx=0.1\n', "rho"),
    ('[scene]\ndim = 2\n[[block]]\nlo=[0,0]\nhi=[1,1]\n', "dx"),
    ('[scene]\ndim = 2\n[[block]]\nlo=[0,0]\nhi=[1,1]\ndx=0.1\ncolour="red"\n', "colour"),
    ('[scene]\ndim = 2\n[[block]]\nlo=[0,0,0]\nhi=[1,1]\ndx=0.1\n', "lo"),
    ('[scene]\ndim = 2\nenergy = "yes"\n[[block]]\nlo=[0,0]\nhi=[1,1]\ndx=0.1\n', "energy"),
    ('[scene\n', "TOML"),
])
def test_toml_errors_name_the_key(text, needle):
    with pytest.raises(TaisphError, match=needle):
        scene_toml.loads(text, source="bad.toml").validate()


def test_toml_bad_file_from_the_command_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('base = "dam_break"\n[parameters]\nspeed = 3\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "speed" in err and len(err.splitlines()) == 1
    assert main(["run", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "missing.toml" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted((scene_toml.Path(__file__).resolve().parent.parent
                                         / "demos" / "scenes").glob("*.toml")), ids=lambda p: p.stem)
def test_example_scene_files_are_valid(path):
    scene = scene_toml.load(path)
    a = scene.validate()
    assert np.sum(a["kind"] == taisph.FLUID) > 100


@pytest.mark.parametrize("name", NEW)
def test_a_wrong_value_for_any_keyword_is_a_taisph_error(name):
    """Every keyword of the new scenes refuses a nonsense value with a TaisphError naming it
    (never a bare ValueError/TypeError from deep inside)."""
    unnamed = []
    for key in taisph.scenes.scene_parameters(name):
        for value in ("abc", float("nan")):
            with pytest.raises(TaisphError) as info:
                taisph.scenes.get(name, **{key: value}).validate()
            if key not in str(info.value):
                unnamed.append((key, value, str(info.value)))
    assert not unnamed, unnamed


def _interface_balance(**kw):
    """|a| / g (a includes gravity: 0 at rest) after one step of the 1:2 tank, for the fluid
    particles within 2 coarse spacings of the interface and below the top 2 coarse rows."""
    dx = 0.05
    kw.setdefault("relax", 0)  # the plain lattices, the sharp jump, no correction (eq. (81))
    kw.setdefault("grade", 0.0)
    kw.setdefault("kernel_sum_correction", 0)
    sim = taisph.Simulation(taisph.scenes.mixed_radius_rest(dx=dx, **kw))
    sim.run(steps=1)
    s = sim.snapshot()
    f = s["kind"] == taisph.FLUID
    x = s["x"][f]
    near = (np.abs(x[:, 0] - 0.5) < 4 * dx) & (x[:, 1] < 1.0 - 4 * dx)
    return np.linalg.norm(s["a"][f][near], axis=1) / 9.81


def test_static_force_balance_at_a_resolution_jump():
    """eq. (5) against eq. (62) at t = 0 (issue 15): at the 1:2 interface sum_j V_j grad W_ij
    != 0, so the symmetric form turns the hydrostatic pressure into a net force of the order of
    g there (measured max 3.2 g); the difference form removes it (measured 0.10 g)."""
    sym, diff = _interface_balance(), _interface_balance(pressure_form="difference")
    print(f"FIGURE interface |a|/g at t=0: symmetric max {sym.max():.3g} p95 "
          f"{np.percentile(sym, 95):.3g}; difference max {diff.max():.3g} p95 "
          f"{np.percentile(diff, 95):.3g}")
    assert sym.max() > 1.0, sym.max()
    assert diff.max() < 0.2, diff.max()


def test_dam_break_column_height_alpha_and_cell_masses():
    """The Lobovsky / Buchner column (H high, 2H wide) and the tank's h and masses (eqs. (57),
    (58)) as dam_break keywords; the defaults keep the Martin & Moyce scene (a x 2a, h = 1.128 dx,
    one mass)."""
    dx, H = 0.03, 0.3
    s = taisph.scenes.dam_break(a=2 * H, column_height=H, tank_length=5.366 * H, dx=dx,
                                alpha=2.1535, cell_masses=True)
    arr = s.validate()
    f = arr["kind"] == taisph.FLUID
    x = arr["x"][f]
    assert x[:, 1].max() + 0.5 * dx == pytest.approx(H) and x[:, 0].max() + 0.5 * dx == pytest.approx(2 * H)
    assert s.c0 == pytest.approx(10 * np.sqrt(2 * 9.81 * H)) and s.alpha == 2.1535
    rho_h = taisph.hydrostatic_density(s, H)
    assert np.allclose(arr["m"][f], rho_h(x) * dx * dx, rtol=1e-12)  # eq. (58)
    d = taisph.scenes.dam_break(dx=0.1)
    a = d.validate()
    fd = a["kind"] == taisph.FLUID
    assert d.alpha == 2.0 and a["x"][fd, 1].max() + 0.05 == pytest.approx(2.0)
    assert np.ptp(a["m"][fd]) == 0.0  # one mass, eq. (47)
