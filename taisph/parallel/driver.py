"""The distributed driver: one :class:`DistributedSimulation` per MPI rank, slabs along one axis.

Each rank holds a fixed-capacity local state (its owned particles, the ghosts of its neighbours,
and unused ``VOID`` slots) built from the same components as :class:`taisph.Simulation`
(``ParticleState``, ``CellList``, ``WCSPH``, ``LeapFrog``), on the *global* cell grid: the same
origin and cell size as a one-process run of the scene. Every neighbour pass visits a particle's
neighbours cell by cell and, inside a cell, by ``id`` (see :mod:`taisph.neighbors`), so when a
rank holds every particle within reach of its owned ones the sums are taken in the same order as
in one process and the result is the one-process result, bit for bit.

One step (the one-process order, with one exchange added):

1. re-decompose when needed (below): new balanced cuts, migration, new ghost lists;
2. ``predict`` (owned fluid only);
3. **forward exchange**: each rank sends its neighbours the ghost message
   (:func:`taisph.parallel.layouts.ghost_message`: AtomVecSPH2's forward layout + velocity);
4. evaluate: cell sort, [summation density], EOS of all fluid (ghosts included: p is a function
   of the received rho and e, so the owner's and the ghost's p agree exactly), Adami walls of all
   walls (ghosts included), forces of owned fluid;
5. ``correct`` (owned fluid only); [Shepard: forward exchange, then the filter];
6. time-step statistics of the owned particles, reduced over the ranks (max/min: exact).

**One exchange per step, with a wider ghost layer.** The force pass reads p and rho of wall
neighbours, which the Adami pass computes from *their* fluid neighbours. Rather than a second
message per step (wall p, rho after the wall pass), the ghost layer is made as wide as the chain
of passes that read neighbours' results: 2 supports with continuity density (walls, forces),
3 with summation (density, walls, forces), plus a skin. Ghost walls and ghost fluid then compute
their own p and rho from complete neighbourhoods, and one synchronisation per step suffices
(at scale the exchange is latency-bound: one message instead of two per neighbour and step).

**Re-decomposition, with a skin.** Ghost lists are rebuilt when the particles may have moved more
than half the skin since the last rebuild, by the exact bound |dx| <= dt v_max + dt^2/2 a_max
of the leap-frog drift summed over the steps (v_max, a_max are the global statistics), or when a
growing h_max (``radvary``) eats the skin. A rebuild re-balances the cuts on a histogram of the
particle count (all the water of a dam break starts on one side), migrates the particles that
changed owner with their full state (:func:`~taisph.parallel.layouts.migration_message`), and
sends the new ghosts' border message (id, kind).

Snapshots are gathered on rank 0 and ordered by ``id``: the same arrays as ``Simulation.snapshot``.
:meth:`DistributedSimulation.gather` gathers any set of fields.

Checkpoints are not gathered: :meth:`DistributedSimulation.checkpoint` writes one file per rank
(its owned particles' migration message, i.e. every persistent field, and p) and an index that
taisph reads back as one (:mod:`taisph.io.checkpoint`, "Sets").
:meth:`DistributedSimulation.from_checkpoint` restarts a set of any rank count, or a one-process
checkpoint, on any number of ranks: each rank reads a share of the parts, the cuts are balanced
on the checkpoint's positions and the particles migrate to their owners. The rates (a, drho, de)
travel with them, so the next step is exactly the one the checkpointed run would have taken.
"""

import copy
import math
import os
import time
from pathlib import Path

import numpy as np
import taichi as ti

from .. import neighbors as lists, runtime
from ..errors import TaisphError, bad
from ..integrate import make_fused_step
from ..kernels import make_kernel, max_support
from ..params import SolverParams
from ..physics import terms as pair_terms
from ..physics.eos import make_eos
from ..scene import FLUID, Scene
from ..scheme import (S_ACOUSTIC, S_AMAX, S_BAD, S_BAD_INDEX, S_HMAX, S_HMIN, S_RHO_MAX,
                      S_RHO_MIN, S_VMAX)
from ..simulation import CELL_PAD, Simulation, _uniform, resolve_half_pairs, resolve_skin
from ..stepper import StepSchedule, build_parts
from ..watchdog import StepTimes, Watchdog
from ..state import VOID, Layout
from . import layouts as L
from .decomposition import Slabs, check_ranks, choose_axis, most_ranks, one_process_options

VOID_ID = 2**31 - 1
# the balance's cost of a particle besides its list entries (predict, EOS, corrector, statistics,
# the cell sort), in units of a typical fluid row
ROW_BASE = 0.1
# an entry of a wall particle's row is a fluid-wall pair: evaluated in full in the fluid row
# (stored fluid pairs are shared by two rows) and summed again by the wall pass
WALL_ROW_WEIGHT = 3.0
_MAX_STATS = (S_VMAX, S_AMAX, S_HMAX, S_RHO_MAX, S_BAD)
_MIN_STATS = (S_ACOUSTIC, S_HMIN, S_RHO_MIN, S_BAD_INDEX)


class _Local:
    """One rank's fixed-capacity state and the solver compiled over it."""

    def __init__(self, capacity, params, layout, kernel, eos, real, kind_dtype, lo, hi,
                 cell_size, ghost_msg, skin_length, half_pairs=False, terms=(),
                 rho_bounds=(0.0, float("inf"))):
        self.cap = capacity
        self.where = ti.field(ti.i32)  # tag -> current slot
        parts = build_parts(capacity, layout, params, kernel, eos, real, kind_dtype, lo, hi,
                            cell_size, skin_length, half_pairs, terms, rho_bounds,
                            void_kind=VOID,
                            extra=lambda fb: fb.dense(ti.i, capacity).place(self.where))
        self.state, self.cells, self.neighbors = parts.state, parts.cells, parts.neighbors
        self.solver, self.guard, self.integrator = parts.solver, parts.guard, parts.integrator
        self.tree, self.permute = parts.tree, parts.permute
        self._make_kernels(ghost_msg, real)
        # after the exchange: unpack the ghosts, then the rest of the step, in one kernel
        self.fused_rest = make_fused_step(self.solver, self.integrator, real, predict=False,
                                          prologue=self.unpack_body)

    def _make_kernels(self, msg, real):
        st, where, cap = self.state, self.where, self.cap
        flds = [getattr(st, name) for name, _ in msg]
        widths = [w for _, w in msg]
        vec = [isinstance(f, ti.MatrixField) for f in flds]
        offs = [sum(widths[:q]) for q in range(len(msg))]
        nf = len(msg)
        tag = st.tag

        @ti.kernel
        def update_where():
            if ti.static(runtime.serial_loops()):
                ti.loop_config(serialize=True)
            for i in range(cap):
                t = tag[i]
                if t >= 0:
                    where[t] = i

        @ti.func
        def copy_rows(tags: ti.template(), buf: ti.template(), to_buf: ti.template()):
            """Row k of ``buf`` <-> the message of the particle tagged ``tags[k]`` (< 0: a spare
            row, left alone): into ``buf`` (``to_buf``, packing) or out of it (unpacking)."""
            if ti.static(runtime.serial_loops()):
                ti.loop_config(serialize=True)
            for k in range(tags.shape[0]):
                if tags[k] >= 0:
                    s = where[tags[k]]
                    for q in ti.static(range(nf)):
                        for c in ti.static(range(widths[q])):
                            if ti.static(to_buf and vec[q]):
                                buf[k, offs[q] + c] = flds[q][s][c]
                            elif ti.static(to_buf):
                                buf[k, offs[q]] = flds[q][s]
                            elif ti.static(vec[q]):
                                flds[q][s][c] = buf[k, offs[q] + c]
                            else:
                                flds[q][s] = buf[k, offs[q]]

        @ti.func
        def pack_body(tags: ti.template(), buf: ti.template()):
            copy_rows(tags, buf, True)

        @ti.func
        def unpack_body(tags: ti.template(), buf: ti.template()):
            copy_rows(tags, buf, False)

        rows_array = ti.types.ndarray(dtype=ti.i32, ndim=1)
        buf_array = ti.types.ndarray(dtype=real, ndim=2)
        integ = self.integrator

        @ti.kernel
        def pack(tags: rows_array, buf: buf_array):
            pack_body(tags, buf)

        @ti.kernel
        def unpack(tags: rows_array, buf: buf_array):
            unpack_body(tags, buf)

        @ti.kernel
        def predict_pack(dt: float, tags: rows_array, buf: buf_array):
            """The predictor, then the forward message of every neighbour, in one launch."""
            integ.predict_body(dt)
            pack_body(tags, buf)

        self.update_where, self.pack, self.unpack = update_where, pack, unpack
        self.predict_pack, self.unpack_body = predict_pack, unpack_body

    def destroy(self):
        if self.tree is not None:
            self.tree.destroy()
            self.neighbors.destroy()
            self.tree = None


def ghost_passes(prm: SolverParams) -> int:
    """The passes of a step that read neighbours' results (the ghost layer is that many kernel
    supports deep, plus the skin): density, forces and, with summation density, the pressure."""
    return 2 if prm.continuity else 3


def ghost_layer_width(passes: int, support: float, skin: float) -> float:
    """How far beyond its slab a rank holds ghosts: ``passes`` kernel supports (the ghost
    passes the step needs, :func:`ghost_passes`) plus the re-decomposition margin ``skin`` (a
    length)."""
    return passes * support + skin


def rank_limit(scene: Scene, skin: float = 0.3) -> int:
    """The most ranks ``DistributedSimulation(scene, skin=skin)`` accepts (its
    :func:`~taisph.parallel.decomposition.check_ranks`; 1 with ``gradient_correction`` or
    ``kernel_sum_correction``, which the ranks refuse), found without MPI or Taichi: what
    ``taisph run --procs auto`` may start."""
    arrays = scene.validate()
    if one_process_options(scene):  # refused on ranks
        return 1
    kind = arrays["kind"]
    prm = SolverParams.from_scene(scene, bool((kind != FLUID).any()))
    support = max_support(prm.alpha, arrays["rad"])
    lo, hi = scene.resolved_domain(arrays, support)
    axis = choose_axis(arrays["x"])
    width = ghost_layer_width(ghost_passes(prm), support, float(skin) * support)
    return most_ranks(float(hi[axis] - lo[axis]), support, width, len(kind))


def _comm_world():
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover - depends on the environment
        raise TaisphError("running on several MPI ranks needs mpi4py: pip install 'taisph[mpi]'") \
            from None
    return MPI.COMM_WORLD


class DistributedSimulation(StepSchedule):
    """A :class:`taisph.Simulation` spread over the ranks of an MPI communicator.

    ``DistributedSimulation(scene, arch, precision, comm=None, axis=None, skin=0.3)``: every rank
    builds the same scene; ``axis`` (default: the longest axis of the particles' bounding box) is
    cut into ``comm.size`` slabs balanced on the work: first on the particle count, a wall
    particle weighing ``wall_weight`` of a fluid one, then (right after the first evaluation,
    and at every re-decomposition) on each particle's neighbour-list entries; ``skin`` is the
    re-decomposition margin as a fraction of the kernel support; ``capacity_factor`` the local slots per particle held at a rebuild;
    ``half_pairs`` as in Simulation (ghost rows hold the pairs they share with owned particles,
    so ranks and one process still agree bit for bit). ``step``/``run`` are collective;
    ``snapshot()`` returns the whole state on rank 0 (ordered by ``id``, as
    ``Simulation.snapshot``) and None on the other ranks.
    """

    run = Simulation.run
    _progress = Simulation._progress
    timing = Simulation.timing

    def __init__(self, scene: Scene, arch: str = "cpu", precision: str = "f64", comm=None,
                 axis: int | None = None, skin: float = 0.3, capacity_factor: float = 1.4,
                 wall_weight: float = 0.5, *, half_pairs: bool | None = None, terms=(),
                 watchdog=True, _restart: dict | None = None):
        t0 = time.perf_counter()
        if not isinstance(scene, Scene):
            raise bad("scene", type(scene).__name__, "a taisph.Scene")
        if not (capacity_factor >= 1.0 and math.isfinite(capacity_factor)):
            raise bad("capacity_factor", capacity_factor, "a number >= 1 (slots per particle)")
        if not (0 <= wall_weight and math.isfinite(wall_weight)):
            raise bad("wall_weight", wall_weight, "a number >= 0 (a wall particle's cost / a fluid one's)")
        self.wall_weight = float(wall_weight)
        if not (skin > 0 and math.isfinite(skin)):
            raise bad("skin", skin, "a positive fraction of the kernel support (0.3 is usual)")
        arrays = scene.validate()
        for name, off, what, why, remedy in one_process_options(scene):
            raise bad(name, getattr(scene, name),
                      f"{off!r} on MPI ranks (DistributedSimulation, taisph run under mpiexec or "
                      f"with --procs N): {what} runs in one process only, as {why} (taisph run: "
                      f"{remedy}; a checkpoint written with it resumes in one process, --procs 1)")
        self.terms = pair_terms.user_terms(terms)
        if _restart is not None:
            pair_terms.check_recorded(_restart["meta"].get("terms", []), self.terms,
                                      _restart["name"])
        self.comm = comm if comm is not None else _comm_world()
        self.rank, self.size = self.comm.Get_rank(), self.comm.Get_size()
        self.is_root = self.rank == 0
        # a frozen copy: changing the user's Scene later changes nothing in this run
        self.scene = scene = copy.deepcopy(scene)
        self.arch, self.precision = arch, precision
        self.real = ti.f32 if precision == "f32" else ti.f64
        self._real_np = np.float32 if precision == "f32" else np.float64
        dim = scene.dim
        kind = arrays["kind"]
        self.n = len(kind)
        self.n_fluid = int((kind == FLUID).sum())
        self.n_wall = self.n - self.n_fluid
        has_walls = self.n_wall > 0
        # the global facts of the run, exactly as Simulation derives them from the whole scene
        self.params = prm = SolverParams.from_scene(scene, has_walls)
        self.kernel = make_kernel(prm.kernel, dim)
        self.eos = make_eos(prm.eos, prm.rho0, prm.c0, prm.gamma, prm.background_pressure)
        self.layout = Layout(
            dim=dim, continuity=prm.continuity, energy=prm.energy,
            rad_field=prm.radvary or not _uniform(arrays["rad"]),
            m_field=not _uniform(arrays["m"]),
            wall_velocity=has_walls and prm.nu > 0,
            rad_value=float(arrays["rad"][0]), m_value=float(arrays["m"][0]), ghosts=True)
        self._initial_max_support = max_support(prm.alpha, arrays["rad"])
        lo, hi = scene.resolved_domain(arrays, self._initial_max_support)
        self.domain = (lo, hi)
        # neighbour lists with a skin, as Simulation (rows in id order: the rebuild schedule,
        # which differs from one process's, does not change a sum)
        self.list_skin = resolve_skin(None, self._initial_max_support, lo, hi, prm.periodic)
        resolve_half_pairs(half_pairs, dim, self.layout.rad_field)  # checked before the runtime
        self.max_support = self._initial_max_support
        if _restart is not None:  # the ghost layer follows the support the run has now
            self.max_support = float(_restart["meta"]["max_support"])
        # messages
        self.ghost_msg = L.ghost_message(self.layout, prm.radvary, bool(prm.wall_boxes))
        self.border_msg = L.border_message(self.layout, prm.radvary)
        self.migration_msg = L.migration_message(self.layout)
        # decomposition
        self.axis = choose_axis(arrays["x"]) if axis is None else int(axis)
        if not 0 <= self.axis < dim:
            raise bad("axis", axis, f"an axis 0..{dim - 1}")
        self.passes = ghost_passes(prm)
        self.skin = float(skin) * self._initial_max_support
        length = float(hi[self.axis] - lo[self.axis])
        width = self._ghost_width()
        check_ranks(self.size, self.axis, length, self._initial_max_support, width, self.n)
        if _restart is not None:
            owned = self._restart_owned(_restart)  # checked before the Taichi runtime starts
        # the rank count is checked before the Taichi runtime starts
        if "TAISPH_THREADS" not in os.environ:  # share the node's cores among its ranks
            local = self.comm.Split_type(_shared_type(), key=self.rank)
            from ..launch import usable_cores

            os.environ["TAISPH_THREADS"] = str(max(1, usable_cores() // local.Get_size()))
            local.Free()
        self._generation = runtime.ensure(arch, precision)
        # the default follows the runtime's loops (SIMD lanes where they are serial)
        self.half_pairs = resolve_half_pairs(half_pairs, dim, self.layout.rad_field)
        self._kind_dtype = ti.i8 if runtime.actual_arch() in ("x64", "arm64", "cuda") else ti.i32
        self.slabs = Slabs.even(self.axis, float(lo[self.axis]), length,
                                prm.periodic[self.axis], self.size, width)
        if _restart is None:
            self.slabs.balance(self.slabs.histogram(arrays["x"][:, self.axis], self._cost(kind)))
            mine = self.slabs.owner(arrays["x"][:, self.axis]) == self.rank
            owned = {name: arrays[name][mine]
                     for name in ("x", "v", "rho", "kind", "id", "rad", "m", "e")}
            zv = np.zeros((int(mine.sum()), dim))
            zs = np.zeros(int(mine.sum()))
            owned.update(a=zv, drho=zs, de=zs)
            owned = {n: owned[n] for n, _ in self.migration_msg}
        self._capacity_factor = float(capacity_factor)
        self.local = None
        # counters
        self.t, self.step_count = 0.0, 0
        self.dt = self.dt_limit = None
        self.dt_limits, self.stats = {}, None
        self._step_times = StepTimes()
        self.watchdog = Watchdog.coerce(watchdog)
        self._fuse = runtime.fuse_steps()  # (not on SPIR-V backends: docs/gpu.md)
        self._backup = None  # the watchdog's last good state (device copy) and the dts since
        self._mirror = None
        self._replaying = False
        self._dt_warned = False
        self.neighbor_rebuilds = self.neighbor_spills = 0
        self.rebuilds, self.migrated, self.bytes_sent, self.reallocations = 0, 0, 0, 0
        self.list_reallocations = 0  # of them, for lists that did not fit (_lists_outgrown)
        self._list_share = (0, 0)  # a rank's share of all lists (entries, pairs) x the margins
        self.exchange_seconds = 0.0  # forward exchanges and re-decompositions
        self.reduce_seconds = 0.0  # the reduction of the time-step statistics
        if _restart is None:
            self._rebuild(owned, first=True)
            self._forward()
            self.evaluate()
            self._update_dt()
            if self.size > 1:  # the cuts again, weighed by the lists' rows now that they exist
                self._rebuild()
                # the same rates again (and p, which does not migrate), from the same inputs:
                # the wall pressure of eq. (33) reads the fluid's last acceleration, which the
                # first evaluation saw as zero (a scene gives none), as one process does
                self.local.state.a.fill(0.0)
                self._forward()
                self.evaluate()
        else:
            # the cuts balance the checkpoint's positions; the particles go to their owners
            # (a migration); the rates a, drho, de come with them, so no evaluation here: the
            # next step is the one the checkpointed run would have taken
            m = _restart["meta"]
            self.t, self.step_count = float(m["t"]), int(m["step"])
            self.dt = None if m["dt"] is None else float(m["dt"])
            self.dt_limit = m["dt_limit"]
            self.dt_limits = {k: float(v) for k, v in m["dt_limits"].items()}
            self._rebuild(owned)
            self.migrated = 0
            self._forward()
            self.stats = np.array(_restart["stats"], dtype=np.float64)
            self.local.solver.stats_host = self.stats.copy()
        # compile the state's to_numpy kernels now, at start-up, not in the first
        # re-decomposition of the run (measured: 115 ms there)
        self._pull_owned()
        self.init_seconds = time.perf_counter() - t0

    def _restart_owned(self, restart: dict) -> dict:
        """This rank's share of a checkpoint's particles (any ranks' of them: the rebuild sends
        them to their owners), checked against this scene on every rank alike."""
        name, state = restart["name"], restart["state"]
        need = [n for n, _ in self.migration_msg] + ["p"]
        problem = None
        if state:
            missing = [n for n in need if n not in state]
            if missing:
                problem = (f"checkpoint {name!r}: its state has no field {missing[0]!r}, which "
                           f"this scene needs (it holds {', '.join(sorted(state))})")
        problems = self.comm.allgather(problem)
        first = next((q for q in problems if q), None)
        if first:
            raise TaisphError(first)
        widths = dict(self.migration_msg, p=1)
        owned = {}
        for n in need:
            if state:
                owned[n] = np.asarray(state[n])
            else:
                dtype = {"kind": np.int8, "id": np.int32}.get(n, np.float64)
                owned[n] = np.zeros((0, widths[n]) if n in ("x", "v", "a") else (0,), dtype)
        held = self.comm.allreduce(len(owned["id"]))
        if held != self.n:
            raise TaisphError(f"checkpoint {name!r}: holds {held} particles, its scene {self.n}")
        return owned

    # ------------------------------------------------------------------ decomposition
    def _cost(self, kind, rows=None, typical=1.0) -> np.ndarray:
        """Balancing weight per particle. With ``rows`` (each particle's neighbour-list entries,
        -1 for a row that did not fit): ROW_BASE + its entries (a wall row's x WALL_ROW_WEIGHT),
        in units of ``typical``, the fluid rows' mean length over all ranks (one unit for every
        rank, also for one that holds no fluid); the pair passes are most of a step and go
        as the entries, and a wall particle far from the fluid has none (on the 2-D dam
        break this cut the 2 ranks' gap in the step kernel from ~0.15 to ~0.05-0.08 ms). Before any list is
        built: 1 for fluid, ``wall_weight`` for a wall particle (measured on the 2-D dam break,
        benchmarks/mpi/profile_phases.py: about 0.35 us per wall against 0.70 us per fluid
        particle and step, walls near the fluid and far from it together)."""
        kind = np.asarray(kind)
        if rows is None:
            return np.where(kind == FLUID, 1.0, self.wall_weight)
        rows = np.asarray(rows, np.float64)
        rows = np.where(rows < 0, 2.0 * typical, rows)  # a spilled row is a long one
        rows = np.where(kind == FLUID, rows, WALL_ROW_WEIGHT * rows)
        return (ROW_BASE * typical + rows) / ((1.0 + ROW_BASE) * typical)

    def _lists_outgrown(self) -> bool:
        """Whether this rank's lists should be sized again (collective: every rank calls it in
        :meth:`_rebuild`). A rank's lists are sized at their first build, when its slab may
        hold only walls, whose rows list only fluid: on the 3-D dam break the water that flowed
        in later overflowed them (docs/performance.md). So the lists are outgrown where the
        last build had rows or pairs past them (they ran on the exact but slower paths), or
        where they hold fewer entries or pair slots than an even share of what all ranks'
        lists counted; the re-decomposition then rebuilds the local state, and the new lists
        get at least the margin times that share (``least_entries``, ``least_pairs``)."""
        nl = self.local.neighbors
        if nl.stale:  # (just restored or re-loaded: nothing counted for this state)
            share = np.zeros(2)
        else:
            share = np.array([nl.counted, nl.pairs_counted], np.float64)
        self.comm.Allreduce(share.copy(), share)
        share /= self.size
        self._list_share = (int(lists.RANK_LIST_MARGIN * share[0]),
                            int(lists.RANK_PAIR_MARGIN * share[1]))
        if nl.stale or share[0] == 0:
            return False
        short = nl.capacity < share[0] or (nl.pairs is not None and nl.pair_slots < share[1])
        return bool(nl.spills or nl.pair_spills or short)

    def _ghost_width(self) -> float:
        return ghost_layer_width(self.passes, self.max_support, self.skin)

    def _allocate(self, needed: int, keep: bool = False):
        """(Re)build the local state with room for ``needed`` particles and some slack; growing
        recompiles the kernels (the capacity is a compile-time size), so it grows by 25 % at
        least. ``keep``: the same capacity (the lists outgrew their entries, not the state)."""
        factor = self._capacity_factor
        if self.local is not None:
            factor = max(factor, 1.25)
            if keep:
                needed, factor = self.local.cap, 1.0
                self.list_reallocations += 1
            self.local.destroy()
            self.reallocations += 1
        if self._mirror is not None:  # the watchdog's copy of the old local state
            self._mirror[0].destroy()
            self._mirror = None
        cap = max(64, int(math.ceil(needed * factor)))
        lo, hi = self.domain
        self.local = _Local(cap, self.params, self.layout, self.kernel, self.eos, self.real,
                            self._kind_dtype, lo, hi,
                            self._initial_max_support * (1 + self.list_skin) * CELL_PAD,
                            self.ghost_msg,  # the one-process grid: same origin, same cell size
                            self.list_skin * self._initial_max_support, self.half_pairs,
                            self.terms, self.watchdog.density_bounds(self.params))
        self.local.neighbors.least_entries, self.local.neighbors.least_pairs = self._list_share

    def _pull_owned(self) -> dict:
        """The owned particles' migration message; and "_rows", their neighbour-list entries,
        while the lists are built."""
        st = self.local.state
        names = [n for n, _ in self.migration_msg] + ["p"]  # (p: what a snapshot reports)
        raw = st.to_numpy(names + ["ghost"])
        mine = (raw["kind"] != VOID) & (raw["ghost"] == 0)
        out = {n: raw[n][mine] for n in names}
        nl = self.local.neighbors
        if not nl.stale:
            out["_rows"] = nl.count.to_numpy()[mine]
        return out

    def _exchange_objects(self, outgoing: dict) -> dict:
        """Send ``outgoing[dest]`` to each neighbour, receive from each: {source: object}."""
        reqs = [self.comm.isend(outgoing[d], dest=d, tag=11) for d in outgoing]
        got = {s: self.comm.recv(source=s, tag=11) for s in outgoing}
        for r in reqs:
            r.wait()
        return got

    def _rebuild(self, owned: dict | None = None, first: bool = False):
        """Re-balance the cuts, migrate particles to their new owners, rebuild the ghost lists."""
        t0 = time.perf_counter()
        if owned is None:
            owned = self._pull_owned()
        rows = owned.pop("_rows", None)
        # every rank weighs by list rows, or none does
        by_rows = self.comm.allreduce(rows is not None, op=_mpi_op("LAND"))
        ax = self.axis
        sl = self.slabs
        sl.ghost_width = self._ghost_width()
        if not first:
            if by_rows:
                fluid = (np.asarray(owned["kind"]) == FLUID) & (rows >= 0)
                local = np.array([rows[fluid].sum(), fluid.sum()], np.float64)
                both = np.empty_like(local)
                self.comm.Allreduce(local, both)  # entries and rows of fluid, all ranks
                cost = self._cost(owned["kind"], rows, both[0] / both[1] if both[1] else 1.0)
            else:
                cost = self._cost(owned["kind"])
            hist = sl.histogram(owned["x"][:, ax], cost)
            total = np.empty_like(hist)
            self.comm.Allreduce(hist, total)
            sl.balance(total)
        # migration: everything a checkpoint holds travels with the particle
        dest = sl.owner(owned["x"][:, ax])
        out = [{n: owned[n][dest == r] for n in owned} for r in range(self.size)]
        self.migrated += int((dest != self.rank).sum())
        got = self.comm.alltoall(out)
        owned = {n: np.concatenate([g[n] for g in got]) for n in owned}
        order = np.argsort(owned["id"], kind="stable")
        owned = {n: a[order] for n, a in owned.items()}
        n_own = len(owned["id"])
        # ghosts: border message to each neighbour
        xa = owned["x"][:, ax]
        self._send = {}
        outgoing = {}
        for d in sl.neighbours(self.rank):
            idx = np.nonzero(sl.ghost_mask(xa, d))[0].astype(np.int32)
            self._send[d] = idx
            outgoing[d] = {n: owned[n][idx] for n, _ in self.border_msg}
        got = self._exchange_objects(outgoing)
        self._recv = {}
        ghosts = []
        start = n_own
        for s in sl.neighbours(self.rank):
            k = len(got[s]["id"])
            self._recv[s] = np.arange(start, start + k, dtype=np.int32)
            ghosts.append(got[s])
            start += k
        n_local = start
        outgrown = self.local is not None and self._lists_outgrown()
        if self.local is None or n_local > self.local.cap:
            self._allocate(n_local)
        elif outgrown:
            self._allocate(n_local, keep=True)
        cap = self.local.cap
        d = self.layout.dim
        arr = {
            "x": np.tile(self.domain[0], (cap, 1)), "v": np.zeros((cap, d)),
            "a": np.zeros((cap, d)), "rho": np.full(cap, self.params.rho0),
            "p": np.zeros(cap), "kind": np.full(cap, VOID), "id": np.full(cap, VOID_ID),
            "drho": np.zeros(cap), "e": np.zeros(cap), "de": np.zeros(cap),
            "rad": np.zeros(cap), "m": np.zeros(cap),
            "ghost": np.zeros(cap), "tag": np.full(cap, -1),
        }
        for n, a in owned.items():
            arr[n][:n_own] = a
        pos = n_own
        for g in ghosts:
            k = len(g["id"])
            for n, a in g.items():
                arr[n][pos:pos + k] = a
            arr["ghost"][pos:pos + k] = 1
            pos += k
        arr["tag"][:n_local] = np.arange(n_local)
        if not self.layout.rad_field:
            arr["rad"][:n_local] = self.layout.rad_value
        if not self.layout.m_field:
            arr["m"][:n_local] = self.layout.m_value
        self.local.state.load(arr, self._real_np)
        self.local.update_where()
        self.n_owned, self.n_ghost = n_own, n_local - n_own
        self._disp = 0.0
        self._width_at_rebuild = sl.ghost_width
        # every neighbour's rows in one array (and one spare row, tag -1: never empty), so that
        # one kernel packs them all; each neighbour's message is a contiguous view of it
        width = L.values_per_particle(self.ghost_msg)
        self._buffers, self._rows = {}, {}
        for way, rows in (("send", self._send), ("recv", self._recv)):
            tags = np.concatenate([np.asarray(i, np.int32) for i in rows.values()]
                                  + [np.full(1, -1, np.int32)])
            full = np.empty((len(tags), width), self._real_np)
            bounds = np.cumsum([0] + [len(i) for i in rows.values()])
            self._rows[way] = (tags, full)
            self._buffers[way] = {r: full[bounds[q]:bounds[q + 1]] for q, r in enumerate(rows)}
        self.rebuilds += 1
        self.local.neighbors.stale = True  # the state was re-loaded
        if self._backup is not None and not self._replaying:
            # the watchdog's copy was of the slots before the migration: copy them again, the
            # state before this step (and this step's dt, already noted by step())
            self._backup = {"cap": self._capture(device=True), "dts": self._backup["dts"][-1:]}
        self.exchange_seconds += time.perf_counter() - t0

    def _forward(self):
        """The forward exchange: ghosts receive their owners' forward + velocity values."""
        if self.size == 1:
            return
        t0 = time.perf_counter()
        self.local.pack(*self._rows["send"])
        self.exchange_seconds += time.perf_counter() - t0
        self._send_packed()
        t0 = time.perf_counter()
        self.local.unpack(*self._rows["recv"])
        self.exchange_seconds += time.perf_counter() - t0

    def _send_packed(self):
        """Each neighbour's packed rows out, and theirs in (the views of ``_buffers``)."""
        if self.size == 1:
            return
        t0 = time.perf_counter()
        bufs = self._buffers
        reqs = []
        for s, buf in bufs["recv"].items():
            reqs.append(self.comm.Irecv(buf, source=s, tag=12))
        for d, buf in bufs["send"].items():
            reqs.append(self.comm.Isend(buf, dest=d, tag=12))
            self.bytes_sent += buf.nbytes
        _waitall(reqs)
        self.exchange_seconds += time.perf_counter() - t0

    # ------------------------------------------------------------------ stepping
    def _check_alive(self):
        if runtime.generation() != self._generation:
            raise TaisphError("this DistributedSimulation's Taichi runtime was reset; create it again")

    # the parts of the step schedule live in the local state (rebuilt when it grows)
    state = property(lambda self: self.local.state)
    cells = property(lambda self: self.local.cells)
    neighbors = property(lambda self: self.local.neighbors)
    solver = property(lambda self: self.local.solver)
    guard = property(lambda self: self.local.guard)
    integrator = property(lambda self: self.local.integrator)
    _permute = property(lambda self: self.local.permute)

    # ------------------------------------------------------------------ the step's hooks
    def _exchange(self) -> None:
        self._forward()

    def _before_step(self, drift: float) -> None:
        """Re-decompose when the ghost layer would get thinner than the passes need."""
        if (self.passes * self.max_support + 2.0 * (self._disp + drift) > self._width_at_rebuild
                and self.size > 1):
            self._rebuild()

    def _moved(self, displacement: float) -> None:
        self._disp += displacement
        self.local.neighbors.moved(displacement)

    def _lists_rebuilt(self) -> None:
        self.local.update_where()

    @property
    def _spill_remedy(self) -> str:
        return "; this rank sizes them again at its next re-decomposition" if self.size > 1 else ""

    def _reduce(self, st):
        vec = np.array([st[k] for k in _MAX_STATS] + [-st[k] for k in _MIN_STATS])
        out = np.empty_like(vec)
        from mpi4py import MPI
        t0 = time.perf_counter()
        self.comm.Allreduce(vec, out, op=MPI.MAX)
        self.reduce_seconds += time.perf_counter() - t0
        for q, k in enumerate(_MAX_STATS):
            st[k] = out[q]
        for q, k in enumerate(_MIN_STATS):
            st[k] = -out[len(_MAX_STATS) + q]
        return st

    def _reduce_found(self, count: int, found: int):
        from mpi4py import MPI

        return (self.comm.allreduce(int(count), op=MPI.SUM),
                self.comm.allreduce(int(found), op=MPI.MIN))

    def _fused(self, h: float) -> None:
        # two kernels (as Simulation's fused step, with the exchange in between): predict and
        # pack; unpack and the rest. Bit-identical to the separate kernels.
        loc = self.local
        loc.predict_pack(h, *self._rows["send"])
        self._send_packed()
        loc.fused_rest(h, loc.neighbors.search_range(self.max_support), self.max_support,
                       loc.solver.stats_out, *self._rows["recv"])

    def _capture(self, device: bool = False) -> dict:
        cap = super()._capture(device)
        cap["disp"] = self._disp
        return cap

    def _restore(self, cap: dict, source: str = "state") -> None:
        super()._restore(cap, source)
        self._disp = cap["disp"]
        self.local.update_where()

    # ------------------------------------------------------------------ the watchdog's diagnosis
    def _owned_mask(self, fields) -> np.ndarray:
        return (np.asarray(fields["kind"]) != VOID) & (np.asarray(fields["ghost"]) == 0)

    def _particle_row(self, pid):
        rows = self.comm.allgather(self.local_particle_row(pid))
        return next((r for r in rows if r is not None), None)

    def local_particle_row(self, pid):
        from ..watchdog import particle_row

        raw = self.state.to_numpy(["ghost"])
        return particle_row(self, pid, owned=raw["ghost"] == 0)

    def _largest_acceleration(self, cap):
        from ..watchdog import largest_acceleration

        mine = self._owned_mask(cap["fields"])
        best = largest_acceleration(cap["fields"], mine) if mine.any() else None
        found = [b for b in self.comm.allgather(best) if b is not None]
        return max(found, key=lambda b: (b["magnitude"], -b["particle"])) if found else None

    def _diagnose(self, pid):
        self._forward()  # the ghosts' v, rho and e as their owners have them now
        ids = self.state.to_numpy(["id", "ghost", "kind"])
        mine = bool(np.any((ids["id"] == pid) & (ids["ghost"] == 0) & (ids["kind"] != VOID)))
        got = self.guard.terms(self, pid) if mine else None
        found = [g for g in self.comm.allgather(got) if g is not None]
        return found[0] if found else None

    def rebuild_neighbors(self) -> None:
        StepSchedule.rebuild_neighbors(self)

    # ------------------------------------------------------------------ output
    def gather(self, names, root: int = 0) -> dict | None:
        """The owned particles' fields ``names`` from every rank, on ``root``, ordered by ``id``
        (None elsewhere). Snapshots use it; so can a checkpoint writer (the migration layout's
        fields are everything a checkpoint holds)."""
        self._check_alive()
        names = list(dict.fromkeys(list(names) + ["id"]))
        raw = self.local.state.to_numpy(names + ["kind", "ghost"])
        mine = (raw["kind"] != VOID) & (raw["ghost"] == 0)
        part = {n: raw[n][mine] for n in names}
        parts = self.comm.gather(part, root=root)
        if self.rank != root:
            return None
        out = {n: np.concatenate([p[n] for p in parts]) for n in names}
        order = np.argsort(out["id"], kind="stable")
        return {n: a[order] for n, a in out.items()}

    # ------------------------------------------------------------------ checkpoints
    def checkpoint(self, path, extra: dict | None = None) -> Path:
        """Write a checkpoint of the whole run (collective): one file per rank and an index at
        ``path`` that taisph reads back as one (:mod:`taisph.io.checkpoint`, "Sets").

        Every rank writes its owned particles' persistent state (the migration message: all a
        restart needs) and p to ``NAME.<set>.rankRRRR.npz``, atomically; then rank 0 writes
        the index ``path`` (meta with ``ranks``, the parts' names, counts and SHA-256, the
        time-step state, the scene record and the statistics) and removes earlier sets' parts.
        The set is never torn: until the new index replaces the old one, the old index and all
        its parts stay as they were. ``extra`` (JSON-able) is stored as the ``run`` metadata.
        :meth:`from_checkpoint` restarts it on any number of ranks, ``Simulation.from_checkpoint``
        in one process, and the continuation is bit for bit the uninterrupted run's."""
        import dataclasses

        from ..io import checkpoint as ck
        from ..simulation import _version

        self._check_alive()
        path = Path(path)
        token = self.comm.bcast(ck.new_set_token() if self.is_root else None, root=0)
        names = [n for n, _ in self.migration_msg] + list(ck.PART_FIELD_EXTRA)
        raw = self.local.state.to_numpy(names + ["ghost"])
        mine = (raw["kind"] != VOID) & (raw["ghost"] == 0)
        order = np.argsort(raw["id"][mine], kind="stable")
        part = {f"state.{n}": raw[n][mine][order] for n in names}
        ppath = ck.part_path(path, token, self.rank)
        pmeta = {"taisph_version": _version(), "set": token, "rank": self.rank,
                 "ranks": self.size, "index": path.name, "n": int(mine.sum()),
                 "t": self.t, "step": self.step_count, "fields": names}
        try:
            rec = {"file": ppath.name, "rank": self.rank, "n": int(mine.sum()),
                   "sha256": ck.write_part(ppath, pmeta, part)}
            err = None
        except TaisphError as exc:
            rec, err = None, str(exc)
        recs = self.comm.gather((rec, err), root=0)  # every part is on disk before the index
        problem = None
        if self.is_root:
            problem = next((e for _, e in recs if e), None)
            if problem is None:
                scene_meta, scene_arrays = ck.scene_record(self.scene)
                meta = {"taisph_version": _version(), "arch": self.arch,
                        "precision": self.precision, "actual_arch": runtime.actual_arch(),
                        "n": self.n, "dim": self.scene.dim, "t": self.t, "step": self.step_count,
                        "dt": self.dt, "dt_limit": self.dt_limit, "dt_limits": self.dt_limits,
                        "max_support": self.max_support, "fields": names,
                        "layout": dataclasses.asdict(self.layout),
                        "solver": dataclasses.asdict(self.params), "scene": scene_meta,
                        "run": extra or {}, "ranks": self.size, "set": token,
                        "terms": [t.name for t in self.terms],
                        "parts": [r for r, _ in recs],
                        "decomposition": {"axis": self.axis, "cuts": self.slabs.cuts.tolist()}}
                arrays = dict(scene_arrays, stats=np.asarray(self.stats, np.float64))
                try:
                    ck.write_checkpoint(path, meta, arrays)
                    ck.remove_parts(path, keep=[r["file"] for r, _ in recs])
                except TaisphError as exc:
                    problem = str(exc)
        problem = self.comm.bcast(problem, root=0)
        if problem:
            raise TaisphError(problem)
        return path

    @classmethod
    def from_checkpoint(cls, path, comm=None, arch: str | None = None,
                        precision: str | None = None, **options) -> "DistributedSimulation":
        """Restart a checkpoint on the ranks of ``comm`` (collective): a set written by any
        number of ranks (:meth:`checkpoint`) or a one-process ``Simulation.checkpoint`` file.

        Every rank reads the index (scene, time-step state); rank r reads parts r, r + M, ...
        and the particles go to their owners under the new decomposition. A missing, damaged
        or foreign part is a TaisphError on every rank (naming the part and the index).
        ``options`` are the constructor's (axis, skin, capacity_factor, wall_weight). The
        checkpoint's metadata is kept in ``sim.checkpoint_info``."""
        from ..io import checkpoint as ck

        comm = comm if comm is not None else _comm_world()
        rank, size = comm.Get_rank(), comm.Get_size()
        name = str(path)
        meta, arrays = ck.read_checkpoint(path)  # the same file, the same verdict on every rank
        try:
            scene = ck.scene_from_record(meta["scene"], arrays, name)
            for key in ("t", "step", "dt", "dt_limit", "dt_limits", "max_support"):
                meta[key]
            stats = arrays["stats"]
        except KeyError as exc:
            raise TaisphError(f"checkpoint {name!r}: damaged, the entry {exc.args[0]!r} is missing") from None
        problem = None
        state = {}
        try:
            if ck.is_set(meta):
                state = ck.read_set_state(path, meta, range(rank, len(meta["parts"]), size))
            elif rank == 0:
                state = {k[len("state."):]: v for k, v in arrays.items() if k.startswith("state.")}
        except TaisphError as exc:
            problem = str(exc)
        problems = comm.allgather(problem)  # one rank's bad part stops every rank
        first = next((q for q in problems if q), None)
        if first:
            raise TaisphError(first)
        del arrays
        sim = cls(scene, arch=arch or meta["arch"], precision=precision or meta["precision"],
                  comm=comm, **options,
                  _restart={"name": name, "meta": meta, "stats": stats, "state": state})
        sim.checkpoint_info = meta
        return sim

    def snapshot(self) -> dict | None:
        """As ``Simulation.snapshot``, on rank 0 (collective; None on the other ranks)."""
        names = ["x", "v", "a", "rho", "p", "kind", "id", "rad", "m"]
        if self.layout.energy:
            names.append("e")
        out = self.gather(names)
        if out is None:
            return None
        out["kind"] = out["kind"].astype(np.int8)
        out["id"] = out["id"].astype(np.int32)
        out["t"] = np.float64(self.t)
        out["step"] = np.int64(self.step_count)
        return out

    def decomposition(self) -> dict:
        """Where the cuts are and what moved: a JSON-able summary (this rank's counts)."""
        return {"ranks": self.size, "axis": self.axis, "cuts": self.slabs.cuts.tolist(),
                "ghost_width": self.slabs.ghost_width, "rebuilds": self.rebuilds,
                "owned": self.n_owned, "ghosts": self.n_ghost, "migrated": self.migrated,
                "capacity": self.local.cap, "reallocations": self.reallocations,
                "list_reallocations": self.list_reallocations,
                "list_entries": self.local.neighbors.capacity,
                "list_spills": [self.local.neighbors.spills, self.local.neighbors.pair_spills],
                "ghost_values_per_particle": L.values_per_particle(self.ghost_msg),
                "bytes_sent": self.bytes_sent}

    @property
    def fields(self) -> list[str]:
        return self.local.state.field_names

    def close(self) -> None:
        if self.local is not None and runtime.generation() == self._generation:
            self.local.destroy()

    def __repr__(self):
        return (f"DistributedSimulation({self.scene.name!r}, rank {self.rank}/{self.size}, "
                f"n={self.n}, owned={self.n_owned}, ghosts={self.n_ghost}, t={self.t:.4g}, "
                f"step={self.step_count})")


def _mpi_op(name):
    from mpi4py import MPI
    return getattr(MPI, name)


def _shared_type():
    from mpi4py import MPI
    return MPI.COMM_TYPE_SHARED


def _waitall(reqs):
    # MPICH's blocking wait (it spins). Polling with sched_yield instead was tried on the shared
    # 2-core machine: every yield gave the core away for a whole time slice (250 ms/step
    # against 35 ms/step with spinning).
    from mpi4py import MPI
    MPI.Request.Waitall(reqs)
