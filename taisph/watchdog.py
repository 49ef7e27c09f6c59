"""The watchdog: stop a run that goes bad, keep its last good state and say why it went bad.

After every step the solver's reduction (``WCSPH.reduce_stats``) already counts NaN/Inf values
and gives the density range; the watchdog adds one pass that finds fluid particles outside the
domain on non-periodic axes. On the first

* NaN or Inf in a fluid particle's state,
* fluid density outside the stated bounds (``Watchdog.rho_min`` / ``rho_max``, fractions of
  rho0; by default 0.5..2 rho0 for a continuity density of a liquid, 0..2 rho0 for a summation
  density (free surfaces legitimately lower it), none for the ideal gas),
* fluid particle outside the domain,

the run stops (:class:`~taisph.SimulationDiverged`). The watchdog keeps a copy of the state on the
device every ``backup_every`` steps (one copy kernel; as many bytes as the state,
``sim.state.bytes_per_particle() * n``) and the time steps taken since; the solver being deterministic,
replaying those steps from the copy rebuilds the state of the step before the failure exactly
(the *last good state*). The simulation is left in that state, it is written as a checkpoint
when ``save_to`` is set, and the diagnosis names the particle, where it was, the step, and which
term of eq. (5) dominated its acceleration at the last good state: the pressure gradient
-sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij, the viscosity (Monaghan Pi_ij and/or Morris)
or gravity g, recomputed for that one particle by :meth:`Guard.terms`.
"""

import collections
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import taichi as ti

from . import runtime
from .errors import SimulationDiverged, TaisphError, bad
from .kernels import smoothing_length
from .physics import terms as pair_terms
from .scene import FLUID
from .scheme import pair_reach, pair_w

BIG_ID = 2 ** 31 - 1


@dataclass(frozen=True)
class Watchdog:
    """Settings of the watchdog (``Simulation(..., watchdog=Watchdog(...))``; True = defaults)."""

    enabled: bool = True
    rho_min: float | None = None  # lower density bound as a fraction of rho0 (None: default)
    rho_max: float | None = None  # upper bound, fraction of rho0 (None: default)
    check_domain: bool = True
    backup_every: int = 20  # steps between device copies of the state (replay length on failure)
    save_to: str | None = None  # checkpoint written with the last good state on failure

    def __post_init__(self):
        from .values import is_number, number

        number("watchdog.backup_every", self.backup_every, integer=True, lo=1)
        for name in ("rho_min", "rho_max"):
            v = getattr(self, name)
            if v is not None and not (is_number(v) and not math.isnan(v)):
                raise bad(f"watchdog.{name}", v, "None or a fraction of rho0 (-inf/inf: no bound)")
        if self.rho_min is not None and self.rho_max is not None and self.rho_min >= self.rho_max:
            raise bad("watchdog.rho_min", self.rho_min,
                      f"below watchdog.rho_max={self.rho_max!r} (the density bounds [min, max])")

    @classmethod
    def coerce(cls, value) -> "Watchdog":
        if isinstance(value, Watchdog):
            return value
        if value is None or value is True:
            return cls()
        if value is False:
            return cls(enabled=False)
        if isinstance(value, dict):
            return cls(**value)
        raise bad("watchdog", value, "True, False, a dict or a taisph.watchdog.Watchdog")

    def density_bounds(self, prm) -> tuple[float, float]:
        """Absolute (lo, hi) fluid density bounds for these solver parameters."""
        if prm.eos == "ideal_gas":
            lo, hi = 0.0, math.inf
        elif prm.continuity:
            lo, hi = 0.5, 2.0
        else:
            lo, hi = 0.0, 2.0
        if self.rho_min is not None:
            lo = float(self.rho_min)
        if self.rho_max is not None:
            hi = float(self.rho_max)
        return lo * prm.rho0, hi * prm.rho0


class StepTimes:
    """Wall time per step in bounded memory: count, first, total and the last 256 steps."""

    def __init__(self, keep: int = 256):
        self.count = 0
        self.first = float("nan")
        self.total = 0.0
        self.recent = collections.deque(maxlen=keep)

    def append(self, seconds: float) -> None:
        if self.count == 0:
            self.first = seconds
        else:
            self.recent.append(seconds)
        self.count += 1
        self.total += seconds

    def __len__(self):
        return self.count

    def median_recent(self) -> float:
        return float(np.median(self.recent)) if self.recent else self.first


@ti.data_oriented
class Guard:
    """The watchdog's kernels: domain and density scans, and the eq. (5) terms of one particle."""

    def __init__(self, fb, solver, lo, hi, rho_bounds):
        s = solver
        self.s = s
        self.n, self.dim = s.n, s.dim
        self.lo = tuple(float(v) for v in lo)
        self.hi = tuple(float(v) for v in hi)
        self.periodic = s.cells.periodic
        self.any_open = not all(self.periodic)
        self.rho_lo, self.rho_hi = float(rho_bounds[0]), float(rho_bounds[1])
        self.found = ti.field(ti.i32)
        fb.dense(ti.i, 2).place(self.found)
        # the terms with a share of the acceleration (eq. 5): pressure, viscosities, the user's
        self.force_terms = [t for t in s.terms if t.adds_force]
        self.n_terms = max(len(self.force_terms), 1)
        self.term_v = ti.Vector.field(s.dim, s.x.dtype)
        fb.dense(ti.i, self.n_terms).place(self.term_v)
        self.term_s = ti.field(s.x.dtype)
        fb.dense(ti.i, 4).place(self.term_s)

    # ------------------------------------------------------------------ scans
    @ti.kernel
    def _scan(self, which: ti.template(), value: float) -> ti.i32:
        """Fluid particles of this rank outside [lo, hi] on a non-periodic axis (``which`` =
        "domain"), or whose density equals ``value`` ("density"): count; lowest id in found[0]
        (deterministic)."""
        self.found[0] = BIG_ID
        count = 0
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            if self.s.kind[i] == FLUID and self.s.owned(i):
                hit = False
                if ti.static(which == "domain"):
                    hit = self.s.outside(self.s.x[i])  # the test the statistics count with
                else:
                    hit = self.s.rho[i] == value
                if hit:
                    ti.atomic_min(self.found[0], self.s.id[i])
                    count += 1
        return count

    def scan_domain(self) -> int:
        """Fluid particles outside the domain: count; lowest id in found[0]."""
        return self._scan("domain", 0.0)

    def scan_density(self, value: float) -> int:
        """Fluid particles whose density equals ``value`` (the extreme one of the stats)."""
        return self._scan("density", value)

    def check(self, stats, wd: Watchdog, reduce=None):
        """None, or {'kind', 'id', 'what'} for the first problem found after a step.
        ``reduce(count, lowest_id)``: a scan's result over every rank (MPI; collective)."""
        reduce = reduce or (lambda count, found: (count, found))
        from .scheme import S_OUT, S_RHO_MAX, S_RHO_MIN

        lo, hi = self.rho_lo, self.rho_hi
        rmin, rmax = float(stats[S_RHO_MIN]), float(stats[S_RHO_MAX])
        if rmin < lo or rmax > hi:
            # the particle farthest outside (relative to the bound it breaks)
            below = (lo - rmin) / lo if (rmin < lo and lo > 0) else -1.0
            above = (rmax - hi) / hi if rmax > hi else -1.0
            worst = stats[S_RHO_MIN] if below >= above else stats[S_RHO_MAX]
            pid = None
            if math.isfinite(worst):
                cnt, found = reduce(self.scan_density(worst), int(self.found.to_numpy()[0]))
                pid = found if cnt > 0 else None
            return {"kind": "density", "id": pid,
                    "what": f"a fluid density outside the bounds {lo:.6g}..{hi:.6g} "
                            f"(min {rmin:.6g}, max {rmax:.6g})"}
        if wd.check_domain and self.any_open and stats[S_OUT] > 0:
            cnt, pid = reduce(self.scan_domain(), int(self.found.to_numpy()[0]))
            if cnt > 0:
                return {"kind": "domain", "id": pid,
                        "what": f"{cnt} fluid particle(s) outside the domain {list(self.lo)} .. "
                                f"{list(self.hi)}"}
        return None

    # ------------------------------------------------------------------ eq. (5) term by term
    @ti.func
    def _terms_task(self, i, j, x_ij, r, acc: ti.template()):
        s = self.s
        reach = s.support * pair_reach(s, acc.h_i, s.h_of(j))
        if r < reach:
            acc.kernel_sum += s.m_of(j) / s.rho[j] * pair_w(s, r, acc.h_i, s.h_of(j))
        if j != i and r < reach:
            acc.count += 1.0
            acc.rmin = ti.min(acc.rmin, r / acc.h_i)
            # each term's share of m_j F_ij, from the scheme's own terms
            shares = pair_terms.shares(s, self.force_terms, s.row_pair(i, j, x_ij, r, acc), s.dim)
            m_j = s.m_of(j)
            for t in ti.static(range(len(self.force_terms))):
                for k in ti.static(range(s.dim)):
                    acc.f[t, k] += m_j * shares[self.force_terms[t].name][k]

    @ti.kernel
    def _terms(self, slot: ti.i32, ns: ti.i32, cutoff: float):
        s = self.s
        i = slot
        rho_i = s.rho[i]
        acc = ti.Struct(f=ti.Matrix.zero(float, self.n_terms, self.dim), count=0.0, rmin=1e30,
                        kernel_sum=0.0, h_i=s.h_of(i), v_i=s.v[i], rho_i=rho_i, P_i=s.pr2[i],
                        c_i=s.eos.sound_speed(rho_i, s.e_of(i)), L_i=s.L_of(i),
                        psi_i=s.psi_of(i))
        s.cells.for_each_neighbor(i, ns, cutoff, self._terms_task, acc)
        for t in ti.static(range(self.n_terms)):
            self.term_v[t] = ti.Vector([acc.f[t, k] for k in ti.static(range(self.dim))])
        self.term_s[0] = acc.count
        self.term_s[1] = acc.rmin
        self.term_s[2] = acc.kernel_sum
        self.term_s[3] = s.eos.sound_speed(rho_i, s.e_of(i))

    def terms(self, sim, pid: int) -> dict:
        """The terms of eq. (5) for particle ``pid`` at the current state (re-sorts the state by
        cell first, as a step does)."""
        sim.rebuild_neighbors()
        ids = sim.state.id.to_numpy()
        slot = int(np.flatnonzero(ids == pid)[0])
        ns = sim.cells.search_range(sim.max_support)
        if sim.solver.has_correction:  # L_i (eq. (79)), psi_i (eq. (81)) at the re-sorted state
            sim.solver.correction(sim.neighbors.search_range(sim.max_support), sim.max_support)
        self._terms(slot, ns, sim.max_support)
        tv = self.term_v.to_numpy().astype(np.float64)
        ts = self.term_s.to_numpy().astype(np.float64)
        g = np.asarray(sim.params.gravity, np.float64)
        h_i = float(smoothing_length(sim.params.alpha, sim.state.rad.to_numpy()[slot]
                                     if sim.state.rad is not None else sim.layout.rad_value))
        out = {"pressure": np.zeros(self.dim), "viscosity": np.zeros(self.dim)}
        for t, vec in zip(self.force_terms, tv):
            key = "viscosity" if t.name in ("artificial_viscosity", "laminar_viscosity") else t.name
            out[key] = out.get(key, 0.0) + vec
        out["gravity"] = g
        mags = {k: float(np.linalg.norm(v)) for k, v in out.items()}
        return {"vectors": {k: v.tolist() for k, v in out.items()}, "magnitudes": mags,
                "dominant": max(mags, key=mags.get) if max(mags.values()) > 0 else "none", "neighbours": int(ts[0]),
                "nearest_over_h": float(ts[1]) if ts[1] < 1e29 else None,
                "kernel_sum": float(ts[2]), "sound_speed": float(ts[3]), "h": h_i}


# ---------------------------------------------------------------------- on failure
def particle_row(sim, pid, owned=None):
    """x, v, rho, p and kind of particle ``pid`` in ``sim``'s state (``owned``: a mask of the
    slots to look in), or None."""
    raw = sim.state.to_numpy(["x", "v", "rho", "p", "id", "kind"])
    hit = raw["id"] == pid
    if owned is not None:
        hit &= owned
    slot = np.flatnonzero(hit)
    if len(slot) == 0:
        return None
    k = int(slot[0])
    return {"x": raw["x"][k].tolist(), "v": raw["v"][k].tolist(), "rho": float(raw["rho"][k]),
            "p": float(raw["p"][k]), "kind": "fluid" if raw["kind"][k] == FLUID else "wall"}


def largest_acceleration(fields, mask=None):
    """The fluid particle with the largest |a| among the captured ``fields`` (``mask``: the
    slots to consider): {"particle": id, "magnitude": |a|}."""
    a = np.asarray(fields["a"], np.float64)
    a = a.reshape(len(a), -1)
    fluid = np.asarray(fields["kind"]) == FLUID
    if mask is not None:
        fluid &= mask
    amag = np.where(fluid, np.linalg.norm(a, axis=1), -1.0)
    k = int(np.argmax(amag))
    return {"particle": int(fields["id"][k]), "magnitude": float(amag[k])}


def _fmt(v):
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:.4g}"


def _advice(diag) -> str:
    limits = diag.get("dt_limits_good") or {}
    dt = diag.get("dt_bad_step")
    if limits and dt:
        name = min(limits, key=limits.get)
        ratio = dt / limits[name]
        if ratio > 1.0:
            return (f"the step dt={dt:.4g} was {ratio:.3g}x the stable {name} limit "
                    f"{limits[name]:.4g}: lower dt (or set dt=None for the adaptive step)")
    terms = diag.get("terms") or {}
    dom = terms.get("dominant")
    if diag["kind"] == "domain":
        return ("a fluid particle left the domain: add walls on that side, enlarge the domain, "
                "or make that axis periodic")
    if dom == "pressure":
        near = terms.get("nearest_over_h")
        if near is not None and near < 0.5:
            return (f"particles got as close as {near:.2g} h: raise c0 (less compression), "
                    "add artificial viscosity (av_alpha) or lower dt")
        return "pressure forces dominated: raise c0 or lower dt (cfl)"
    if dom == "viscosity":
        return "viscous forces dominated: lower nu / av_alpha or lower dt"
    if dom == "gravity":
        return "gravity dominated (free fall): add walls below the fluid or enlarge the domain"
    return "lower dt (cfl) or check the scene with taisph.preflight.check(scene)"


def handle_divergence(sim, pid, what, kind):
    """Roll ``sim`` back to its last good state, diagnose ``pid``, save, raise SimulationDiverged."""
    step_bad, t_bad = sim.step_count, sim.t
    diag = {"kind": kind, "what": what, "step": step_bad, "t": t_bad, "particle": pid}
    if pid is not None and 0 <= pid < sim.n:
        diag["at_failure"] = sim._particle_row(pid)
    b = sim._backup
    cap = None
    if b is not None and step_bad > 0:
        diag["dt_bad_step"] = b["dts"][-1]
        sim._restore(b["cap"], "the watchdog's backup")
        sim._replaying = True
        try:
            for h in b["dts"][:-1]:
                sim._advance(h)
        finally:
            sim._replaying = False
        sim._backup = None
        cap = sim._capture()  # the last good state
        diag["good_step"], diag["good_t"] = sim.step_count, sim.t
        diag["dt_limits_good"] = dict(sim.dt_limits)
        diag["largest_acceleration"] = sim._largest_acceleration(cap)
    saved = None
    wd = sim.watchdog
    if cap is not None and wd.save_to:
        try:
            saved = Path(sim.checkpoint(wd.save_to, extra={"diverged": diag_json(diag)}))
            diag["checkpoint"] = str(saved)
        except TaisphError as exc:  # the diagnosis still goes out
            diag["checkpoint_error"] = str(exc)
    if cap is not None and pid is not None and 0 <= pid < sim.n:
        diag["at_good_state"] = sim._particle_row(pid)
        try:
            diag["terms"] = sim._diagnose(pid)
        finally:
            sim._restore(cap, "the last good state")
    diag["advice"] = _advice(diag)
    msg = format_diagnosis(diag)
    diag["message"] = msg
    if saved is not None and getattr(sim, "is_root", True):  # MPI: rank 0 writes it
        try:
            saved.with_suffix(".diagnosis.json").write_text(json.dumps(diag_json(diag), indent=2))
        except OSError as exc:  # the diagnosis still goes out (raising here on rank 0 alone
            diag["checkpoint_error"] = str(exc)  # would leave the other ranks waiting)
    exc = SimulationDiverged(msg)
    exc.diagnosis = diag
    exc.checkpoint = saved
    raise exc


def diag_json(diag):
    return json.loads(json.dumps(diag, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def format_diagnosis(d) -> str:
    parts = [f"taisph: the run produced {d['what']} at step {d['step']}, t={d['t']:.6g}"]
    pid = d.get("particle")
    row = d.get("at_failure")
    if pid is not None and row:
        parts.append(f"; particle id {pid} ({row['kind']}) at x={_fmt(row['x'])}, v={_fmt(row['v'])}, "
                     f"rho={row['rho']:.6g}")
    good = d.get("at_good_state")
    terms = d.get("terms")
    if good and terms:
        m = terms["magnitudes"]
        parts.append(f". At the last good state (step {d['good_step']}, t={d['good_t']:.6g}) it was at "
                     f"x={_fmt(good['x'])}, rho={good['rho']:.6g}, p={good['p']:.4g}; eq. (5) terms: "
                     f"|pressure|={m['pressure']:.3g}, |viscosity|={m['viscosity']:.3g}, "
                     f"|gravity|={m['gravity']:.3g}: "
                     + (f"the {terms['dominant']} term dominated " if terms["dominant"] != "none"
                        else "all zero, the particle had left its neighbours ")
                     + f"({terms['neighbours']} neighbours")
        if terms["nearest_over_h"] is not None:
            parts.append(f", nearest at {terms['nearest_over_h']:.2g} h")
        parts.append(")")
    elif "good_step" in d:
        parts.append(f". Last good state: step {d['good_step']}, t={d['good_t']:.6g}")
    parts.append(f". Advice: {d['advice']}")
    if d.get("checkpoint"):
        parts.append(f". Last good state saved to {d['checkpoint']}")
    elif d.get("checkpoint_error"):
        parts.append(f". The last good state could not be saved: {d['checkpoint_error']}")
    return "".join(parts)


__all__ = ["Watchdog", "Guard", "StepTimes", "handle_divergence", "format_diagnosis"]
