"""The sweep: run each case at each resolution, kernel and precision, time it, measure it.

One row per run, with the columns of :data:`BASE_COLUMNS`, the case's error metrics and, for each
metric, the observed convergence order against the next coarser resolution of the same case,
kernel and precision (``order_<metric>``).
"""
from __future__ import annotations

import csv
import math
import time


from ..errors import SimulationDiverged, TaisphError, bad
from .cases import CASES, DEFAULT, SceneMissing, select
from .metrics import observed_order

RESOLUTIONS = ("coarse", "medium", "fine")
PRECISIONS = ("f32", "f64")
KERNELS = ("cubic", "wendland")

BASE_COLUMNS = ["case", "variant", "status", "dim", "resolution", "dx", "particles", "fluid_particles",
                "kernel", "precision", "t_end", "steps", "wall_seconds", "compile_seconds",
                "particle_steps_per_second", "primary_metric", "primary_error"]


def run_one(case, resolution: str, *, kernel: str | None = None, precision: str = "f64",
            quick: bool = False, arch: str = "cpu", scene_overrides: dict | None = None,
            t_end: float | None = None, variant: str = DEFAULT):
    """Run one case at one setting. ``kernel`` None keeps the scene's own kernel; ``t_end``
    overrides the case's end time; ``variant`` names one of ``case.variants`` (its scene
    keywords first, ``scene_overrides`` over them).
    Returns (row, plot data or None)."""
    from .. import Simulation

    if resolution not in case.resolutions:
        raise bad("resolution", resolution, f"one of {list(case.resolutions)}")
    dx = case.resolutions[resolution]
    row = {"case": case.name, "variant": variant, "dim": case.dim, "resolution": resolution, "dx": dx,
           "kernel": kernel or "default", "precision": precision, "primary_metric": case.primary}
    overrides = dict(case.variant(variant).overrides)
    overrides.update(scene_overrides or {})
    kernel = kernel if kernel is not None else overrides.get("kernel")
    overrides.pop("kernel", None)
    try:
        scene = case.build(dx, kernel=kernel, **overrides)
    except SceneMissing as exc:
        row["status"] = f"skipped: {exc}"
        return row, None
    t_end = case.run_t_end(scene, quick) if t_end is None else float(t_end)
    row["t_end"] = t_end
    row["kernel"] = scene.kernel
    wall0 = time.perf_counter()
    try:
        sim = Simulation(scene, arch=arch, precision=precision)
    except TaisphError as exc:  # e.g. refused by the pre-flight check: report it, run the rest
        row["status"] = f"refused: {exc}"
        return row, None
    row.update(dim=scene.dim, particles=sim.n, fluid_particles=sim.n_fluid)
    samples = [case.observe(sim)]
    status = "ok"
    try:
        sim.run(t_end, every=case.every, callback=(lambda s: samples.append(case.observe(s)))
                if case.every else None)
        if abs(samples[-1]["t"] - sim.t) > 1e-12 * max(1.0, sim.t):
            samples.append(case.observe(sim))
    except SimulationDiverged as exc:
        status = f"diverged: {exc}"
    wall = time.perf_counter() - wall0
    timing = sim.timing()
    stepping = float(timing.get("stepping_seconds", 0.0))
    row.update(status=status, steps=sim.step_count, wall_seconds=wall,
               compile_seconds=timing["compile_seconds"],
               particle_steps_per_second=sim.n * sim.step_count / stepping if stepping > 0 else float("nan"))
    plot = None
    if status == "ok":
        m, plot = case.evaluate(sim, samples)
        row.update(m)
        row["primary_error"] = m[case.primary]
    sim.close()
    return row, plot


def add_orders(rows: list[dict]) -> None:
    """order_<metric> between successive resolutions (coarse -> medium -> fine) of each group."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["case"], r.get("variant", DEFAULT), r.get("kernel"), r.get("precision")),
                          []).append(r)
    for members in groups.values():
        ok = sorted((r for r in members if r.get("status") == "ok"), key=lambda r: -r["dx"])
        case = CASES[ok[0]["case"]] if ok else None
        for prev, cur in zip(ok, ok[1:]):
            for metric in case.metrics:
                if metric in case.not_errors:
                    continue
                if metric in prev and metric in cur:
                    cur[f"order_{metric}"] = observed_order(prev["dx"], prev[metric], cur["dx"], cur[metric])


def columns(rows: list[dict]) -> list[str]:
    cols = list(BASE_COLUMNS)
    seen = set(cols)
    for r in rows:
        case = CASES.get(r["case"])
        for m in (case.metrics if case else []):
            for c in ((m,) if m in case.not_errors else (m, f"order_{m}")):
                if c not in seen:
                    seen.add(c)
                    cols.append(c)
    return cols


def write_csv(rows: list[dict], path) -> None:
    cols = columns(rows)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: _fmt(r.get(c, "")) for c in cols})


def _fmt(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return v


def parse_list(flag: str, text: str | None, allowed, default) -> list[str]:
    """'a,b' -> ['a', 'b'], each checked against ``allowed`` (TaisphError naming the flag)."""
    if text is None:
        return list(default)
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    if not items:
        raise TaisphError(f"{flag} {text!r} is not allowed: give one or more of {', '.join(allowed)}")
    for it in items:
        if it not in allowed:
            raise TaisphError(f"{flag} {it!r} is not allowed: one of {', '.join(allowed)}")
    return items


def sweep(case_names=None, *, resolutions=RESOLUTIONS, precisions=("f64",), kernels=(None,),
          quick: bool = False, arch: str = "cpu", scene_overrides: dict | None = None,
          log=print, variants: bool = False) -> tuple[list[dict], dict]:
    """Run the sweep (kernel None: each scene's own). ``case_names``: cases or ``CASE:VARIANT``
    (see :func:`taisph.validate.cases.select`; ``variants`` adds every variant of the cases
    named, or of all). A variant runs at the resolutions it names among the sweep's. Returns
    (rows, plots) with plots[case] = [(label, plot data), ...]."""
    picked = select(case_names, variants)
    if quick:
        resolutions = ("coarse",)
    rows, plots = [], {}
    for name, variant in picked:
        case = CASES[name]
        allowed = case.variant(variant).resolutions
        res_here = [r for r in resolutions if allowed is None or r in allowed]
        if not res_here:  # said, not silently dropped
            rows.append({"case": name, "variant": variant, "dim": case.dim,
                         "status": f"skipped: {name}:{variant} runs at {', '.join(allowed)} only "
                                   f"(asked: {', '.join(resolutions)})"})
            if log:
                log(summary_line(rows[-1]))
            continue
        stop = False
        for precision in precisions:
            for kernel in kernels:
                for res in res_here:
                    row, plot = run_one(case, res, kernel=kernel, precision=precision, quick=quick,
                                        arch=arch, scene_overrides=scene_overrides, variant=variant)
                    rows.append(row)
                    if plot is not None:
                        label = f"{res} {row['kernel']} {precision}"
                        if variant != DEFAULT:
                            label = f"{variant}: {label}"
                        plots.setdefault(name, []).append((label, plot))
                    if log:
                        log(summary_line(row))
                    if row["status"].startswith(("skipped", "refused")):
                        stop = True
                        break
                if stop:
                    break
            if stop:
                break
    add_orders(rows)
    return rows, plots


def run_label(r: dict) -> str:
    """``case``, or ``case:variant`` for a variant's row."""
    v = r.get("variant", DEFAULT)
    return r["case"] if v == DEFAULT else f"{r['case']}:{v}"


LABEL_WIDTH = max(len(f"{n}:{v}") for n, c in CASES.items() for v in [DEFAULT, *c.variants])


def summary_line(r: dict) -> str:
    if r["status"].startswith(("skipped", "refused")):
        return f"{run_label(r):<{LABEL_WIDTH}} {r['status']}"
    err = r.get("primary_error", float("nan"))
    return (f"{run_label(r):<{LABEL_WIDTH}} {r['resolution']:<6} {r['kernel']:<8} {r['precision']} "
            f"n={r.get('particles', 0):>6} steps={r.get('steps', 0):>6} wall={r.get('wall_seconds', 0):7.1f}s "
            f"{r['primary_metric']}={err:.3g}  {'' if r['status'] == 'ok' else r['status']}")
