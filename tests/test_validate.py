"""``taisph validate``: the quick sweep writes its files and every case meets its reference.

Each case runs its coarse, shortened (quick) setting; a case whose scene is not in
``taisph.scenes`` is skipped with the message of the runner. The bounds are physical: what a
coarse WCSPH run must reach against the exact solution or the experiment.
"""
import csv
import math

import numpy as np
import pytest

from taisph.cli import main
from taisph.errors import TaisphError
from taisph.validate import CASES, run_one

# the dam break's front against Martin & Moyce with the gate delay T + 0.175 (Lethe): measured
# 0.0080 at the quick setting (0.079 raw at the coarse full run, 0.0191 shifted)
FRONT_MM_SHIFTED_QUICK = 0.012

# case -> {metric: upper bound at the quick (coarse) setting}
QUICK_BOUNDS = {
    # at rest (h = 1.215 dx, cell masses, the gradient correction: eqs. (57), (58), (77)-(79));
    # measured p_l2 0.00140, p_l2_wc 0.00081 (eq. (80)), p_linf 0.0034, p_l2_end 0.0016, drift
    # 0.020 dx, p95 0.0049 dx, sinking -3e-4 dx, v_max 0.00036; without the correction
    # (gradient_correction=False) p_l2 0.0047, p_l2_wc 0.0036, p_linf 0.0087, p_l2_end 0.0053,
    # drift 0.019 dx, p95 0.0037 dx, v_max 0.00039 (h = 1.128 dx and one mass: 0.38, 0.33 dx)
    "hydrostatic_tank": {"p_l2": 0.0016, "p_l2_wc": 0.001, "p_linf": 0.004, "p_l2_end": 0.0019,
                         "drift_dx": 0.03, "disp_p95_dx": 0.006, "sinking_dx": 0.005,
                         "v_max": 0.0006},
    # WCSPH fronts run ahead of Martin & Moyce's (their gate took time to lift); KO is closer
    "dam_break": {"front_mm": 0.15, "front_ko": 0.10, "front_mm_shifted": FRONT_MM_SHIFTED_QUICK},
    # Lobovsky et al. (2014), 2-D, coarse (H/20): measured impulse errors 0.461 (sensor 1) and
    # 0.473 (sensor 3), rise 0.49 / 0.38 late, windowed peaks 0.23 / 0.15 off, raw peaks (acoustic
    # spikes) 1.01 / 1.28 off, the surge at the wall at t sqrt(g/H) = 2.94 (the record: 2.43)
    "dam_break_pressure": {"p1_impulse_err": 0.5, "p3_impulse_err": 0.5, "p1_rise_err": 0.55,
                           "p3_rise_err": 0.45, "p1_peak_avg_err": 0.27, "p3_peak_avg_err": 0.18,
                           "p1_peak_err": 1.2, "p3_peak_err": 1.5, "front_arrival": 3.0},
    "taylor_green": {"u_l2": 0.05, "u_linf": 0.1, "decay_rate_err": 0.1},
    "poiseuille": {"v_l2": 0.03, "v_linf": 0.05, "v_peak_err": 0.05},
    # measured (h = dx, alpha_Pi = beta_Pi = 0.5, the spacings matched in the star region):
    # rho 0.0064, u 0.0174, p 0.0056, shock 0.0020, contact 0.0081 (the density's crossing: with
    # the masses' jump it lies half a spacing off), interface 0.00225, drift 4.2e-6; with one mass
    # (`equal_mass`) 0.0066, 0.0200, 0.0068, 0.00045, 0.0032, 0.00189, 7.6e-6; the defaults before
    # issue 15 gave 0.0104, 0.048, 0.0118, 0.0023, 0.0032 (one mass, h = 1.2 dx, alpha_Pi 1, beta_Pi 2)
    "sod": {"rho_l1": 0.0070, "u_l1": 0.019, "p_l1": 0.0062, "shock_err": 0.0023, "contact_err": 0.009,
            "interface_err": 0.0026, "energy_drift": 5e-6},
    # h = 1.693 dx (DROP_ALPHA, eq. (65)): measured a_err 0.0078, b_err 0.0119, area_err 0.0041,
    # b_extent_err 0.0125 (h = 1.128 dx before: a_err 0.153, b_err 0.0030, area_err 0.157)
    "elliptical_drop": {"a_err": 0.0095, "b_err": 0.014, "axes_err": 0.014, "area_err": 0.006,
                        "b_extent_err": 0.015},
    # ratio 2, coarse (dx = 0.05, t = 0.5 s), the displacement in fine spacings: measured p95
    # 0.183, max 0.357, v_max 0.00096, rho_drift 0.0003 (the scene's issue-15 defaults: h = 1.215
    # dx, cell masses, coarse walls, relax=30, radii graded over 3 coarse spacings, 2 sweeps of
    # eq. (81)); without the last two (grade=0, kernel_sum_correction=0) 0.361, 1.39, 0.0032,
    # 0.0003, and the scene before all of them (also alpha=2.0, cell_masses=False,
    # coarse_walls=False, relax=0) 0.879, 1.90, 0.0034, 0.0009: both fail.
    "mixed_radius_rest": {"v_max": 0.0012, "rho_drift": 0.001, "drift_p95_dx": 0.22,
                          "drift_dx": 0.42},
    # ratio 4, coarse (dx = 0.03125, t = 0.5 s): measured p95 0.409, max 0.706, v_max 0.00104,
    # rho_drift 0.00038; without grade and eq. (81) 1.40, 3.83, 0.0109, 0.0015; before issue 15
    # 2.13, 5.58, 0.0059, 0.0016
    "mixed_radius_rest_4": {"v_max": 0.0013, "rho_drift": 0.001, "drift_p95_dx": 0.5,
                            "drift_dx": 0.85},
}


@pytest.mark.parametrize("name", list(CASES))
def test_quick_case_meets_its_reference(name):
    row, plot = run_one(CASES[name], "coarse", quick=True, precision="f64")
    if row["status"].startswith("skipped"):
        pytest.skip(row["status"])
    assert row["status"] == "ok", row["status"]
    for metric, bound in QUICK_BOUNDS[name].items():
        assert math.isfinite(row[metric]) and row[metric] < bound, (metric, row[metric], bound)
    assert row["steps"] > 0 and row["wall_seconds"] > row["compile_seconds"] >= 0
    assert row["particle_steps_per_second"] > 0
    assert plot  # something to draw against the reference
    if name == "elliptical_drop":
        assert_outline_fills_the_ellipse(plot, row["dx"])


def assert_outline_fills_the_ellipse(plot, dx):
    """The drop's particles at t_end against the ODE's ellipse (the outline plot's data, in units
    of R0 = 1): in each of 36 sectors the outermost particle's elliptical radius
    sqrt(x^2/a^2 + y^2/b^2) lies within 1.5 dx inside and 0.5 dx outside the ellipse. Measured
    at the quick coarse setting: 0.961-0.993 (dx = 0.05); the former h = 1.128 dx left the outline
    10 % too wide across (max|x| 0.569 against 0.514)."""
    o, a, b = plot["outline"], plot["a_end"], plot["b_end"]
    r = np.hypot(o[:, 0] / a, o[:, 1] / b)
    th = np.arctan2(o[:, 1] / b, o[:, 0] / a)
    edges = np.linspace(-np.pi, np.pi, 37)
    outer = np.array([r[(th >= lo) & (th < hi)].max() for lo, hi in zip(edges[:-1], edges[1:])])
    assert (outer > 1 - 1.5 * dx).all() and (outer < 1 + 0.5 * dx).all(), outer.round(3)


@pytest.mark.parametrize("dx", [0.05, 0.025, 0.0125])
def test_elliptical_drop_metrics_read_zero_on_the_exact_map(dx):
    """The case's own observe/evaluate on the t = 0 lattice moved by the incompressible solution,
    x = a(t) X, y = b(t) Y, v = (-A x, A y) (eq. (53)): every metric is zero, so what a run
    reports is the dynamics, not the lattice or the estimate. (The former b_extent_err,
    (max|y| + dx/2) / R0, read 0.034 / 0.016 / 0.009 here.)"""
    import types

    import taisph
    from taisph.validate import exact

    case = CASES["elliptical_drop"]
    s0 = taisph.scenes.elliptical_drop(dx=dx).validate()
    n = len(s0["x"])
    times = np.linspace(0.0, case.t_end, 21)
    ode = exact.elliptical_drop(times, A0=100.0)

    def state(i):
        x = s0["x"] * np.array([ode["a"][i], ode["b"][i]])
        v = np.stack([-ode["A"][i] * x[:, 0], ode["A"][i] * x[:, 1]], axis=1)
        snap = {"x": x, "v": v, "m": s0["m"] * np.ones(n), "kind": np.zeros(n, np.int8),
                "rad": s0["rad"], "rho": np.full(n, 1000.0)}
        return types.SimpleNamespace(t=float(times[i]), snapshot=lambda: snap,
                                     scene=types.SimpleNamespace(dim=2))

    samples = [case.observe(state(i)) for i in range(len(times))]
    m, _ = case.evaluate(state(len(times) - 1), samples)
    for metric in ("a_err", "b_err", "area_err", "b_extent_err", "axes_err"):
        assert m[metric] < 1e-9, (metric, m[metric])


# case -> (t_end, three spacings, {metric: the least observed order of each halving}); the
# orders measured (f64, 2026-12-21) are in the comments; the bounds sit below them.
ORDERS = {
    # against eq. (80), the Tait water's own hydrostatics (p_l2 against rho0 g (H - y) stops at
    # 0.0010, the compressibility: 0.38, 0.07); dx 0.05 / 0.025 / 0.0125 at t = 0.3:
    # p_l2_wc 8.7e-4, 3.2e-4, 1.5e-4 (orders 1.45, 1.05), disp_p95_dx 4.0e-3, 2.0e-3, 1.0e-3
    # (1.02, 0.96)
    "hydrostatic_tank": (0.3, (0.05, 0.025, 0.0125), {"p_l2_wc": 0.9, "disp_p95_dx": 0.8}),
    # n = 16, 32, 64 at t = 0.5: u_l2 0.0560, 0.0147, 0.0054 (orders 1.93, 1.44)
    "taylor_green": (0.5, (1 / 16, 1 / 32, 1 / 64), {"u_l2": 1.2}),
    # 10, 20, 40 particles across at t = 0.5 s: v_l2 0.0181, 0.0047, 0.0013 (1.94, 1.86),
    # v_linf 0.0227, 0.0070, 0.0024 (1.70, 1.55)
    "poiseuille": (0.5, (1e-4, 5e-5, 2.5e-5), {"v_l2": 1.6, "v_linf": 1.3}),
}


@pytest.mark.parametrize("name", list(ORDERS))
def test_smooth_case_converges_over_three_resolutions(name):
    """Issue 15: the error of a smooth case against its exact solution falls at every halving
    of dx, at an observed order of about one or more (Sod's is tests/test_conduction.py)."""
    import copy

    t_end, spacings, least = ORDERS[name]
    case = copy.copy(CASES[name])
    case.resolutions = {f"dx{k}": dx for k, dx in enumerate(spacings)}
    rows = [run_one(case, res, t_end=t_end)[0] for res in case.resolutions]
    assert all(r["status"] == "ok" for r in rows), [r["status"] for r in rows]
    for metric, bound in least.items():
        e = [r[metric] for r in rows]
        orders = [math.log(e[k] / e[k + 1]) / math.log(spacings[k] / spacings[k + 1])
                  for k in range(2)]
        print(f"FIGURE {name} {metric} {[f'{v:.3g}' for v in e]}: orders "
              f"{[round(o, 2) for o in orders]}")
        assert min(orders) > bound, (metric, e, orders)


def test_validate_command_writes_table_and_files(tmp_path, capsys):
    out = tmp_path / "val"
    rc = main(["validate", "hydrostatic_tank", "dam_break", "--quick", "--out", str(out), "--quiet"])
    assert rc == 0
    for f in ("results.csv", "speed_vs_error.png", "report.md", "hydrostatic_tank.png", "dam_break.png"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [r["case"] for r in rows] == ["hydrostatic_tank", "dam_break"]
    for r in rows:
        for col in ("dim", "dx", "particles", "kernel", "precision", "steps", "wall_seconds",
                    "compile_seconds", "particle_steps_per_second", "primary_error"):
            assert r[col] != "", col
        assert float(r["primary_error"]) == float(r[r["primary_metric"]])
    text = capsys.readouterr().out
    assert "hydrostatic_tank" in text and "p_l2" in text
    report = (out / "report.md").read_text()
    assert "speed_vs_error.png" in report and "Martin & Moyce" in report
    assert (out / "speed_vs_error.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv,needle", [
    (["validate", "--resolutions", "coarse,ultra"], "--resolutions 'ultra'"),
    (["validate", "--precision", "f16"], "--precision 'f16'"),
    (["validate", "--kernel", "gauss"], "--kernel 'gauss'"),
    (["validate", "no_such_case"], "case='no_such_case'"),
    (["validate", "sod:no_such_variant"], "variant='sod:no_such_variant'"),
    (["validate", "no_such_case:default"], "case='no_such_case'"),
    (["validate", ":conduction"], "case=':conduction'"),
    (["validate", "sod", "--set", "spacing_ratio=0"], "spacing_ratio=0"),
    (["validate", "sod", "--set", "half_length=x"], "half_length='x'"),
    (["validate", "sod", "--set", "p_right=-1"], "p_right=-1"),
])
def test_validate_bad_arguments(tmp_path, capsys, argv, needle):
    rc = main(argv + ["--out", str(tmp_path / "x"), "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err
    assert needle in err and ("allowed" in err or "one of" in err), err


# variant -> the quick bounds of its case that the variant (the scheme before the fix) breaks:
# each fix's bounds are measured to fail without it (figures in QUICK_BOUNDS' comments)
OLD_SCHEME_FAILS = {
    ("hydrostatic_tank", "plain_gradient"): ("p_l2", "p_l2_wc", "p_linf"),
    ("mixed_radius_rest", "sharp"): ("v_max", "drift_p95_dx", "drift_dx"),
    ("mixed_radius_rest_4", "sharp"): ("v_max", "drift_p95_dx", "drift_dx"),
    ("elliptical_drop", "narrow_kernel"): ("a_err", "area_err", "axes_err"),
    ("sod", "equal_mass"): ("u_l1", "p_l1", "energy_drift"),
}


@pytest.mark.parametrize("name,variant", list(OLD_SCHEME_FAILS), ids=lambda v: str(v))
def test_quick_bounds_fail_without_the_fix(name, variant):
    """The quick bounds discriminate: the variant that undoes a case's fix (the plain kernel
    gradient; the sharp, uncorrected radius jump; the drop's former narrow kernel; Sod's one
    mass, its thin half 8 times coarser) runs and
    breaks the bounds the default meets."""
    row, plot = run_one(CASES[name], "coarse", quick=True, precision="f64", variant=variant)
    assert row["status"] == "ok" and row["variant"] == variant, row["status"]
    for metric in OLD_SCHEME_FAILS[(name, variant)]:
        assert row[metric] > QUICK_BOUNDS[name][metric], (metric, row[metric])
    if name == "elliptical_drop":  # measured: 10 % too wide across (sector maxima up to 1.104)
        with pytest.raises(AssertionError):
            assert_outline_fills_the_ellipse(plot, row["dx"])


def test_variants_are_selected_by_name_and_change_the_scene():
    """``CASE`` is its default scheme, ``--variants`` adds the case's variants, ``CASE:NAME``
    picks one; every declared variant builds a scene other than the default's (its keywords
    take effect) and names what it changes."""
    from taisph.validate import DEFAULT, select

    assert select() == [(n, DEFAULT) for n in CASES]
    assert select(["sod"]) == [("sod", DEFAULT)]
    assert select(["sod"], variants=True) == [("sod", DEFAULT)] + [("sod", v) for v in CASES["sod"].variants]
    assert select(["sod:conduction", "sod:conduction", "sod"]) == [("sod", "conduction"), ("sod", DEFAULT)]
    every = select(variants=True)
    assert sum(len(c.variants) for c in CASES.values()) + len(CASES) == len(every)
    assert sum(1 for c in CASES.values() if c.variants) >= 6
    for name, case in CASES.items():
        dx = case.resolutions["coarse"]
        base = case.build(dx).validate()
        for v, var in case.variants.items():
            assert var.about and set(var.resolutions or case.resolutions) <= set(case.resolutions)
            scene = case.build(dx, **var.overrides)
            arrays = scene.validate()
            default = case.build(dx)
            fields = [k for k in var.overrides if hasattr(scene, k)]
            for k in fields:  # each Scene field a variant sets takes effect
                assert getattr(scene, k) != getattr(default, k), f"{name}:{v}: {k}"
            if not fields:  # scene keywords only: the particles differ
                assert any(arrays[k].shape != base[k].shape or not np.array_equal(arrays[k], base[k])
                           for k in base if isinstance(base[k], np.ndarray) and k in arrays), \
                    f"{name}:{v} builds the default scene"


def test_variant_rows_keep_their_own_orders_and_table(tmp_path):
    """Orders are taken within one variant (never between a variant and the default), and the
    report puts each variant beside the default with its speed ratio."""
    from taisph.validate.report import write_report
    from taisph.validate.runner import add_orders

    def row(variant, res, dx, err, speed, wall=2.0, status="ok"):
        return {"case": "sod", "variant": variant, "status": status, "resolution": res, "dx": dx,
                "kernel": "cubic", "precision": "f64", "primary_metric": "rho_l1",
                "primary_error": err, "rho_l1": err, "particles": int(1 / dx), "steps": 10,
                "wall_seconds": wall, "compile_seconds": 1.0, "particle_steps_per_second": speed}

    rows = [row("conduction", "coarse", 0.01, 0.004, 5e4, 3.0),
            row("conduction", "medium", 0.005, 0.001, 5e4, 8.0),
            row("default", "coarse", 0.01, 0.008, 1e5), row("default", "medium", 0.005, 0.004, 1e5),
            row("harmonic_h", "coarse", 0.01, float("nan"), 0.0, status="diverged: at t = 0.1")]
    add_orders(rows)
    assert rows[3]["order_rho_l1"] == pytest.approx(1.0) and rows[1]["order_rho_l1"] == pytest.approx(2.0)
    assert "order_rho_l1" not in rows[0] and "order_rho_l1" not in rows[2]
    write_report(rows, {}, tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert "`taisph validate sod:NAME`" in report and "artificial conductivity" in report
    table = [ln for ln in report.splitlines() if ln.startswith(("| default |", "| conduction |",
                                                                "| harmonic_h |"))]
    assert table[0].startswith("| default | coarse") and len(table) == 5  # the default first
    line = next(ln for ln in table if ln.startswith("| conduction | medium"))
    # speed 5e4 / 1e5, wall 8 / 2, rho_l1 0.001, order 2
    assert "| 0.5 | 8 | 4 | 0.001 |" in line and line.endswith("| 2 |"), line
    assert "| harmonic_h | coarse |" in table[-1] and "diverged" in table[-1], table[-1]
    assert list(csv.DictReader(open(tmp_path / "results.csv")))[0]["variant"] == "conduction"
    # taisph validate --report DIR draws the same report again from results.csv
    from taisph.validate.report import redraw_report

    (tmp_path / "speed_vs_error.png").unlink()
    results = tmp_path / "results.csv"
    before = (results.read_bytes(), results.stat().st_mtime_ns)
    assert main(["validate", "--report", str(tmp_path)]) == 0
    assert (tmp_path / "report.md").read_text() == report
    assert (results.read_bytes(), results.stat().st_mtime_ns) == before  # read, not written
    assert (tmp_path / "speed_vs_error.png").is_file()
    with pytest.raises(TaisphError, match="--report"):
        redraw_report(tmp_path / "nothing_here")


def test_validate_list_and_a_variant_outside_the_sweeps_resolutions(tmp_path, capsys):
    """``--list CASE`` prints that case's variants with the keywords each sets, runs nothing and
    needs no --out; a variant limited to resolutions the sweep does not ask for is said to be
    skipped (a row under "Not run"), not silently dropped."""
    assert main(["validate", "--list", "sod"]) == 0
    out = capsys.readouterr().out
    assert "sod:conduction" in out and "[conduction=0.1]" in out and "mixed_radius" not in out
    assert main(["validate", "mixed_radius_rest_4:sharp", "--resolutions", "fine", "--out",
                 str(tmp_path), "--quiet"]) == 0
    assert "runs at coarse, medium only (asked: fine)" in (tmp_path / "report.md").read_text()
    assert main(["validate", "sod"]) == 2 and "--out is required" in capsys.readouterr().err
