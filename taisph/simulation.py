"""Simulation: a scene's state, neighbour search, scheme and integrator, with run() and snapshot()."""
from __future__ import annotations

import copy
import dataclasses
import math
import time
import warnings

import numpy as np
import taichi as ti

from . import runtime
from . import preflight as preflight_mod
from .errors import TaisphError, bad
from .integrate import make_fused_step
from .kernels import make_kernel, max_support
from .neighbors import grid_shape
from .params import SolverParams
from .physics import terms as pair_terms
from .physics.eos import make_eos
from .scene import FLUID, Scene
from .stepper import StepSchedule, build_parts, fusable, leapfrog_drift  # noqa: F401
from .state import Layout, _np_dtype
from .watchdog import StepTimes, Watchdog


def _version() -> str:
    from . import __version__

    return __version__


# Cells are this much wider than the initial support, so that h read back in f32 (rounded up by
# one ulp) does not make the search visit 2 cells on each side instead of 1.
CELL_PAD = 1.0 + 1e-5
# Skin of the neighbour lists as a fraction of the kernel support (cells are this much wider):
# lists are rebuilt when 2 x the particles' largest displacement bound exceeds it.
NEIGHBOR_SKIN = 0.2


def resolve_skin(skin, support: float, lo, hi, periodic) -> float:
    """The skin fraction to use: ``skin`` (default NEIGHBOR_SKIN) checked, and lowered where a
    periodic axis would otherwise hold fewer than 3 cells of support x (1 + skin)."""
    skin = NEIGHBOR_SKIN if skin is None else skin
    if not (isinstance(skin, (int, float)) and 0 <= skin <= 1):
        raise bad("neighbor_skin", skin, "a fraction of the kernel support in 0..1 (0.2 is usual)")
    for k, per in enumerate(periodic):
        if per:
            skin = min(skin, (float(hi[k]) - float(lo[k])) / (3 * support * CELL_PAD) - 1 - 1e-9)
    return max(0.0, float(skin))


def resolve_half_pairs(half_pairs, dim: int, rad_field: bool = False) -> bool:
    """Whether the force pass evaluates each fluid pair once (pair terms stored in the lists,
    see :meth:`WCSPH.forces_body`) or from both sides. The results are the same bit for bit
    either way. Default (None): once with one radius, where it is faster (docs/performance.md,
    Performance), in 3-D only where the loops are serial and the pairs stored in SIMD lanes
    (one thread, each MPI rank: a 3-D step 73 against 101 ms on one thread). On Taichi's
    threads the 3-D pairs are evaluated from both sides, to keep the memory: storing them (in
    lanes) ran 2.14 against 1.46 M particle-steps/s in f32 and 1.57 against 1.39 in f64 on 2
    threads, for about twice the memory (peak RSS 529-562 against 296-320 MiB in f32, 698-729
    against 341-367 in f64; 3-D dam break, 248,378 particles, 2026-12-20,
    docs/performance.md); ``half_pairs=True`` chooses speed. From both sides with mixed radii, whose rows are padded to the
    largest support (mixed_radius_rest, measured: 2.5 against 3.0 M particle-steps/s)."""
    if half_pairs is None:
        return not rad_field and (dim < 3 or (runtime.serial_loops() and runtime.pair_lanes() >= 4))
    if not isinstance(half_pairs, (bool, np.bool_)):
        raise bad("half_pairs", half_pairs,
                  "True, False or None (automatic: True with one radius, in 3-D where the "
                  "loops are serial)")
    return bool(half_pairs)


def _uniform(a: np.ndarray) -> bool:
    return bool(np.all(a == a[0]))


# Compiled parts of closed Simulations, by compile-time key (Simulation.close)
POOL_SIZE = 4
POOL_BYTES = 256 * 2**20
_POOL: dict = {}


def _destroy(parts: dict) -> None:
    if parts.get("_tree") is not None:
        parts["_tree"].destroy()
        parts["neighbors"].destroy()
        if parts.get("_mirror") is not None:
            parts["_mirror"][0].destroy()


def clear_pool() -> None:
    """Free the compiled parts that closed Simulations left for reuse (:meth:`Simulation.close`)."""
    gen = runtime.generation()
    while _POOL:
        key, parts = _POOL.popitem()
        if key[0] == gen:
            _destroy(parts)


def _pool_key(sim, plan):
    """The key under which a closed Simulation's parts may serve another (None: not pooled:
    pair terms of one's own, whose code the key cannot see, or a large run)."""
    for key in [k for k in _POOL if k[0] != runtime.generation()]:
        del _POOL[key]  # of a runtime since reset: their fields are gone
    if sim.terms or sim.n * 8 * 40 > POOL_BYTES:
        return None
    import json

    return (runtime.generation(), sim.arch, sim.precision, json.dumps(plan["key"], sort_keys=True,
                                                                      default=repr))


class Simulation(StepSchedule):
    """Weakly-compressible SPH run of a :class:`~taisph.Scene`.

    ``Simulation(scene, arch="cpu"|"gpu", precision="f32"|"f64")`` validates the scene (a
    :class:`~taisph.TaisphError` before any kernel runs), allocates only the fields it needs,
    and computes the initial rates. ``step()`` advances one time step, ``run(t_end)`` to a time,
    ``snapshot()`` returns numpy arrays in scene order (by ``id``).

    ``neighbor_skin`` (default NEIGHBOR_SKIN = 0.2 of the kernel support) is the skin of the
    Verlet neighbour lists; 0 rebuilds them every step (the same results, bit for bit, only
    slower). ``half_pairs``: evaluate each fluid pair once and store its terms (None: with one
    radius, in 3-D only where the loops are serial, see :func:`resolve_half_pairs`);
    the same results, bit for bit.
    ``watchdog``: True, False or a :class:`~taisph.watchdog.Watchdog`.
    ``terms``: pair terms of one's own (:class:`taisph.physics.terms.PairTerm`), added to the
    scheme's on every path (rows, SIMD lanes, the fused step, MPI ranks); see
    ``demos/own_pair_term.py``.
    """

    def __init__(self, scene: Scene, arch: str = "cpu", precision: str = "f64", *,
                 preflight: bool = True, watchdog=True, neighbor_skin: float | None = None,
                 half_pairs: bool | None = None, terms=()):
        t0 = time.perf_counter()
        if not isinstance(scene, Scene):
            raise bad("scene", type(scene).__name__, "a taisph.Scene")
        arrays = scene.validate()
        self.terms = pair_terms.user_terms(terms)
        # host-side pre-flight check (taisph.preflight), before anything is compiled
        self.preflight = preflight_mod.run(scene, arrays) if preflight else []
        self.watchdog = Watchdog.coerce(watchdog)
        # the run owns a frozen copy: changing the caller's Scene afterwards changes nothing here
        # (nor in a checkpoint, which records this copy)
        self.scene = scene = copy.deepcopy(scene)
        from .resources import check_simulation

        check_simulation(len(arrays["kind"]), scene.dim, precision, scene.name)  # before Taichi
        self.arch, self.precision = arch, precision
        self._generation = runtime.ensure(arch, precision)
        self.real = ti.f32 if precision == "f32" else ti.f64
        self._real_np = np.float32 if precision == "f32" else np.float64
        dim = scene.dim
        kind = arrays["kind"]
        fluid = kind == FLUID
        self.n = len(kind)
        self.n_fluid = int(fluid.sum())
        self.n_wall = self.n - self.n_fluid
        self._options = {"neighbor_skin": neighbor_skin, "half_pairs": half_pairs,
                         "preflight": preflight}
        plan = self._plan(scene, arrays)
        self.params = prm = plan["params"]
        self.kernel = make_kernel(prm.kernel, dim)
        self.eos = make_eos(prm.eos, prm.rho0, prm.c0, prm.gamma, prm.background_pressure)
        self.layout = plan["layout"]
        self._initial_max_support = plan["max_support"]
        lo, hi = self.domain = plan["domain"]
        kind_dtype = ti.i8 if runtime.actual_arch() in ("x64", "arm64", "cuda") else ti.i32
        self.skin = plan["skin"]
        self.half_pairs = plan["half_pairs"]
        cell_size = plan["cell_size"]
        self._compiled_for = plan["key"]
        self._pool_key = _pool_key(self, plan)
        pooled = _POOL.pop(self._pool_key, None)
        if pooled is not None:  # a closed Simulation's compiled parts (close(), _POOL)
            self._adopt(pooled, scene, arrays, plan)
            self.init_seconds = time.perf_counter() - t0
            return
        # checked before the field builder opens: one left open breaks every later kernel
        grid_shape(dim, lo, hi, prm.periodic, cell_size)
        parts = build_parts(self.n, self.layout, prm, self.kernel, self.eos, self.real,
                            kind_dtype, lo, hi, cell_size, self.skin * self._initial_max_support,
                            self.half_pairs, self.terms, self.watchdog.density_bounds(prm))
        self.state, self.cells, self.neighbors = parts.state, parts.cells, parts.neighbors
        self.solver, self.guard, self.integrator = parts.solver, parts.guard, parts.integrator
        self._tree, self._permute = parts.tree, parts.permute
        self._fused_step = make_fused_step(self.solver, self.integrator, self.real)
        # steps that need no list rebuild, shift or Shepard run as one kernel, where that is
        # the same bits as the separate passes (runtime.fuse_steps: not on Vulkan)
        self._fuse = runtime.fuse_steps()
        self.state.load(arrays, self._real_np)

        self._mirror = None  # the device copy's fields and kernels (made on first use)
        self._start()
        self.init_seconds = time.perf_counter() - t0

    # ------------------------------------------------------------------ compile-time plan
    def _plan(self, scene: Scene, arrays: dict) -> dict:
        """What the kernels of ``scene`` are compiled for (``key``: the compile-time choices,
        by name) and the derived set-up (params, layout, domain, skin, cell size)."""
        dim = scene.dim
        kind = arrays["kind"]
        has_walls = bool((kind != FLUID).any())
        prm = SolverParams.from_scene(scene, has_walls)
        layout = Layout(
            dim=dim, continuity=prm.continuity, energy=prm.energy,
            rad_field=prm.radvary or not _uniform(arrays["rad"]),
            m_field=not _uniform(arrays["m"]),
            wall_velocity=has_walls and prm.nu > 0,
            rad_value=float(arrays["rad"][0]), m_value=float(arrays["m"][0]))
        support = max_support(prm.alpha, arrays["rad"])
        lo, hi = scene.resolved_domain(arrays, support)
        skin = resolve_skin(self._options["neighbor_skin"], support, lo, hi, prm.periodic)
        half = resolve_half_pairs(self._options["half_pairs"], dim, layout.rad_field)
        cell_size = support * (1 + skin) * CELL_PAD
        key = {"particles": len(kind), "dim": dim, "layout": dataclasses.asdict(layout),
               "kernel": prm.kernel, "eos": prm.eos, "alpha": prm.alpha,
               "density": prm.density, "energy": prm.energy, "radvary": prm.radvary,
               "artificial_viscosity": prm.artificial_viscosity, "av_form": prm.av_form,
               "av_walls": prm.av_walls,
               "conduction (> 0, with energy)": prm.energy and prm.conduction > 0,
               "h_pairing": prm.h_pairing, "pressure_form": prm.pressure_form,
               "gradient_correction": prm.gradient_correction,
               "kernel_sum_correction": prm.kernel_sum_correction,
               "viscous (nu > 0)": prm.nu > 0,
               "delta-SPH (delta > 0)": prm.continuity and prm.delta > 0,
               "shifting (> 0)": prm.shifting > 0, "walls": has_walls,
               "wall boxes": prm.wall_boxes,
               "periodic": tuple(prm.periodic),
               "domain": (tuple(float(v) for v in lo), tuple(float(v) for v in hi)),
               "neighbor skin": skin, "cell size": cell_size, "half_pairs": half,
               "terms": [t.name for t in self.terms],
               # what else the compiled code depends on: the lanes of the pair pass (an
               # environment choice) and the code of the standard terms (a lab may edit one)
               "pair lanes": runtime.pair_lanes(ti.f32 if self.precision == "f32" else ti.f64)
               if half else 0,
               "term code": pair_terms.code_key()}
        if prm.eos == "tait":
            key["gamma (Tait's exponent)"] = prm.gamma
        return {"params": prm, "layout": layout, "max_support": support, "domain": (lo, hi),
                "skin": skin, "half_pairs": half, "cell_size": cell_size, "key": key}

    _PARTS = ("kernel", "eos", "state", "cells", "neighbors", "solver", "guard", "integrator",
              "_tree", "_permute", "_fused_step", "_mirror")

    def _adopt(self, pooled: dict, scene, arrays, plan) -> None:
        """Take over a closed Simulation's compiled parts (same compile-time key) and start
        from ``scene`` as :meth:`reset` does."""
        for name in self._PARTS:
            setattr(self, name, pooled[name])
        self._fuse = runtime.fuse_steps()
        self._load(scene, arrays, plan)

    def _load(self, scene, arrays, plan) -> None:
        """The scene's state and runtime constants into the compiled parts; t = 0."""
        self.scene = copy.deepcopy(scene)  # the run's own, frozen copy
        self.n_fluid = int((arrays["kind"] == FLUID).sum())
        self.n_wall = self.n - self.n_fluid
        self.params = prm = plan["params"]
        self.solver.set_constants(prm)
        self.guard.rho_lo, self.guard.rho_hi = (float(v) for v in
                                                self.watchdog.density_bounds(prm))
        self.eos.rt_host = dict(self.solver.rt_host)
        self.state.load(arrays, self._real_np)
        self.neighbors.stale = True
        self.neighbors.disp = 0.0
        self._start()

    def reset(self, scene: Scene | None = None, **params) -> "Simulation":
        """Start again from ``scene`` (default: this one) with some scalar parameters changed
        (``params``: scene parameters, e.g. ``av_alpha=0.5, c0=30, gravity=(0, -5)``),
        reusing every compiled kernel: t = 0, step 0, the state loaded from the scene, the
        runtime constants (:mod:`taisph.physics.constants`: rho0, c0, background_pressure,
        av_alpha, av_beta, nu, delta, shifting, gravity, conduction, the ideal gas's gamma) and the
        host-side ones (cfl, dt, t_end, shepard_every, the watchdog's density bounds) set.
        The run that follows equals a new ``Simulation`` of that scene bit for bit.

        What is compiled in must stay: the particle count and layout (one radius / mass or
        several, their values), the domain and cells, the kernel, the EOS (and Tait's gamma),
        alpha, the density form, energy, and which terms are on (nu > 0 or 0, artificial
        viscosity on or off and its form, delta-SPH on or off, shifting on or off, conduction
        on or off); another choice raises a
        :class:`~taisph.TaisphError` naming what differs (create a new Simulation then)."""
        self._check_alive()
        if getattr(self, "_tree", None) is None:
            raise TaisphError("reset: this Simulation was closed; create a new one")
        scene = self.scene if scene is None else scene
        if not isinstance(scene, Scene):
            raise bad("scene", type(scene).__name__, "a taisph.Scene")
        if params:
            scene = scene.replace(**params)
        arrays = scene.validate()
        plan = self._plan(scene, arrays)
        old, new = self._compiled_for, plan["key"]
        diff = [f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in sorted(set(old) | set(new))
                if old.get(k) != new.get(k)]
        if diff:
            raise TaisphError("reset: the kernels of this Simulation were compiled for another "
                              "set-up (" + "; ".join(diff) + "); only scalar parameters that "
                              "need no new code may change: create a new taisph.Simulation")
        self.preflight = (preflight_mod.run(scene, arrays) if self._options["preflight"]
                          else [])
        self._load(scene, arrays, plan)
        return self

    def _start(self) -> None:
        """t = 0, step 0, the counters cleared, the initial rates and time step."""
        self.t = 0.0
        self.step_count = 0
        self.dt = None
        self.dt_limit = None
        self.dt_limits = {}
        self.max_support = self._initial_max_support
        self.stats = None
        self._step_times = StepTimes()
        self._rng_free = True
        self._backup = None  # the watchdog's last good state (device copy) and the dts since
        self._replaying = False
        self._dt_warned = any(f.code == "dt" for f in self.preflight)
        self.neighbor_rebuilds = 0
        self.neighbor_spills = 0
        self.evaluate()
        self._update_dt()

    # ------------------------------------------------------------------ internals
    def _check_alive(self):
        if getattr(self, "_tree", True) is None:
            raise TaisphError("this Simulation was closed (close()); create a new one")
        runtime.check_alive(self._generation, "Simulation",
                            f"create it again (it had arch={self.arch!r}, "
                            f"precision={self.precision!r}), or resume it from a checkpoint")

    def checkpoint(self, path, extra: dict | None = None):
        """Write a checkpoint of the current state to ``path`` (atomically); returns the path.

        ``extra`` (JSON-able) is stored as the checkpoint's ``run`` metadata. The file restores
        the run exactly: :meth:`from_checkpoint` then N steps equals N more steps here, bit for
        bit, on the same arch and precision (see :mod:`taisph.io.checkpoint` for the format)."""
        from .io import checkpoint as ck

        cap = self._capture()
        scene_meta, scene_arrays = ck.scene_record(self.scene)
        meta = {"taisph_version": _version(), "arch": self.arch, "precision": self.precision,
                "actual_arch": runtime.actual_arch(), "n": self.n, "dim": self.scene.dim,
                "t": cap["t"], "step": cap["step"], "dt": cap["dt"], "dt_limit": cap["dt_limit"],
                "dt_limits": cap["dt_limits"], "max_support": cap["max_support"],
                "fields": sorted(cap["fields"]), "layout": dataclasses.asdict(self.layout),
                "solver": dataclasses.asdict(self.params), "scene": scene_meta,
                "watchdog": dataclasses.asdict(self.watchdog), "run": extra or {},
                "terms": [t.name for t in self.terms]}
        arrays = {f"state.{k}": v for k, v in cap["fields"].items()}
        if cap["stats"] is not None:
            arrays["stats"] = cap["stats"]
        arrays.update(scene_arrays)
        out = ck.write_checkpoint(path, meta, arrays)
        ck.remove_parts(out)  # the parts of an MPI set this file replaced
        return out

    @classmethod
    def from_checkpoint(cls, path, arch: str | None = None, precision: str | None = None, *,
                        watchdog=None, terms=()) -> "Simulation":
        """Rebuild the run saved by :meth:`checkpoint` and restore its state exactly.

        ``arch`` / ``precision`` default to the checkpoint's; another precision converts the
        state (then the continuation is no longer bit-identical). The checkpoint's metadata is
        kept in ``sim.checkpoint_info``.

        ``path`` may also be the index of a set written by N MPI ranks
        (:meth:`taisph.parallel.DistributedSimulation.checkpoint`): its parts are read, verified
        and merged, and the run continues in one process exactly as on the N ranks."""
        from .io import checkpoint as ck

        meta, arrays = ck.read_checkpoint(path)
        name = str(path)
        terms = pair_terms.user_terms(terms)
        pair_terms.check_recorded(meta.get("terms", []), terms, name)
        try:
            scene = ck.scene_from_record(meta["scene"], arrays, name)
            if ck.is_set(meta):
                fields = ck.read_set_state(path, meta)
            else:
                fields = {k[len("state."):]: v for k, v in arrays.items() if k.startswith("state.")}
            cap = {"fields": fields, "stats": arrays.get("stats"), "t": meta["t"],
                   "step": meta["step"], "dt": meta["dt"], "dt_limit": meta["dt_limit"],
                   "dt_limits": meta["dt_limits"], "max_support": meta["max_support"]}
        except KeyError as exc:
            raise TaisphError(f"checkpoint {name!r}: damaged, the entry {exc.args[0]!r} is missing") from None
        for fname, a in fields.items():
            if np.asarray(a).dtype.kind == "f" and not np.all(np.isfinite(a)):
                i = int(np.argmax(~np.all(np.isfinite(np.asarray(a).reshape(len(a), -1)), axis=1)))
                raise TaisphError(f"checkpoint {name!r}: its state field {fname!r} holds "
                                  f"{np.asarray(a)[i].tolist()} (slot {i}): a checkpoint holds finite "
                                  "values only; resume from an earlier one")
        if watchdog is None:
            wd = meta.get("watchdog")
            try:
                watchdog = Watchdog(**wd) if isinstance(wd, dict) and wd else True
            except TypeError as exc:
                raise TaisphError(f"checkpoint {name!r}: damaged metadata: watchdog {wd!r} "
                                  f"({exc})") from None
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="taisph: fixed dt")  # said at the start
            sim = cls(scene, arch=arch or meta["arch"], precision=precision or meta["precision"],
                      preflight=False, watchdog=watchdog, terms=terms)
        if ck.is_set(meta):  # parts hold the persistent fields (+ p); the scratch ones start at 0
            for fname, (f, comps, persistent) in sim.state._fields.items():
                if fname not in fields and not persistent:
                    shape = (sim.n, comps) if isinstance(f, ti.MatrixField) else (sim.n,)
                    fields[fname] = np.zeros(shape, _np_dtype(f.dtype))
        sim._restore(cap, f"checkpoint {name!r}")
        sim.checkpoint_info = meta
        return sim

    # ------------------------------------------------------------------ public API
    def run(self, t_end: float | None = None, *, steps: int | None = None, every: float | None = None,
            callback=None, checkpoint_every: float | None = None, checkpoint=None,
            progress: bool = False) -> "Simulation":
        """Advance to ``t_end`` (default the scene's) or by ``steps`` steps. The last step is
        shortened to land on t_end. ``callback(sim)`` is called every ``every`` of simulated time
        (at t = k every, k = 1, 2, ...; and at the end when ``every`` is None).

        ``checkpoint_every`` writes a checkpoint at t = k checkpoint_every to ``checkpoint`` (a
        path, rewritten atomically each time, or a callable ``checkpoint(sim)``). Output times
        are multiples of the interval in absolute simulated time, so a run resumed from a
        checkpoint takes exactly the steps the uninterrupted run takes.

        ``progress=True`` shows a bar (:mod:`taisph.progress`, tqdm: a terminal line or a
        notebook widget) whose ETA leaves out the first step's compile time, shown apart."""
        if steps is not None:
            from .values import is_number

            if not is_number(steps) or not math.isfinite(steps) or int(steps) != steps or steps < 0:
                raise bad("steps", steps, "a non-negative integer")
            bar = self._progress(progress, None, int(steps))
            try:
                for _ in range(int(steps)):
                    self.step()
                    bar.update(self)
            finally:
                bar.close()
            return self
        from .values import number

        if t_end is not None:
            number("t_end", t_end)
        for name, value in (("every", every), ("checkpoint_every", checkpoint_every)):
            if value is not None:
                number(name, value, lo=0, lo_open=True)
        t_end = self.scene.t_end if t_end is None else float(t_end)
        if not math.isfinite(t_end) or t_end < self.t:
            raise bad("t_end", t_end, f"a finite time >= the current t={self.t:.6g}")
        if every is not None and not (every > 0 and math.isfinite(every)):
            raise bad("every", every, "a positive simulated-time interval")
        if checkpoint_every is not None:
            if not (checkpoint_every > 0 and math.isfinite(checkpoint_every)):
                raise bad("checkpoint_every", checkpoint_every, "a positive simulated-time interval")
            if checkpoint is None:
                raise bad("checkpoint", None, "a path or a callable when checkpoint_every is given")
        if checkpoint is not None and not callable(checkpoint):
            ck_path = checkpoint
            checkpoint = lambda s: s.checkpoint(ck_path)  # noqa: E731
        eps = 1e-12 * max(1.0, abs(t_end))

        def next_time(interval):
            if interval is None:
                return math.inf
            k = math.floor((self.t + eps) / interval) + 1
            return k * interval

        next_out, next_ck = next_time(every), next_time(checkpoint_every)
        bar = self._progress(progress, t_end, None)
        try:
            while self.t < t_end - eps:
                target = min(t_end, next_out, next_ck)
                h = min(self.dt, target - self.t)
                self.step(h if h < self.dt else None)
                bar.update(self)
                if self.t >= next_out - eps:
                    if callback is not None:
                        callback(self)
                    next_out = next_time(every)
                if self.t >= next_ck - eps:
                    checkpoint(self)
                    next_ck = next_time(checkpoint_every)
        finally:
            bar.close()
        if callback is not None and every is None:
            callback(self)
        return self

    def _progress(self, progress, t_end, steps):
        from .progress import RunProgress

        if not isinstance(progress, (bool, np.bool_)):
            raise bad("progress", progress, "True or False")
        return RunProgress(self.t if t_end is None else t_end, bool(progress), sim=self,
                           steps=steps, desc=self.scene.name)

    def snapshot(self) -> dict:
        """The state as numpy arrays in scene order (sorted by ``id``), plus ``t`` and ``step``.

        Keys: id, x, v, a, rho, p, m, rad, kind (0 fluid, 1 wall), e (energy scenes only).
        """
        self._check_alive()
        names = ["x", "v", "a", "rho", "p", "kind", "id", "rad", "m"]
        if self.layout.energy:
            names.append("e")
        raw = self.state.to_numpy(names)
        order = np.argsort(raw["id"], kind="stable")
        out = {k: raw[k][order] for k in names}
        out["kind"] = out["kind"].astype(np.int8)
        out["id"] = out["id"].astype(np.int32)
        out["t"] = np.float64(self.t)
        out["step"] = np.int64(self.step_count)
        return out

    @property
    def fields(self) -> list[str]:
        """Names of the allocated per-particle state fields."""
        return self.state.field_names

    def totals(self) -> dict:
        """Conserved quantities of the fluid, in numpy (deterministic): mass, momentum,
        kinetic and internal energy, and potential energy in the gravity field."""
        s = self.snapshot()
        f = s["kind"] == FLUID
        m = s["m"][f].astype(np.float64)
        v = s["v"][f].astype(np.float64)
        x = s["x"][f].astype(np.float64)
        out = {"mass": float(m.sum()), "momentum": (m[:, None] * v).sum(axis=0),
               "kinetic": float(0.5 * np.sum(m * np.sum(v * v, axis=1)))}
        out["internal"] = float(np.sum(m * s["e"][f])) if "e" in s else 0.0
        g = np.asarray(self.params.gravity)
        out["potential"] = float(-np.sum(m * (x @ g)))
        return out

    def timing(self) -> dict:
        """Wall-clock figures: init (allocation + first evaluation), the first step (which
        compiles the integrator), the median of the other (recent) steps and the total time
        spent stepping. Kept in bounded memory (:class:`taisph.watchdog.StepTimes`)."""
        st = self._step_times
        first = st.first if len(st) else float("nan")
        steady = st.median_recent() if len(st) > 1 else first
        startup = self.init_seconds + first
        return {"init_seconds": self.init_seconds, "first_step_seconds": first,
                "median_step_seconds": steady,
                "compile_seconds": max(0.0, startup - 2 * steady) if len(st) else self.init_seconds,
                "steps_timed": len(st), "stepping_seconds": st.total}

    def close(self) -> None:
        """Free the Taichi memory of this simulation. Taichi keeps compiled kernels for the
        life of its runtime, so the compiled parts of a small run (under POOL_BYTES of fields)
        are kept instead for the next Simulation of an equal-shaped scene (the same
        compile-time key, :meth:`reset`): it reuses them, compiling nothing, and memory stays
        flat over Simulations made and closed in one process (tests/test_reruns.py). At most
        POOL_SIZE sets are kept; :func:`clear_pool` frees them."""
        if getattr(self, "_tree", None) is not None and runtime.generation() == self._generation:
            key = getattr(self, "_pool_key", None)
            if key is not None:
                _POOL.pop(key, None)
                _POOL[key] = {name: getattr(self, name) for name in self._PARTS}
                while len(_POOL) > POOL_SIZE:
                    _destroy(_POOL.pop(next(iter(_POOL))))
            else:
                _destroy({name: getattr(self, name, None) for name in self._PARTS})
        self._tree = None
        self._mirror = None

    # ------------------------------------------------------------------ display (Jupyter)
    def image(self, size=(640, 360), color_by: str = "speed", **kw) -> np.ndarray:
        """The current state drawn as an (h, w, 3) uint8 picture (:func:`taisph.render.image`)."""
        from .render.display import image

        return image(self, size=size, color_by=color_by, **kw)

    def show(self, size=(640, 360), color_by: str = "speed", **kw):
        """Show the current state inline in Jupyter (:func:`taisph.render.show`)."""
        from .render.display import show

        return show(self, size=size, color_by=color_by, **kw)

    def animate(self, t_end: float | None = None, **kw):
        """Run to ``t_end`` taking frames and return an inline animation with one colour range
        over the run (:func:`taisph.render.animate`: ``every``, ``frames``, ``fmt``, ...)."""
        from .render.display import animate

        return animate(self, t_end, **kw)

    def _repr_png_(self):
        """Jupyter shows a Simulation as a picture of its state (None, i.e. text only, once its
        runtime or fields are gone)."""
        if self._tree is None or runtime.generation() != self._generation:
            return None
        from .render.png import write_png

        return write_png(None, self.image(size=(480, 270)))

    def __repr__(self):
        return (f"Simulation({self.scene.name!r}, dim={self.scene.dim}, n={self.n} "
                f"({self.n_fluid} fluid, {self.n_wall} wall), t={self.t:.4g}, step={self.step_count})")
