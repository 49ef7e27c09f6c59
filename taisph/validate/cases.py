"""The validation cases: how each standard scene is run, observed and measured against its
reference (the exact solutions of :mod:`taisph.validate.exact`, the data of
:mod:`taisph.validate.reference`).

A case builds its scene with ``taisph.scenes.get(name, **overrides)`` at a resolution (a particle
spacing ``dx``), samples the run with :meth:`Case.observe`, and turns the samples into error
metrics with :meth:`Case.evaluate`. Geometry the metrics need (column width, channel width,
initial fields) is read from the scene's own initial particles, so a case follows the scene's
parameters instead of repeating them. A case whose scene is not in ``taisph.scenes`` is skipped
with a message.

Every case names one ``primary`` metric: the error plotted against wall time in
``speed_vs_error.png``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import TaisphError, bad
from ..scene import FLUID, volume_coefficient
from .. import references
from . import exact, metrics, reference


class SceneMissing(TaisphError):
    """The scene a case needs is not in ``taisph.scenes`` (yet)."""


DEFAULT = "default"  # the name of a case's own scheme among its variants


@dataclass(frozen=True)
class Variant:
    """A named alternative scheme of a case (issue 15: each candidate fix measured as a variant,
    speed and error side by side): the scene keywords it changes, what that means (with its
    equation), and the resolutions it runs at (None: all the sweep's)."""

    overrides: dict
    about: str
    resolutions: tuple | None = None


def spacing_of(snap, dim) -> float:
    """Lattice spacing of the (first) fluid particle: c_d rad^d = dx^d (see taisph.scene)."""
    f = snap["kind"] == FLUID
    rad = float(np.min(snap["rad"][f]))
    return (volume_coefficient(dim) * rad ** dim) ** (1.0 / dim)


class Case:
    """One validation case. Subclasses set the class attributes and implement observe/evaluate."""

    name = ""
    scene = ""
    dim = 2
    resolutions: dict = {}       # label -> dx
    t_end: float | None = None   # None: the scene's own t_end
    quick_t_end: float | None = None
    every: float | None = None   # sampling interval of simulated time (None: start and end only)
    overrides: dict = {}
    primary = ""
    metrics: dict = {}           # metric name -> description (with its unit)
    reference = ""               # where the reference comes from (Author+Year)
    not_errors: tuple = ()       # metrics that are measurements, not errors (no convergence order)
    x_label, y_label = "", ""
    variants: dict = {}          # name -> Variant: alternative schemes (``CASE:NAME``, --variants)
    headline: tuple = ()         # the metrics the report's variant table shows (primary first)

    def headline_metrics(self) -> list[str]:
        return [self.primary] + [m for m in self.headline if m != self.primary]

    def variant(self, name: str) -> Variant:
        """The variant called ``name`` (``default``: the case as it stands, no overrides)."""
        if name == DEFAULT:
            return Variant({}, "the case's own scheme (the scene's defaults)")
        if name not in self.variants:
            raise bad("variant", f"{self.name}:{name}",
                      f"one of {', '.join(f'{self.name}:{v}' for v in [DEFAULT, *self.variants])}")
        return self.variants[name]

    # -------------------------------------------------------------- building
    def build(self, dx: float, kernel: str | None = None, **extra):
        from .. import scenes

        if self.scene not in scenes.SCENES:
            raise SceneMissing(f"case {self.name!r}: scene {self.scene!r} is not in taisph.scenes yet "
                               f"(known: {', '.join(sorted(scenes.SCENES))})")
        params = scenes.scene_parameters(self.scene)
        kw = dict(self.overrides)
        kw.update(extra)
        if "dim" in params:
            kw.setdefault("dim", self.dim)
        kw.update(self.resolution_kwargs(params, dx))
        if kernel is not None:
            kw["kernel"] = kernel
        return scenes.get(self.scene, **kw)

    def resolution_kwargs(self, params: dict, dx: float) -> dict:
        """Map a spacing onto the scene's own resolution keyword (dx, or a particle count)."""
        if "dx" in params:
            return {"dx": dx}
        for key in ("n", "ny", "nx", "n_side", "resolution", "n_particles"):
            if key in params:
                length = self.resolution_length
                return {key: max(2, int(round(length / dx)))}
        raise TaisphError(f"case {self.name!r}: scene {self.scene!r} has no dx or count keyword "
                          f"(it takes {sorted(params)})")

    resolution_length = 1.0  # the length a particle count divides, for count-resolved scenes

    def run_t_end(self, scene, quick: bool) -> float:
        t = self.t_end if self.t_end is not None else scene.t_end
        if quick and self.quick_t_end is not None:
            t = min(t, self.quick_t_end)
        return float(t)

    # -------------------------------------------------------------- measuring
    def observe(self, sim) -> dict:
        """A sample of the running simulation (called at t = 0, every ``every`` and at the end)."""
        return {"t": sim.t}

    def evaluate(self, sim, samples: list) -> tuple[dict, dict]:
        """(metrics, plot data) of a finished run."""
        raise NotImplementedError

    def plot(self, ax, runs: list) -> None:
        """Draw the solution of each run (a list of (label, plot data)) against the reference."""
        raise NotImplementedError

    def extra_plots(self) -> dict:
        """More pictures of the same runs: {suffix: (draw(ax, runs), x label, y label)}, each
        written as ``<case>_<suffix>.png``."""
        return {}


def _fluid(snap):
    return snap["kind"] == FLUID


# ============================================================================ hydrostatic tank
class HydrostaticTank(Case):
    name = "hydrostatic_tank"
    scene = "hydrostatic_tank"
    resolutions = {"coarse": 0.05, "medium": 0.025, "fine": 0.0125}
    t_end = 1.0
    quick_t_end = 0.5
    every = 0.01
    primary = "p_l2"
    metrics = {"p_l2": "RMS of the time-averaged p (second half of the run) - rho0 g (H - y), "
                       "over rho0 g H",
               "p_linf": "max of the same",
               "p_l2_end": "RMS of p - rho0 g (H - y) at t_end (acoustic oscillation included)",
               "p_l2_surface": "as p_l2, with H the surface where it is now (top row's mean sinking)",
               "p_l2_wc": "as p_l2, against the weakly-compressible hydrostatics of the scene's EOS "
                          "and fluid mass (eq. (80)): the discretisation's share of p_l2",
               "sinking_dx": "how far the top row sank (time average), in dx",
               "drift_dx": "largest displacement of a fluid particle from its initial position "
                           "at t_end, in dx",
               "disp_p95_dx": "95th percentile of the fluid particles' displacements at t_end, in dx",
               "v_max": "largest fluid speed at t_end over sqrt(g H)"}
    reference = "hydrostatics: p = rho0 g (H - y)"
    not_errors = ("sinking_dx",)
    x_label, y_label = "p / (rho0 g H)", "y / H"
    headline = ("p_l2", "p_l2_wc", "disp_p95_dx", "drift_dx", "sinking_dx")
    variants = {
        "plain_gradient": Variant({"gradient_correction": False},
                                  "eq. (5) without the kernel-gradient correction of eqs. (77)-(79)"),
        "former_h": Variant({"alpha": 2.0, "gradient_correction": False},
                            "h = 1.128 dx (alpha 2, the former h: a square lattice unstable under "
                            "pressure, eq. (57)), no correction; the cell masses kept"),
    }

    def observe(self, sim):
        s = sim.snapshot()
        f = _fluid(s)
        out = {"t": sim.t, "p": s["p"][f].astype(np.float64), "y": s["x"][f, -1].astype(np.float64)}
        if sim.t == 0:
            out["snap"] = s
        return out

    def evaluate(self, sim, samples):
        s0, s = samples[0]["snap"], sim.snapshot()
        f = _fluid(s)
        dx = spacing_of(s0, sim.scene.dim)
        g = float(np.linalg.norm(sim.params.gravity))
        H = float(s0["x"][f, -1].max() + 0.5 * dx)
        scale = sim.params.rho0 * g * H
        late = [r for r in samples if r["t"] >= 0.5 * sim.t] or samples[-1:]
        p_mean = np.mean([r["p"] for r in late], axis=0)
        y_mean = np.mean([r["y"] for r in late], axis=0)
        err = (p_mean - exact.hydrostatic_pressure(y_mean, rho0=sim.params.rho0, g=g, H=H)) / scale
        # the same against the surface where it is now: the top row's mean sinking removed
        y0 = s0["x"][f, -1]
        top = y0 > y0.max() - 0.5 * dx
        H_now = H + float(np.mean(y_mean[top] - y0[top]))
        err_now = (p_mean - exact.hydrostatic_pressure(y_mean, rho0=sim.params.rho0, g=g, H=H_now)) / scale
        # eq. (80): the Tait (or linear) liquid of the scene's mass per unit floor area at rest,
        # through the run's own EOS (its inverse on numpy, EOSBase.numpy)
        prm = sim.params
        floor = float(np.prod([s0["x"][f, k].max() - s0["x"][f, k].min() + dx
                               for k in range(sim.scene.dim - 1)]))
        mass = float(s0["m"][f].sum()) / floor
        bottom = float(s0["x"][f, -1].min() - 0.5 * dx)  # the floor under the lowest row
        p_wc = exact.compressible_hydrostatic_pressure(
            y_mean - bottom, density=lambda p: sim.eos.numpy("density", prm.background_pressure + p), g=g,
            mass=mass)
        err_wc = (p_mean - p_wc) / scale
        y = s["x"][f, -1]
        err_end = (s["p"][f] - exact.hydrostatic_pressure(y, rho0=sim.params.rho0, g=g, H=H)) / scale
        moved = np.linalg.norm(s["x"][f] - s0["x"][f], axis=1) / dx
        m = {"p_l2": metrics.l2(err), "p_linf": metrics.linf(err), "p_l2_end": metrics.l2(err_end),
             "p_l2_surface": metrics.l2(err_now), "p_l2_wc": metrics.l2(err_wc), "sinking_dx": float((H - H_now) / dx),
             "drift_dx": float(moved.max()), "disp_p95_dx": float(np.percentile(moved, 95)),
             "v_max": float(np.linalg.norm(s["v"][f], axis=1).max() / math.sqrt(g * H))}
        return m, {"y": y_mean / H, "p": p_mean / scale}

    def plot(self, ax, runs):
        yy = np.linspace(0, 1, 50)
        ax.plot(1 - yy, yy, "k-", lw=2, label="rho0 g (H - y)")
        for label, d in runs:
            ax.plot(d["p"], d["y"], ".", ms=2, label=f"{label} (time average, 2nd half)")


# ============================================================================ dam break
class DamBreak(Case):
    name = "dam_break"
    scene = "dam_break"
    resolutions = {"coarse": 0.05, "medium": 0.025, "fine": 0.0125}
    # T = t sqrt(2 g / a) = 3.0: the front has not yet reached the far wall at x = 4a (T ~ 3.3)
    t_end = 3.0 / math.sqrt(2 * 9.81)
    quick_t_end = 2.2 / math.sqrt(2 * 9.81)
    every = 0.01
    primary = "front_mm"
    metrics = {"front_mm": "mean |Z - Z_MM| / Z_MM, Martin & Moyce (1952), a = 2.25 in",
               "front_mm_max": "max of the same",
               "front_mm_shifted": "front_mm with the simulated T shifted by the gate-release delay "
                                   "T + 0.175 (MARTIN_MOYCE_GATE_DELAY_T, after Lethe's example)",
               "front_mm_shifted_max": "max of the same",
               "front_ko": "mean |Z - Z_KO| / Z_KO, Koshizuka & Oka (1996)",
               "residual_height": "column height at the left wall at t_end, over a (no reference)"}
    not_errors = ("residual_height",)
    reference = "Martin & Moyce (1952), Koshizuka & Oka (1996)"
    x_label, y_label = "T = t sqrt(2 g / a)", "Z = x_front / a"
    headline = ("front_mm", "front_mm_shifted", "front_ko")
    variants = {
        "stable_h": Variant({"alpha": 2.1535314288502, "cell_masses": True},
                            "h = 1.215 dx, the stable square lattice of eq. (57), with the cell "
                            "masses of eq. (58)"),
        "strong_viscosity": Variant({"av_alpha": 0.2}, "Monaghan's alpha_Pi 0.2 instead of 0.1 "
                                    "(eq. (27)): more dissipation at the tip, vanishing with h"),
    }

    def observe(self, sim):
        s = sim.snapshot()
        f = _fluid(s)
        x = s["x"][f]
        if not hasattr(sim, "_validate_dx"):
            sim._validate_dx = spacing_of(s, sim.scene.dim)
            sim._validate_a = float(x[:, 0].max() + 0.5 * sim._validate_dx)  # column width
        dx = sim._validate_dx
        near_wall = x[:, 0] < x[:, 0].min() + 2.0 * dx
        return {"t": sim.t, "front": references.surge_front(s, dx),
                "height": float(x[near_wall, -1].max() + 0.5 * dx)}

    def evaluate(self, sim, samples):
        a = sim._validate_a
        g = float(np.linalg.norm(sim.params.gravity))
        T = np.array([r["t"] for r in samples]) * math.sqrt(2.0 * g / a)
        Z = np.array([r["front"] for r in samples]) / a
        mm = metrics.interp_error(*reference.MARTIN_MOYCE_A225.T, T, Z)
        delay = reference.MARTIN_MOYCE_GATE_DELAY_T
        mm_s = metrics.interp_error(*reference.MARTIN_MOYCE_A225.T, T + delay, Z)
        ko = metrics.interp_error(*reference.KOSHIZUKA_OKA[1:].T, T, Z)  # T = 0: the initial column
        m = {"front_mm": mm["mean"], "front_mm_max": mm["max"], "front_mm_shifted": mm_s["mean"],
             "front_mm_shifted_max": mm_s["max"], "front_ko": ko["mean"],
             "residual_height": samples[-1]["height"] / a}
        return m, {"T": T, "Z": Z, "H": np.array([r["height"] for r in samples]) / a, "delay": delay}

    def plot(self, ax, runs):
        mm, ko, tr = reference.MARTIN_MOYCE_A225, reference.KOSHIZUKA_OKA, reference.MARTIN_MOYCE_TRIXI
        tmax = max(float(d["T"].max()) for _, d in runs) if runs else 3.0
        keep = lambda arr: arr[arr[:, 0] <= 1.2 * tmax]
        mm, ko, tr = keep(mm), keep(ko), keep(tr)
        ax.plot(mm[:, 0], mm[:, 1], "ks", mfc="none", label="Martin & Moyce 1952 (a=2.25 in)")
        ax.plot(tr[:, 0], tr[:, 1], "k^", mfc="none", label="Martin & Moyce 1952 (2nd digitisation)")
        ax.plot(ko[:, 0], ko[:, 1], "ko", label="Koshizuka & Oka 1996")
        for label, d in runs:
            line, = ax.plot(d["T"], d["Z"], "-", label=label)
            delay = d.get("delay", 0.0)
            if delay:
                ax.plot(d["T"] + delay, d["Z"], ":", color=line.get_color(),
                        label=f"{label}, T + {delay:g} (gate delay)")


# ============================================================================ dam break: wall pressure
class DamBreakPressure(Case):
    """The pressure on the far wall of a dam break against Lobovsky et al.'s (2014) sensors: a
    column H = 0.3 m high and 2H wide at the end of a tank 5.366 H long (their geometry, in 2-D;
    their tank is 150 mm wide). The sensors read :func:`taisph.references.probe_pressure` at
    (L, y_probe): the kernel-weighted mean of the fluid and wall particles' pressures within one
    support of the point, sampled every 0.5 ms."""

    name = "dam_break_pressure"
    scene = "dam_break"
    H = 0.3
    resolutions = {"coarse": H / 20, "medium": H / 40, "fine": H / 80}
    overrides = {"a": 2 * H, "column_height": H, "tank_length": H * reference.LOBOVSKY_TANK_LENGTH_H,
                 "tank_height": 3 * H}
    window = (2.0, 4.0)   # t sqrt(g/H): the first impact and the start of the run-up
    t_end = window[1] / math.sqrt(9.81 / H)
    quick_t_end = t_end
    every = 0.0005
    primary = "p1_impulse_err"
    metrics = {"p1_peak_err": "|max p - max p_exp| / max p_exp at sensor 1 (y = H/100), over the "
                              "window 2 <= t sqrt(g/H) <= 4, p_exp Lobovsky et al. (2014)",
               "p1_impulse_err": "|I - I_exp| / I_exp at sensor 1, I = integral of p/(rho g H) "
                                 "d(t sqrt(g/H)) over the window",
               "p1_rise_err": "|T_rise - T_rise_exp| at sensor 1, T_rise the first t sqrt(g/H) "
                              "with p > 0.5 rho g H (in units of t sqrt(g/H))",
               "p1_peak_avg_err": "as p1_peak_err, both records first averaged over a sliding "
                                  "window of 0.1 in t sqrt(g/H) (the acoustic ringing of WCSPH "
                                  "averaged out)",
               "p3_peak_err": "as p1_peak_err at sensor 3 (y = H/10)",
               "p3_peak_avg_err": "as p1_peak_avg_err at sensor 3",
               "p3_impulse_err": "as p1_impulse_err at sensor 3",
               "p3_rise_err": "as p1_rise_err at sensor 3",
               "p1_peak": "max p / (rho g H) at sensor 1 (measured; Lobovsky: 2.84)",
               "p3_peak": "max p / (rho g H) at sensor 3 (measured; Lobovsky: 1.52)",
               "front_arrival": "t sqrt(g/H) when the surge front reaches the far wall"}
    not_errors = ("p1_peak", "p3_peak", "front_arrival")
    records = {"p1": reference.LOBOVSKY_P1, "p3": reference.LOBOVSKY_P3}
    reference = "Lobovsky et al. (2014), sensors 1 and 3, digitised in PySPH"
    x_label, y_label = "t sqrt(g / H)", "p / (rho g H)"

    def _geometry(self, sim, s):
        f = _fluid(s)
        dx = spacing_of(s, sim.scene.dim)
        x = s["x"][f]
        width = float(x[:, 0].max() + 0.5 * dx)
        H = float(x[:, -1].max() + 0.5 * dx)
        walls = s["x"][~f]
        far = (walls[:, 0] > width) & (walls[:, -1] > 0.0)  # the far wall, above the floor
        L = float(walls[far, 0].min() - 0.5 * dx)  # its inner face
        h = float(sim.scene.alpha * np.min(s["rad"][f]))
        mid = float(0.5 * (x[:, 1].min() + x[:, 1].max())) if sim.scene.dim == 3 else 0.0
        return {"dx": dx, "H": H, "L": L, "h": h, "mid": mid}

    def observe(self, sim):
        s = sim.snapshot()
        if not hasattr(sim, "_validate_probe"):
            sim._validate_probe = self._geometry(sim, s)
        g = sim._validate_probe
        out = {"t": sim.t, "front": references.surge_front(s, g["dx"])}
        for name, y in reference.LOBOVSKY_PROBES.items():
            # 3-D: on the far wall's vertical centre line (the middle of the tank's depth)
            point = (g["L"], y * g["H"]) if sim.scene.dim == 2 else (g["L"], g["mid"], y * g["H"])
            out[name] = references.probe_pressure(s, point, g["h"], sim.scene.dim, sim.scene.kernel)
        return out

    @staticmethod
    def _impulse(T, p, lo, hi):
        order = np.argsort(T, kind="stable")
        T, p = T[order], p[order]
        grid = np.unique(np.concatenate([[lo, hi], T[(T > lo) & (T < hi)]]))
        q = np.interp(grid, T, p)  # the trapezoid rule (np.trapezoid is NumPy >= 2 only)
        return float(np.sum(0.5 * (q[1:] + q[:-1]) * np.diff(grid)))

    @staticmethod
    def _peak_avg(T, p, lo, hi, width=0.1, step=0.002):
        """The largest mean of p over a sliding window ``width`` wide inside [lo, hi] (p
        interpolated linearly on a grid of ``step``, records sorted by T)."""
        order = np.argsort(T, kind="stable")
        grid = np.arange(lo, hi + 0.5 * step, step)
        q = np.interp(grid, T[order], p[order])
        n = max(1, int(round(width / step)))
        if n >= len(q):
            return float(q.mean())
        c = np.concatenate([[0.0], np.cumsum(q)])
        return float(((c[n:] - c[:-n]) / n).max())

    @staticmethod
    def _rise(T, p, level=0.5):
        above = np.flatnonzero(p > level)
        return float(T[above[0]]) if above.size else float("nan")

    def evaluate(self, sim, samples):
        g = sim._validate_probe
        grav = float(np.linalg.norm(sim.params.gravity))
        scale = sim.params.rho0 * grav * g["H"]
        T = np.array([r["t"] for r in samples]) * math.sqrt(grav / g["H"])
        lo, hi = self.window
        hi = min(hi, float(T[-1]))
        m, plot = {}, {"T": T}
        for name, record in self.records.items():
            p = np.array([r[name] for r in samples]) / scale
            plot[name] = p
            win = (T >= lo) & (T <= hi)
            Te, pe = record[:, 0], record[:, 1]
            if not win.any():  # the run ended before the window (run_one(t_end=...))
                m.update({f"{name}_{k}": float("nan") for k in
                          ("peak", "peak_err", "impulse_err", "rise_err", "peak_avg_err")})
                continue
            wine = (Te >= lo) & (Te <= hi)
            peak, peak_e = float(p[win].max()), float(pe[wine].max())
            I, I_e = self._impulse(T, p, lo, hi), self._impulse(Te, pe, lo, hi)
            m[f"{name}_peak"] = peak
            m[f"{name}_peak_err"] = abs(peak - peak_e) / peak_e
            m[f"{name}_impulse_err"] = abs(I - I_e) / I_e
            m[f"{name}_rise_err"] = abs(self._rise(T, p) - self._rise(Te, pe))
            avg, avg_e = self._peak_avg(T, p, lo, hi), self._peak_avg(Te, pe, lo, hi)
            m[f"{name}_peak_avg_err"] = abs(avg - avg_e) / avg_e
        front = np.array([r["front"] for r in samples])
        hit = np.flatnonzero(front >= g["L"] - 0.5 * g["dx"])
        m["front_arrival"] = float(T[hit[0]]) if hit.size else float("nan")
        return m, plot

    def plot(self, ax, runs):
        for name, record in self.records.items():
            ax.plot(record[:, 0], record[:, 1], "k-" if name == "p1" else "k--", lw=1.5,
                    label=f"Lobovsky et al. 2014, sensor {name[1:]}")
        for label, d in runs:
            line, = ax.plot(d["T"], d["p1"], "-", lw=1, label=f"{label} sensor 1")
            ax.plot(d["T"], d["p3"], "--", lw=1, color=line.get_color(), label=f"{label} sensor 3")
        ax.set_xlim(1.5, self.window[1])


# ============================================================================ Taylor-Green
class TaylorGreen(Case):
    name = "taylor_green"
    scene = "taylor_green"
    resolutions = {"coarse": 1 / 25, "medium": 1 / 50, "fine": 1 / 100}
    t_end = 2.0
    quick_t_end = 0.5
    every = 0.05
    primary = "u_l2"
    metrics = {"u_l2": "RMS |v - v_exact| over U0 at t_end",
               "u_linf": "max |v - v_exact| over U0 at t_end",
               "decay_rate_err": "relative error of the fitted decay rate of max |v| (exact 8 pi^2 nu / L^2)",
               "ke_ratio": "kinetic energy over exact at t_end"}
    not_errors = ("ke_ratio",)
    reference = "Taylor & Green (1937) exact solution"
    x_label, y_label = "t", "max |v| / U0"
    headline = ("u_l2", "decay_rate_err")
    variants = {
        "no_shifting": Variant({"shifting": 0.0},
                               "no particle shifting (eqs. (36), (37)): the plain scheme"),
    }

    def observe(self, sim):
        s = sim.snapshot()
        f = _fluid(s)
        out = {"t": sim.t, "vmax": float(np.linalg.norm(s["v"][f], axis=1).max()),
               "ke": float(0.5 * np.sum(s["m"][f] * np.sum(s["v"][f] ** 2, axis=1)))}
        if sim.t == 0:
            out["snap"] = s
        return out

    def evaluate(self, sim, samples):
        s0 = samples[0]["snap"]
        s = sim.snapshot()
        f = _fluid(s)
        lo, hi = sim.domain
        L = float(hi[0] - lo[0])
        nu = sim.params.nu
        # amplitude and sign of the initial field against the template (checked, not assumed)
        tmpl = exact.taylor_green_velocity(s0["x"][f] - lo, 0.0, U=1.0, nu=nu, L=L)
        v0 = s0["v"][f]
        U0 = float(np.sum(tmpl * v0) / np.sum(tmpl * tmpl))
        fit = np.linalg.norm(v0 - U0 * tmpl, axis=1).max() / abs(U0)
        if fit > 1e-3:
            raise TaisphError(f"case taylor_green: the scene's initial velocity is not the "
                              f"Taylor-Green field (misfit {fit:.3g} of U0)")
        v_ex = exact.taylor_green_velocity(s["x"][f] - lo, sim.t, U=U0, nu=nu, L=L)
        err = np.linalg.norm(s["v"][f] - v_ex, axis=1) / abs(U0)
        t = np.array([r["t"] for r in samples])
        vmax = np.array([r["vmax"] for r in samples])
        ke = np.array([r["ke"] for r in samples])
        rate_ex = exact.taylor_green_decay_rate(nu, L)
        use = t > 0.1 * t[-1]  # skip the initial acoustic transient
        if use.sum() < 2:
            use = t >= 0
        slope = -np.polyfit(t[use], np.log(vmax[use]), 1)[0]
        ke_ex = ke[0] * math.exp(-2 * rate_ex * sim.t)
        m = {"u_l2": metrics.l2(err), "u_linf": metrics.linf(err),
             "decay_rate_err": float(abs(slope - rate_ex) / rate_ex), "ke_ratio": float(ke[-1] / ke_ex)}
        return m, {"t": t, "vmax": vmax / abs(U0), "rate": rate_ex}

    def plot(self, ax, runs):
        if not runs:
            return
        t = np.linspace(0, max(float(d["t"].max()) for _, d in runs), 100)
        ax.plot(t, np.exp(-runs[0][1]["rate"] * t), "k-", lw=2, label="exact exp(-8 pi^2 nu t)")
        for label, d in runs:
            ax.plot(d["t"], d["vmax"], "-", label=label)


# ============================================================================ Poiseuille
class Poiseuille(Case):
    name = "poiseuille"
    scene = "poiseuille"
    resolutions = {"coarse": 1e-3 / 10, "medium": 1e-3 / 20, "fine": 1e-3 / 40}
    resolution_length = 1e-3
    t_end = None
    quick_t_end = 0.1
    primary = "v_l2"
    metrics = {"v_l2": "RMS of v_x - series (Morris 1997 eq. 21), over the steady peak F L^2/(8 nu)",
               "v_linf": "max of the same", "v_peak_err": "relative error of the centre-line velocity"}
    reference = "Morris, Fox & Zhu (1997), eq. (21)"
    x_label, y_label = "v_x / (F L^2 / 8 nu)", "y / L"

    def observe(self, sim):
        return {"t": sim.t, "snap": sim.snapshot()} if sim.t == 0 else {"t": sim.t}

    def _channel(self, sim, s0):
        f = _fluid(s0)
        dx = spacing_of(s0, sim.scene.dim)
        y = s0["x"][f, 1]
        y0 = float(y.min() - 0.5 * dx)
        return y0, float(y.max() + 0.5 * dx - y0)

    def evaluate(self, sim, samples):
        s0 = samples[0]["snap"]
        s = sim.snapshot()
        f = _fluid(s)
        y0, L = self._channel(sim, s0)
        F = float(sim.params.gravity[0])
        nu = sim.params.nu
        if not (F != 0 and nu > 0):
            raise TaisphError(f"case poiseuille: the scene needs a body force along x and nu > 0 "
                              f"(got F={F}, nu={nu})")
        y = s["x"][f, 1] - y0
        ref = exact.poiseuille_velocity(y, sim.t, L=L, nu=nu, F=F)
        peak = F * L * L / (8 * nu)
        err = (s["v"][f, 0] - ref) / peak
        # the row(s) nearest the centre line: their mean speed against the series there
        dist = np.abs(y - 0.5 * L)
        centre = dist <= dist.min() + 0.25 * spacing_of(s0, sim.scene.dim)
        mid = float(np.mean(s["v"][f, 0][centre]))
        ref_mid = float(np.mean(ref[centre]))
        m = {"v_l2": metrics.l2(err), "v_linf": metrics.linf(err),
             "v_peak_err": abs(mid - ref_mid) / abs(ref_mid)}
        yy = np.linspace(0, L, 80)
        return m, {"y": y / L, "v": s["v"][f, 0] / peak, "yy": yy / L,
                   "ref": exact.poiseuille_velocity(yy, sim.t, L=L, nu=nu, F=F) / peak, "t": sim.t}

    def plot(self, ax, runs):
        for i, (label, d) in enumerate(runs):
            if i == 0:
                ax.plot(d["ref"], d["yy"], "k-", lw=2, label=f"Morris 1997 eq. 21, t={d['t']:.3g} s")
            ax.plot(d["v"], d["y"], ".", ms=3, label=label)


# ============================================================================ Sod shock tube
class Sod(Case):
    name = "sod"
    scene = "sod_shock_tube"
    dim = 1
    # the tube's mean spacing 2 L / N: N = 225 / 450 / 900 particles for any spacing_ratio
    resolutions = {"coarse": 2 / 225, "medium": 2 / 450, "fine": 2 / 900}
    t_end = 0.2
    quick_t_end = 0.2
    primary = "rho_l1"
    window = 0.45  # compare on |x| < window: away from the free ends of the tube
    metrics = {"rho_l1": "mean |rho - rho_exact| (by length) on |x| < 0.45, away from the free ends",
               "u_l1": "mean |u - u_exact|", "p_l1": "mean |p - p_exact|",
               "shock_err": "|x_shock - exact|, shock where p crosses (p* + p_R)/2",
               "contact_err": "|x_contact - exact|, where rho crosses (rho*_L + rho*_R)/2",
               "interface_err": "|x_interface - exact contact|, x_interface midway between the "
                                "last left-state particle's right edge and the first right-state "
                                "particle's left edge (x -+ m / (2 rho))",
               "energy_drift": "|E(t) - E(0)| / E(0), E = sum m (e + v^2/2)"}
    reference = "exact Riemann solution (Toro 2009, ch. 4)"
    x_label, y_label = "x", "rho"
    headline = ("rho_l1", "u_l1", "p_l1", "energy_drift")
    variants = {
        "signal_viscosity": Variant({"av_form": "signal"},
                                    "the signal-velocity viscosity of eq. (63)"),
        "conduction": Variant({"conduction": 0.1}, "Price (2008) artificial conductivity, "
                              "eq. (64), alpha_u 0.1"),
        "harmonic_h": Variant({"h_pairing": "harmonic"},
                              "the harmonic mean of h_i, h_j for the pair (eq. (59))"),
        "equal_mass": Variant({"spacing_ratio": 8.0}, "every particle of one mass, the right half "
                              "8 times coarser (the classic set-up, the former default); the same "
                              "particle count"),
        "spacing_2": Variant({"spacing_ratio": 2.0}, "the right half only twice as coarse as the "
                             "left (4 times lighter particles): a narrower shock, but the first "
                             "light particle at the contact is squeezed and halves the time step"),
    }

    def resolution_kwargs(self, params: dict, dx: float) -> dict:
        """The tube's particle count N = 2 / dx (its length at the default half length 1); the
        scene splits them between its halves for any ``spacing_ratio``."""
        return {"particles": max(17, int(round(2.0 / dx)))}

    def observe(self, sim):
        s = sim.snapshot()
        e = float(np.sum(s["m"] * (s["e"] + 0.5 * np.sum(s["v"] ** 2, axis=1)))) if "e" in s else float("nan")
        out = {"t": sim.t, "energy": e}
        if sim.t == 0:
            out["snap"] = s
        return out

    def evaluate(self, sim, samples):
        s0 = samples[0]["snap"]
        s = sim.snapshot()
        gamma = sim.params.gamma
        x0 = 0.0

        def state(mask):
            return exact.GasState(float(np.median(s0["rho"][mask])), float(np.median(s0["v"][mask, 0])),
                                  float(np.median(s0["p"][mask])))

        left, right = state(s0["x"][:, 0] < x0), state(s0["x"][:, 0] > x0)
        x = s["x"][:, 0]
        order = np.argsort(x)
        x = x[order]
        rho, u, p = s["rho"][order], s["v"][order, 0], s["p"][order]
        ex = exact.sod_exact(x, sim.t, left, right, gamma, x0)
        # compare away from the tube's free ends: their own rarefactions run inward at c
        x_init = s0["x"][:, 0]
        lo = max(-self.window, x_init.min() + 1.1 * left.sound_speed(gamma) * sim.t + 0.02)
        hi = min(self.window, x_init.max() - 1.1 * right.sound_speed(gamma) * sim.t - 0.02)
        win = (x > lo) & (x < hi)
        # particle "length" as weight (the spacing differs across the contact and the waves)
        w = np.gradient(x)[win]
        st = ex["star"]
        out = {"rho_l1": metrics.l1(rho[win] - ex["rho"][win], w),
               "u_l1": metrics.l1(u[win] - ex["u"][win], w),
               "p_l1": metrics.l1(p[win] - ex["p"][win], w)}
        xs_exact = ex["shock"] if ex["shock"] is not None else float("nan")
        search = win & (x < xs_exact + 0.1)
        out["shock_err"] = abs(_last_crossing(x[search], p[search], 0.5 * (st.p + right.p)) - xs_exact)
        tail = ex["rarefaction"][1] if ex["rarefaction"] else x0
        csearch = search & (x > tail)
        out["contact_err"] = abs(_last_crossing(x[csearch], rho[csearch],
                                                0.5 * (st.rho_left + st.rho_right)) - ex["contact"])
        # the Lagrangian interface: where the particles that started left meet those that started
        # right (with unequal masses the density's crossing lies up to half a spacing from it),
        # each particle reaching half its own extent m / rho beyond its centre
        xl, sl = s["x"][:, 0], s0["x"][:, 0] < x0  # snapshots are in id order
        near = np.abs(xl - ex["contact"]) < 0.1
        if (near & sl).any() and (near & ~sl).any():
            half = 0.5 * s["m"] / s["rho"]
            i = np.flatnonzero(near & sl)[np.argmax(xl[near & sl])]
            j = np.flatnonzero(near & ~sl)[np.argmin(xl[near & ~sl])]
            out["interface_err"] = abs(0.5 * ((xl[i] + half[i]) + (xl[j] - half[j])) - ex["contact"])
        else:
            out["interface_err"] = float("nan")
        e0, e1 = samples[0]["energy"], samples[-1]["energy"]
        out["energy_drift"] = abs(e1 - e0) / abs(e0)
        xx = np.linspace(lo, hi, 400)
        exx = exact.sod_exact(xx, sim.t, left, right, gamma, x0)
        return out, {"x": x[win], "rho": rho[win], "u": u[win], "p": p[win], "xx": xx,
                     "rho_ex": exx["rho"], "u_ex": exx["u"], "p_ex": exx["p"]}

    def plot(self, ax, runs):
        for i, (label, d) in enumerate(runs):
            if i == 0:
                ax.plot(d["xx"], d["rho_ex"], "k-", lw=2, label="exact (rho)")
                ax.plot(d["xx"], d["p_ex"], "k--", lw=1.5, label="exact (p)")
                ax.plot(d["xx"], d["u_ex"], "k:", lw=1.5, label="exact (u)")
            ax.plot(d["x"], d["rho"], ".", ms=2, label=f"{label} rho")
            ax.plot(d["x"], d["p"], ".", ms=1, label=f"{label} p")
        self.y_label = "rho, p, u"


def _last_crossing(x, f, level) -> float:
    """The largest x at which f falls through ``level`` (linear interpolation); NaN if none."""
    above = f > level
    idx = np.flatnonzero(above[:-1] & ~above[1:])
    if idx.size == 0:
        return float("nan")
    i = idx[-1]
    return float(x[i] + (level - f[i]) * (x[i + 1] - x[i]) / (f[i + 1] - f[i]))


# ============================================================================ elliptical drop
class EllipticalDrop(Case):
    name = "elliptical_drop"
    scene = "elliptical_drop"
    resolutions = {"coarse": 0.05, "medium": 0.025, "fine": 0.0125}
    t_end = 0.0076
    quick_t_end = 0.0076
    every = 0.0076 / 20
    primary = "axes_err"
    metrics = {"axes_err": "max of a_err and b_err",
               "b_err": "|b - b_ODE| / b_ODE at t_end, b = 2 sqrt(<y^2>) (semi-major axis)",
               "a_err": "|a - a_ODE| / a_ODE, a = 2 sqrt(<x^2>)",
               "b_extent_err": "|max|y|(t) / max|y|(0) - b_ODE| / b_ODE (the outermost row)",
               "area_err": "|a b / (a0 b0) - 1|"}
    reference = "Monaghan (1994) elliptical-drop ODE"
    x_label, y_label = "t [s]", "semi-axes"
    headline = ("a_err", "b_err", "area_err")
    variants = {
        "narrow_kernel": Variant({"alpha": 2.0}, "h = 1.128 dx, the former default: M far from I "
                                 "on the stretched lattice (eq. (65))"),
        "inviscid": Variant({"av_alpha": 0.0}, "no artificial viscosity, delta-SPH alone"),
    }

    def observe(self, sim):
        s = sim.snapshot()
        f = _fluid(s)
        x = s["x"][f]
        c = np.average(x, axis=0, weights=s["m"][f])
        d = x - c
        a_m, b_m = references.drop_axes(s)
        out = {"t": sim.t, "a": a_m, "b": b_m, "ymax": float(np.abs(d[:, 1]).max())}
        if sim.t == 0:
            out["snap"] = s
            out["center"] = c
        return out

    def evaluate(self, sim, samples):
        s0 = samples[0]["snap"]
        f = _fluid(s0)
        d = s0["x"][f] - samples[0]["center"]
        # stretching rate from the initial field v = (-A x, A y): least squares
        A0 = float((np.sum(-s0["v"][f, 0] * d[:, 0]) + np.sum(s0["v"][f, 1] * d[:, 1]))
                   / np.sum(d ** 2))
        t = np.array([r["t"] for r in samples])
        ode = exact.elliptical_drop(t, A0=A0, a0=1.0, b0=1.0)
        # the moment estimate of a uniform disc is exact for an ideal ellipse; normalise by the
        # discrete disc's own value at t = 0 (so the metric measures the dynamics, not the lattice)
        a_n = np.array([r["a"] for r in samples]) / samples[0]["a"]
        b_n = np.array([r["b"] for r in samples]) / samples[0]["b"]
        # the outermost row, stretched: b exactly under the incompressible map x = a X, y = b Y
        # (the former (max|y| + dx/2) / R0 read -0.034 / -0.016 / -0.009 on it, coarse / medium /
        # fine: the half spacing dx/2 does not stretch)
        ymax = np.array([r["ymax"] for r in samples])
        ext = ymax / ymax[0]
        m = {"b_err": float(abs(b_n[-1] - ode["b"][-1]) / ode["b"][-1]),
             "a_err": float(abs(a_n[-1] - ode["a"][-1]) / ode["a"][-1]),
             "b_extent_err": float(abs(ext[-1] - ode["b"][-1]) / ode["b"][-1]),
             "area_err": float(abs(a_n[-1] * b_n[-1] - 1.0))}
        m["axes_err"] = max(m["a_err"], m["b_err"])
        tt = np.linspace(0, t[-1], 100)
        ode_f = exact.elliptical_drop(tt, A0=A0)
        # the outline at t_end: the particles about their centre of mass, over the radius R0 of
        # the disc they tile (pi R0^2 = n dx^2), against the ODE's ellipse
        s1 = sim.snapshot()
        f1 = _fluid(s1)
        x1 = s1["x"][f1] - np.average(s1["x"][f1], axis=0, weights=s1["m"][f1])
        r0 = math.sqrt(f.sum() * spacing_of(s0, sim.scene.dim) ** 2 / math.pi)
        return m, {"t": t, "a": a_n, "b": b_n, "tt": tt, "a_ode": ode_f["a"], "b_ode": ode_f["b"],
                   "outline": x1 / r0, "a_end": float(ode["a"][-1]), "b_end": float(ode["b"][-1])}

    def plot(self, ax, runs):
        for i, (label, d) in enumerate(runs):
            if i == 0:
                ax.plot(d["tt"], d["b_ode"], "k-", lw=2, label="Monaghan 1994 ODE: b")
                ax.plot(d["tt"], d["a_ode"], "k--", lw=2, label="ODE: a")
            ax.plot(d["t"], d["b"], "o", ms=3, label=f"{label} b")
            ax.plot(d["t"], d["a"], "x", ms=3, label=f"{label} a")

    def extra_plots(self):
        return {"outline": (self.plot_outline, "x / R0", "y / R0")}

    def plot_outline(self, ax, runs):
        """The particles at t_end against the ODE's ellipse x^2 / a^2 + y^2 / b^2 = 1 (eq. (53))."""
        th = np.linspace(0.0, 2.0 * np.pi, 400)
        for i, (label, d) in enumerate(runs):
            ax.plot(d["outline"][:, 0], d["outline"][:, 1], ".", ms=1.5 if i else 2.5,
                    alpha=0.6, label=f"{label}, t_end")
        if runs:
            d = runs[0][1]
            ax.plot(d["a_end"] * np.cos(th), d["b_end"] * np.sin(th), "k-", lw=1.2,
                    label="Monaghan 1994 ODE ellipse")
        ax.set_aspect("equal")


# ============================================================================ mixed radius at rest
class MixedRadiusRest(Case):
    name = "mixed_radius_rest"
    scene = "mixed_radius_rest"
    resolutions = {"coarse": 0.05, "medium": 0.025, "fine": 0.0125}
    t_end = 1.0
    quick_t_end = 0.5
    every = None
    primary = "v_max"
    metrics = {"v_max": "largest fluid speed at t_end, over c0",
               "rho_drift": "max |rho - rho(0)| / rho0 at t_end",
               "drift_dx": "largest displacement, in the fine dx",
               "drift_p95_dx": "95th percentile of the displacement, in the fine dx"}
    reference = "rest: v = 0, rho = rho(0)"
    x_label, y_label = "x", "|v| / c0"
    headline = ("drift_p95_dx", "drift_dx", "v_max")
    variants = {
        "sharp": Variant({"grade": 0.0, "kernel_sum_correction": 0},
                         "a sharp radius jump, no correction (eq. (5) with the mean h_ij of eq. (1))"),
        "graded": Variant({"kernel_sum_correction": 0},
                          "radii graded over 3 coarse spacings, without eq. (81)"),
        "kernel_average": Variant({"grade": 0.0, "kernel_sum_correction": 0,
                                   "h_pairing": "kernel_average"},
                                  "a sharp jump with the averaged kernels of eq. (61)"),
    }

    def observe(self, sim):
        return {"t": sim.t, "snap": sim.snapshot()}

    def evaluate(self, sim, samples):
        s0, s = samples[0]["snap"], samples[-1]["snap"]
        f = _fluid(s)
        dx = spacing_of(s0, sim.scene.dim)
        speed = np.linalg.norm(s["v"][f], axis=1) / sim.params.c0
        m = {"v_max": float(speed.max()),
             "rho_drift": float(np.abs(s["rho"][f] - s0["rho"][f]).max() / sim.params.rho0),
             "drift_dx": float(np.linalg.norm(s["x"][f] - s0["x"][f], axis=1).max() / dx),
             "drift_p95_dx": float(np.percentile(np.linalg.norm(s["x"][f] - s0["x"][f], axis=1),
                                                 95) / dx)}
        return m, {"x": s["x"][f, 0], "speed": speed}

    def plot(self, ax, runs):
        for label, d in runs:
            ax.semilogy(d["x"], np.maximum(d["speed"], 1e-16), ".", ms=2, label=label)


class MixedRadiusRest4(MixedRadiusRest):
    """The same tank with a radius ratio of 4 (issue 15): the coarse lattice 4 dx, so the fine
    spacings are those whose 4 dx fits width/2 = 0.5 a whole number of times."""

    name = "mixed_radius_rest_4"
    resolutions = {"coarse": 0.03125, "medium": 0.015625, "fine": 0.0078125}
    overrides = {"ratio": 4}
    variants = {  # the sharp jump's fine run alone takes ~15 min: coarse and medium
        "sharp": Variant({"grade": 0.0, "kernel_sum_correction": 0},
                         "a sharp radius jump, no correction", ("coarse", "medium")),
    }


CASES = {c.name: c for c in (HydrostaticTank(), DamBreak(), DamBreakPressure(), TaylorGreen(), Poiseuille(), Sod(),
                             EllipticalDrop(), MixedRadiusRest(), MixedRadiusRest4())}


def get_case(name: str) -> Case:
    from ..errors import bad

    if name not in CASES:
        raise bad("case", name, f"one of {', '.join(CASES)}")
    return CASES[name]


def select(names=None, variants: bool = False) -> list[tuple[str, str]]:
    """The (case, variant) pairs a sweep runs: ``names`` are cases (their default scheme, and
    with ``variants`` every variant of theirs too) or ``CASE:VARIANT`` (that one); none: every
    case. Unknown names raise a TaisphError listing what is allowed."""
    picked: list[tuple[str, str]] = []
    for text in (list(names) if names else list(CASES)):
        name, sep, var = str(text).partition(":")
        if not name:
            from ..errors import bad

            raise bad("case", str(text), f"CASE or CASE:VARIANT, CASE one of {', '.join(CASES)}")
        case = get_case(name)
        if sep:
            case.variant(var)  # checks the name
            wanted = [var]
        else:
            wanted = [DEFAULT] + (list(case.variants) if variants else [])
        picked += [(name, v) for v in wanted if (name, v) not in picked]
    return picked
