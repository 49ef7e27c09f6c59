"""One step schedule and one builder, shared by :class:`taisph.Simulation` and each rank of
:class:`taisph.parallel.DistributedSimulation`.

:func:`build_parts` places one state and compiles what runs over it (cells, neighbour lists,
the scheme with its pair terms, the watchdog's kernels, the leap-frog). :class:`StepSchedule`
is the step, read top to bottom (:meth:`StepSchedule._advance`): the predictor, the ghost
exchange, the right-hand side, the corrector, shifting, the Shepard filter, the statistics and
the time step, with the watchdog's backup and diagnosis. Where a distributed run differs it
does so through hooks that do nothing in one process: ``_exchange`` (refresh the ghosts),
``_before_step`` (re-decompose when the ghost layer gets thin), ``_moved`` (the displacement
bounds), ``_reduce`` (the statistics over all ranks), ``_fused`` (one kernel, or two with the
exchange between) and ``_reduce_found`` (the watchdog's particle search).
"""
from __future__ import annotations

import math
import time
import warnings
from types import SimpleNamespace

import numpy as np
import taichi as ti

from . import runtime
from .errors import SimulationDiverged, TaisphError, bad
from .integrate import LeapFrog
from .neighbors import CellList, VerletList
from .scene import FLUID, WALL
from .scheme import S_AMAX, S_BAD, S_BAD_INDEX, S_HMAX, S_VMAX, WCSPH, FluidWallMask
from .state import ParticleState, _np_dtype
from .watchdog import Guard


def leapfrog_drift(h: float, stats) -> float:
    """Bound on any particle's displacement in a step of ``h``, |dt v + dt^2 a / 2| (with a
    margin for round-off), from the statistics' v_max and a_max (eq. (45))."""
    return 1.0001 * (h * float(stats[S_VMAX]) + 0.5 * h * h * float(stats[S_AMAX]))


def fusable(neighbors, support: float, params, next_step: int) -> bool:
    """Whether the step to ``next_step`` may run as one kernel (``make_fused_step``): the lists
    hold every pair (a row that did not fit would read v_j and rho_j while they are corrected),
    and no shift or Shepard filter follows it."""
    every = params.shepard_every
    return (neighbors.complete(support) and not params.shifting > 0
            and not (every and next_step % every == 0))


def build_parts(n, layout, params, kernel, eos, real, kind_dtype, lo, hi, cell_size,
                skin_length, half_pairs, terms, rho_bounds, void_kind=None, extra=None):
    """Place a state of ``n`` slots and build what runs over it, in one field tree: the state,
    the cell list (``void_kind``: slots of that kind binned apart, for MPI ranks), the Verlet
    lists, the scheme (:class:`WCSPH` with the pair terms), the watchdog's kernels
    (:class:`Guard`), then ``extra(fb)`` (more fields of the caller's). Returns a namespace
    with state, cells, neighbors, solver, guard, integrator, permute, tree."""
    p = SimpleNamespace()
    with runtime.deferred_interrupt():  # a builder left open breaks every later kernel
        fb = ti.FieldsBuilder()
        try:
            p.state = ParticleState(fb, n, layout, real, kind_dtype)
            more = {} if void_kind is None else {"kind": p.state.kind, "void_kind": void_kind}
            p.cells = CellList(fb, p.state.x, p.state.id, n, layout.dim, lo, hi,
                               params.periodic, cell_size, **more)
            p.neighbors = VerletList(fb, p.cells, FluidWallMask(p.state.kind), n,
                                     skin_length=skin_length, on_ranks=void_kind is not None)
            p.solver = WCSPH(fb, params, p.state, p.cells, kernel, eos, real,
                             search=p.neighbors, half_pairs=half_pairs, terms=terms)
            p.guard = Guard(fb, p.solver, lo, hi, rho_bounds)
            if extra is not None:
                extra(fb)
        finally:
            p.tree = fb.finalize()
    p.solver.set_constants(params)  # the runtime constants (physics/constants.py)
    p.integrator = LeapFrog(p.solver)
    p.permute = p.state.make_permute_kernel(p.cells.order)
    return p


class StepSchedule:
    """The step of a run (mixed into Simulation and DistributedSimulation). Expects ``state``,
    ``cells``, ``neighbors``, ``solver``, ``guard``, ``integrator``, ``params``, ``kernel``,
    ``watchdog`` and the counters (t, step_count, dt, stats, max_support, ...)."""

    # ------------------------------------------------------------------ hooks (one process)
    def _exchange(self) -> None:
        """Refresh the ghosts from their owners (MPI); nothing in one process."""

    def _before_step(self, drift: float) -> None:
        """Before a step whose particles move by at most ``drift`` (MPI: re-decompose)."""

    def _moved(self, displacement: float) -> None:
        """Add a bound on how far any particle moved (the lists' skin rule, eq. (46))."""
        self.neighbors.moved(displacement)

    def _reduce(self, stats):
        """The statistics over every rank (MPI); as they are in one process."""
        return stats

    def _reduce_found(self, count: int, found: int):
        """A watchdog scan's (count, lowest id) over every rank (MPI)."""
        return count, found

    def _fused(self, h: float) -> None:
        """A step whose lists stay valid, as one kernel (``make_fused_step``)."""
        self._fused_step(h, self.neighbors.search_range(self.max_support), self.max_support,
                         self.solver.stats_out)

    def _lists_rebuilt(self) -> None:
        """After the state was re-ordered by cell (MPI: the tag -> slot map)."""

    _spill_remedy = ""  # what the lists' overflow warnings add (MPI: they are sized again)

    # the watchdog's diagnosis (taisph.watchdog.handle_divergence); MPI: on the owner rank
    def _particle_row(self, pid):
        from .watchdog import particle_row

        return particle_row(self, pid)

    def _largest_acceleration(self, cap):
        from .watchdog import largest_acceleration

        return largest_acceleration(cap["fields"])

    def _diagnose(self, pid):
        return self.guard.terms(self, pid)

    def bytes_per_particle(self) -> int:
        """Bytes per particle (per slot of this rank, under MPI) of the allocated fields: the
        state (see :mod:`taisph.state`) and the neighbour lists with their pair slots
        (:meth:`VerletList.bytes_allocated`)."""
        return self.state.bytes_per_particle() + -(-self.neighbors.bytes_allocated() // self.state.n)

    # ------------------------------------------------------------------ the step
    def step(self, dt: float | None = None) -> float:
        """Advance one time step (the adaptive or fixed dt, or ``dt``); returns the dt used."""
        self._check_alive()
        t0 = time.perf_counter()
        h = float(self.dt if dt is None else dt)
        if not (h > 0 and math.isfinite(h)):
            raise bad("dt", dt, "a positive, finite time step")
        # Ctrl-C waits for the step's end: the state and t/step change together or not at all
        with runtime.deferred_interrupt():
            wd = self.watchdog
            if wd.enabled and not self._replaying:
                b = self._backup
                if b is None or self.step_count - b["cap"]["step"] >= wd.backup_every:
                    self._backup = b = {"cap": self._capture(device=True), "dts": []}
                b["dts"].append(h)
            self._advance(h)
        self._step_times.append(time.perf_counter() - t0)
        return h

    def _advance(self, h: float) -> None:
        """One step of leap-frog (eqs. (38), (39)): predict, exchange, evaluate, correct; then
        shifting (eqs. (36), (37)), the Shepard filter (eq. (16)) and the new time step."""
        drift = leapfrog_drift(h, self.stats)
        self._before_step(drift)
        self._moved(drift)
        if self._fuse and fusable(self.neighbors, self.max_support, self.params,
                                  self.step_count + 1):
            self._fused(h)
            self.step_count += 1
            self.t += h
            self._update_dt(self.solver.stats_out)
            return
        self.integrator.predict(h)
        self._exchange()
        self.evaluate()
        self.integrator.correct(h)
        if self.params.shifting > 0:
            self._exchange()
            self.solver.shift(self.neighbors.search_range(self.max_support), self.max_support)
            # a shift moves a particle by at most 0.1 h_i
            self._moved(0.1001 * self.max_support / self.kernel.support)
        self.step_count += 1
        self.t += h
        if self.params.shepard_every and self.step_count % self.params.shepard_every == 0:
            self._exchange()
            self.solver.shepard(self.neighbors.search_range(self.max_support), self.max_support)
        self._update_dt()


    def rebuild_neighbors(self) -> None:
        """Bin into cells, re-order the state by cell and rebuild the neighbour lists (for the
        current support plus the skin)."""
        self.cells.build()
        self._permute()
        self._lists_rebuilt()
        nl = self.neighbors
        had_pair_spills = nl.pair_spills
        spills = nl.build(self.max_support)
        if spills and not self.neighbor_spills:
            warnings.warn(f"taisph: {spills} particles do not fit the neighbour lists "
                          f"({self.neighbors.capacity} entries, sized at their first build); "
                          f"they use the slower cell search{self._spill_remedy}", RuntimeWarning,
                          stacklevel=3)
        self.neighbor_spills = spills
        if nl.pair_spills and not had_pair_spills:
            warnings.warn(f"taisph: {nl.pair_spills} fluid pairs have no pair slot ({nl.pair_slots} "
                          "slots, sized at the lists' first build); both of their "
                          "rows evaluate them and the steps run as separate kernels (the same "
                          f"results, slower){self._spill_remedy}", RuntimeWarning, stacklevel=3)
        self.neighbor_rebuilds += 1

    def evaluate(self) -> None:
        """Evaluate the right-hand side at the current state (rebuilding the neighbour lists
        first when the particles may have moved past their skin)."""
        if not self.neighbors.valid(self.max_support):
            self.rebuild_neighbors()
        ns = self.neighbors.search_range(self.max_support)
        cut = self.max_support
        s = self.solver
        if s.summation:
            s.density_summation(ns, cut)
        s.pressure_and_walls(ns, cut)
        if s.has_correction:
            s.correction(ns, cut)
        s.forces(ns, cut)

    def _update_dt(self, vec=None) -> None:
        s = self.solver
        st = self._reduce(s.reduce_stats(vec))
        s.stats_host = st
        self.stats = st
        if st[S_BAD] > 0:
            self._diverged(int(st[S_BAD_INDEX]), "a NaN or Inf value", "nan")
        if self.watchdog.enabled and not self._replaying and self.step_count > 0:
            problem = self.guard.check(st, self.watchdog, self._reduce_found)
            if problem is not None:
                self._diverged(problem["id"], problem["what"], problem["kind"])
        self.max_support = self.kernel.support * float(st[S_HMAX])
        limits = s.time_step_limits(st)
        self.dt_limits = limits
        name = min(limits, key=limits.get)
        stable = limits[name]
        if self.params.dt is not None:
            self.dt = self.params.dt
            self.dt_limit = "fixed"
            if self.params.dt > stable and self.step_count == 0 and not self._dt_warned:
                warnings.warn(
                    f"taisph: fixed dt={self.params.dt:.4g} is above the stable {name} limit "
                    f"{stable:.4g}", RuntimeWarning, stacklevel=3)
        else:
            self.dt = stable
            self.dt_limit = name
        if not (self.dt > 0 and math.isfinite(self.dt)):
            self._diverged(None, f"a time step of {self.dt!r} ({name} limit)", "dt")

    def _diverged(self, pid, what, kind="nan"):
        """Stop the run: roll back to the last good state, diagnose, save, raise (watchdog)."""
        if self._replaying:
            raise SimulationDiverged(f"taisph: the replay of the last steps diverged again ({what})")
        from .watchdog import handle_divergence

        handle_divergence(self, pid, what, kind)

    # ------------------------------------------------------------------ exact state transfer
    def _capture(self, device: bool = False) -> dict:
        """Every allocated state field as stored (slot order, full precision), and the
        time-step state: what restores the run bit for bit (see :mod:`taisph.io.checkpoint`).
        ``device=True`` copies the fields into a mirror on the device instead (one kernel, no
        transfer: the watchdog's backup); only the last such copy is kept."""
        self._check_alive()
        if device:
            self._device_copy()[1]()
            fields = "device"
        else:
            fields = {name: f.to_numpy() for name, (f, _, _) in self.state._fields.items()}
        return {"fields": fields, "stats": None if self.stats is None else np.array(self.stats),
                "t": self.t, "step": self.step_count, "dt": self.dt, "dt_limit": self.dt_limit,
                "dt_limits": dict(self.dt_limits), "max_support": self.max_support}

    def _device_copy(self):
        """(tree, save, load) of the device mirror of the state fields, made on first use."""
        if self._mirror is None:
            with runtime.deferred_interrupt():
                fb = ti.FieldsBuilder()
                src, dst = [], []
                for f, comps, _ in self.state._fields.values():
                    g = (ti.Vector.field(comps, f.dtype) if isinstance(f, ti.MatrixField)
                         else ti.field(f.dtype))
                    fb.dense(ti.i, self.state.n).place(g)
                    src.append(f)
                    dst.append(g)
                tree = fb.finalize()
            n, nf = self.state.n, len(src)

            def copy(a, b):
                @ti.kernel
                def run():
                    if ti.static(runtime.serial_loops()):
                        ti.loop_config(serialize=True)
                    for i in range(n):
                        for q in ti.static(range(nf)):
                            b[q][i] = a[q][i]

                return run

            self._mirror = (tree, copy(src, dst), copy(dst, src))  # (tree, save, load)
        return self._mirror

    def _restore(self, cap: dict, source: str = "state") -> None:
        self._check_alive()
        if isinstance(cap["fields"], str):  # the device mirror (a watchdog backup)
            self._device_copy()[2]()
            self._restore_counters(cap)
            return
        have = set(self.state._fields)
        got = set(cap["fields"])
        if have != got:
            missing = sorted(have - got) or sorted(got - have)
            raise TaisphError(f"{source}: state fields {sorted(got)} do not match this scene's "
                              f"{sorted(have)} (differs in {missing[0]!r})")
        for name, (f, comps, _) in self.state._fields.items():  # check all before writing any
            a = cap["fields"][name]
            want = (self.state.n, comps) if isinstance(f, ti.MatrixField) else (self.state.n,)
            if a.shape != want:
                raise TaisphError(f"{source}: state field {name!r} has shape {a.shape}, "
                                  f"this scene needs {want}")
        if not self.layout.ghosts:  # (a rank's slots hold ghosts and free slots too)
            ids = np.asarray(cap["fields"]["id"])
            if not np.array_equal(np.sort(ids), np.arange(self.n)):
                raise TaisphError(f"{source}: state field 'id' is not a permutation of "
                                  f"0..{self.n - 1}")
            if not np.all(np.isin(cap["fields"]["kind"], (FLUID, WALL))):
                raise TaisphError(f"{source}: state field 'kind' holds values other than 0 "
                                  "(fluid) and 1 (wall)")
        for name, (f, comps, _) in self.state._fields.items():
            f.from_numpy(np.ascontiguousarray(cap["fields"][name], dtype=_np_dtype(f.dtype)))
        self._restore_counters(cap)

    def _restore_counters(self, cap: dict) -> None:
        self.t = float(cap["t"])
        self.step_count = int(cap["step"])
        self.dt = None if cap["dt"] is None else float(cap["dt"])
        self.dt_limit = cap["dt_limit"]
        self.dt_limits = {k: float(v) for k, v in cap["dt_limits"].items()}
        self.max_support = float(cap["max_support"])
        self.stats = None if cap["stats"] is None else np.array(cap["stats"])
        if self.stats is not None:
            self.solver.stats_host = self.stats.copy()
        self.neighbors.stale = True  # the state's slot order is the captured one

