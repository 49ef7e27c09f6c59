"""Write a sweep's results: results.csv, speed_vs_error.png, one plot per case, report.md."""
from __future__ import annotations

import csv
import math
import os
import platform
from pathlib import Path

import numpy as np

from .cases import CASES, DEFAULT
from .metrics import pareto_front
from .runner import LABEL_WIDTH, run_label, write_csv


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_speed_vs_error(rows: list[dict], path) -> None:
    """Per case: primary error against wall time (log-log), one point per run, Pareto front."""
    plt = _plt()
    ok = [r for r in rows if r.get("status") == "ok" and _finite(r.get("primary_error"))]
    names = [n for n in CASES if any(r["case"] == n for r in ok)]
    n = max(1, len(names))
    cols = min(3, n)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.6 * cols, 3.8 * nrows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    if not names:
        axes[0, 0].text(0.5, 0.5, "no finished runs", ha="center", va="center")
    markers = {"coarse": "o", "medium": "s", "fine": "D"}
    colors = {("cubic", "f64"): "C0", ("cubic", "f32"): "C1", ("wendland", "f64"): "C2",
              ("wendland", "f32"): "C3"}
    for ax, name in zip(axes.ravel(), names):
        rs = [r for r in ok if r["case"] == name]
        cost = np.array([r["wall_seconds"] for r in rs])
        err = np.array([max(r["primary_error"], 1e-16) for r in rs])
        variants = _variant_order(rs)
        for r, c, e in zip(rs, cost, err):
            color = (colors.get((r["kernel"], r["precision"]), "C4") if len(variants) == 1
                     else _variant_color(variants.index(r.get("variant", DEFAULT))))
            ax.loglog(c, e, markers.get(r["resolution"], "o"), color=color, ms=7, mfc="none")
        if len(variants) > 1:  # colours name the variants here: each setting's resolutions joined
            for k, v in enumerate(variants):
                named = False  # one legend entry a variant, however many settings it ran
                for kern, prec in dict.fromkeys((r["kernel"], r["precision"]) for r in rs):
                    sel = sorted((q for q, r in enumerate(rs) if r.get("variant", DEFAULT) == v
                                  and (r["kernel"], r["precision"]) == (kern, prec)),
                                 key=lambda q: -rs[q]["dx"])
                    if sel:
                        ax.loglog(cost[sel], err[sel], "-", lw=0.8, color=_variant_color(k),
                                  label=None if named else v)
                        named = True
            ax.legend(fontsize=6, loc="best", title="variant", title_fontsize=6)
        front = pareto_front(cost, err)
        ax.loglog(cost[front], err[front], "k-", lw=1, alpha=0.7)
        ax.loglog(cost[front], err[front], "k*", ms=5)
        ax.set_title(f"{name}", fontsize=10)
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel(CASES[name].primary)
        ax.grid(True, which="both", alpha=0.3)
        from matplotlib.ticker import NullFormatter

        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker=m, ls="", color="k", mfc="none", label=k) for k, m in markers.items()]
    handles += [Line2D([], [], marker="o", ls="", color=c, label=f"{k} {p}") for (k, p), c in colors.items()]
    handles += [Line2D([], [], marker="*", ls="-", color="k", label="Pareto front")]
    fig.legend(handles=handles, loc="lower center", ncol=min(8, len(handles)), fontsize=8, frameon=False)
    fig.suptitle("taisph: error against wall time (each point one run; in a panel with variants "
                 "the colours name them)", fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_case(name: str, runs: list, path, draw=None, labels=None) -> None:
    """The case's picture of its runs (``draw``, ``labels``: one of its extra pictures)."""
    plt = _plt()
    case = CASES[name]
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    (draw or case.plot)(ax, runs)
    x_label, y_label = labels or (case.x_label, case.y_label)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(f"{name}: solution against {case.reference}", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _cell(v) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        return f"{v:.3g}"
    return str(v)


def _variant_order(rs: list[dict]) -> list[str]:
    """The variants of these rows, the default first, then in the order they ran."""
    names = list(dict.fromkeys(r.get("variant", DEFAULT) for r in rs))
    return sorted(names, key=lambda v: v != DEFAULT)


def _variant_color(k: int) -> str:
    return "C0" if k == 0 else f"C{4 + k % 6}"


def _ratio(a, b) -> float:
    return a / b if _finite(a) and _finite(b) and b > 0 else float("nan")


def _variant_table(case, rs: list[dict]) -> list[str]:
    """The case's variants beside its default: speed (particle-steps/s and wall time, each over
    the default's at the same setting) and the headline errors with the primary's order; a run
    that did not finish shows its status instead of errors."""
    rs = [r for r in rs if r.get("status") == "ok" or r.get("status", "").startswith("diverged")]
    if not any(r.get("variant", DEFAULT) != DEFAULT for r in rs):
        return []
    base = {(r["resolution"], r["kernel"], r["precision"]): r for r in rs
            if r.get("variant", DEFAULT) == DEFAULT and r.get("status") == "ok"}
    shown = case.headline_metrics()
    names = _variant_order(rs)
    settings = len({(r["kernel"], r["precision"]) for r in rs}) > 1
    lines = ["", f"Variants (`taisph validate {case.name}:NAME`; speed and wall time over the "
             "default's at the same resolution):", ""]
    lines += [f"- `{v}`: {case.variant(v).about}" for v in names]
    head = (["variant", "res"] + (["kernel", "prec"] if settings else []) +
            ["n", "p-steps/s", "speed / default", "wall s", "wall / default"] + shown +
            [f"order {case.primary}"])
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(rs, key=lambda r: (names.index(r.get("variant", DEFAULT)), r["kernel"],
                                       r["precision"], -r["dx"])):
        b = base.get((r["resolution"], r["kernel"], r["precision"]))
        speed = r.get("particle_steps_per_second", float("nan"))
        wall = r.get("wall_seconds", float("nan"))
        cells = ([r.get("variant", DEFAULT), r["resolution"]] +
                 ([r["kernel"], r["precision"]] if settings else []) +
                 [r.get("particles", ""), speed,
                  _ratio(speed, b["particle_steps_per_second"]) if b else float("nan"), wall,
                  _ratio(wall, b["wall_seconds"]) if b else float("nan")])
        if r.get("status") == "ok":
            cells += [r.get(m, float("nan")) for m in shown]
            cells += [r.get(f"order_{case.primary}", float("nan"))]
        else:
            cells += [r["status"].split(":")[0]] + [""] * len(shown)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return lines


def write_report(rows: list[dict], plots: dict | None, out, *, command: str = "",
                 elapsed: float | None = None, machine: str | None = None,
                 command_line: str | None = None) -> dict:
    """Write every output file into ``out``; returns their paths. ``plots`` None: the rows came
    from ``out/results.csv`` (:func:`redraw_report`), which stays as it is, and the case
    pictures already in ``out`` are kept and shown; ``command_line``: the report's "Command:"
    line as it stands (instead of ``command``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"csv": out / "results.csv", "speed": out / "speed_vs_error.png", "report": out / "report.md"}
    if plots is None:
        plots = {n: None for n in CASES if (out / f"{n}.png").is_file()}
    else:
        write_csv(rows, files["csv"])
    plot_speed_vs_error(rows, files["speed"])
    for name, runs in plots.items():
        if runs is None:
            continue
        p = out / f"{name}.png"
        own = [(label, d) for label, d in runs if ":" not in label]  # the variants: in the tables
        plot_case(name, own or runs, p)
        files[name] = p
        for suffix, (draw, xl, yl) in CASES[name].extra_plots().items():
            q = out / f"{name}_{suffix}.png"
            plot_case(name, own or runs, q, draw, (xl, yl))
            files[f"{name}_{suffix}"] = q
    lines = ["# taisph validation report", ""]
    if command_line:
        lines += [command_line, ""]
    elif command:
        lines += [f"Command: `{command}`", ""]
    machine = machine or f"{platform.platform()}, {os.cpu_count()} CPUs"
    lines += [f"Machine: {machine}"
              + (f"; the sweep took {elapsed:.0f} s of wall time." if elapsed is not None else "."), ""]
    lines += ["Wall time includes building the scene's fields and compiling the kernels "
              "(`compile_seconds` is the part before the first steady step).", ""]
    lines += ["![speed against error](speed_vs_error.png)", "", "## Runs", ""]
    head = ["case", "res", "dx", "n", "kernel", "prec", "steps", "wall s", "compile s",
            "p-steps/s", "primary", "error", "order"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        if r.get("status", "").startswith(("skipped", "refused")):
            continue
        pm = r.get("primary_metric", "")
        cells = [run_label(r), r["resolution"], r["dx"], r.get("particles", ""), r["kernel"],
                 r["precision"], r.get("steps", ""), r.get("wall_seconds", float("nan")),
                 r.get("compile_seconds", float("nan")), r.get("particle_steps_per_second", float("nan")),
                 pm, r.get("primary_error", float("nan")) if r.get("status") == "ok" else r.get("status", ""), r.get(f"order_{pm}", float("nan"))]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    skipped = [r for r in rows if r.get("status", "").startswith(("skipped", "refused"))]
    if skipped:
        lines += ["", "Not run:", ""] + [f"- {run_label(r)}: {r['status']}" for r in skipped]
    for name, case in CASES.items():
        every = [r for r in rows if r["case"] == name]
        rs = [r for r in every if r.get("status") == "ok"]
        if not rs:
            continue
        lines += ["", f"## {name}", "", f"Reference: {case.reference}.", ""]
        lines += [f"- `{k}`: {v}" for k, v in case.metrics.items()]
        own = [r for r in rs if r.get("variant", DEFAULT) == DEFAULT]
        mh = ["res", "kernel", "prec"] + list(case.metrics)
        if own:
            lines += ["", "| " + " | ".join(mh) + " |", "|" + "---|" * len(mh)]
        for r in own:
            lines.append("| " + " | ".join(_cell(r.get(c, float("nan"))) for c in
                                           ["resolution", "kernel", "precision"] + list(case.metrics)) + " |")
        lines += _variant_table(case, every)
        if name in plots:
            lines += ["", f"![{name}]({name}.png)"]
            lines += [f"![{name} {suffix}]({name}_{suffix}.png)" for suffix in case.extra_plots()
                      if (out / f"{name}_{suffix}.png").is_file()]
    lines += ["", "All columns, with the observed orders of every metric, are in `results.csv`.", ""]
    files["report"].write_text("\n".join(lines))
    return files


_TEXT_COLUMNS = {"case", "variant", "status", "resolution", "kernel", "precision", "primary_metric"}


def read_csv(path) -> list[dict]:
    """The rows of a sweep's ``results.csv`` (numbers as numbers; empty cells left out)."""
    rows = []
    with open(path, newline="") as fh:
        for rec in csv.DictReader(fh):
            row = {}
            for k, v in rec.items():
                if v in ("", None):
                    continue
                if k in _TEXT_COLUMNS:
                    row[k] = v
                    continue
                try:
                    row[k] = int(v) if k in ("dim", "particles", "fluid_particles", "steps") else float(v)
                except ValueError:
                    row[k] = v
            row.setdefault("variant", DEFAULT)  # (a sweep from before the variants)
            rows.append(row)
    return rows


def redraw_report(out) -> dict:
    """Write ``report.md`` and ``speed_vs_error.png`` again from ``out/results.csv``, keeping the
    case pictures and the first report's command, machine and time: after an edit of a case's
    descriptions or of this module, without running the sweep again (``taisph validate
    --report DIR``)."""
    from ..errors import bad

    out = Path(out)
    if not (out / "results.csv").is_file():
        raise bad("--report", str(out), "a directory holding a sweep's results.csv")
    command_line, machine, elapsed = None, None, None
    old = out / "report.md"
    if old.is_file():
        for line in old.read_text().splitlines():
            if line.startswith("Command: "):
                command_line = line
            elif line.startswith("Machine: "):
                text = line[len("Machine: "):]
                machine, _, rest = text.partition("; the sweep took ")
                machine = machine.rstrip(".")
                if rest:
                    elapsed = float(rest.split(" s")[0])
    return write_report(read_csv(out / "results.csv"), None, out, command_line=command_line,
                        elapsed=elapsed, machine=machine)


def print_table(rows: list[dict], stream=None) -> None:
    import sys

    stream = stream or sys.stdout
    head = f"{'case':<{LABEL_WIDTH}} {'res':<6} {'kernel':<8} {'prec':<4} {'n':>6} {'steps':>6} {'wall s':>7} " \
           f"{'p-steps/s':>9}  {'metric':<12} {'error':>9} {'order':>6}"
    print(head, file=stream)
    for r in rows:
        if r.get("status", "").startswith(("skipped", "refused")):
            print(f"{run_label(r):<{LABEL_WIDTH}} {r['status'][:200]}", file=stream)
            continue
        pm = r.get("primary_metric", "")
        err = r.get("primary_error", float("nan"))
        order = r.get(f"order_{pm}", float("nan"))
        extra = "" if r.get("status") == "ok" else "  " + r["status"][:80]
        print(f"{run_label(r):<{LABEL_WIDTH}} {r['resolution']:<6} {r['kernel']:<8} {r['precision']:<4} "
              f"{r.get('particles', 0):>6} {r.get('steps', 0):>6} {r.get('wall_seconds', 0):>7.1f} "
              f"{r.get('particle_steps_per_second', float('nan')):>9.3g}  {pm:<12} {err:>9.3g} "
              f"{'' if not _finite(order) else f'{order:.2f}':>6}{extra}", file=stream)
