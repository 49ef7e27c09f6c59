"""The WCSPH scheme: composes density, EOS, walls, momentum and energy into the right-hand side.

One evaluation of the right-hand side at the current positions does, in order:

1. (summation only) density by eq. (3) over fluid and wall neighbours;
2. pressure of the fluid from the EOS (eq. (6), Tait or ideal gas), then the wall particles'
   pressure, density and no-slip velocity by extrapolation from the fluid (Adami et al. 2012);
3. one fused neighbour pass for every fluid particle that accumulates the acceleration of
   eq. (5) (pressure, Monaghan artificial viscosity, Morris laminar viscosity, gravity), the
   density rate of eq. (4) (continuity only) and the energy rate of eq. (7) (energy only).

Every pass is a gather: particle i only writes its own entries, so there are no atomics in the
neighbour loops and the result does not depend on thread scheduling. Pairs use a symmetric
``h_ij = (h_i + h_j) / 2`` (or another symmetric pairing, the scene's ``h_pairing``) so that grad_i W_ij = -grad_j W_ji exactly and the pairwise forces of
eq. (5) are antisymmetric with mixed radii (total momentum is conserved to round-off).
Optional terms are compiled in only when the scene uses them (``ti.static``).
"""


import numpy as np
import taichi as ti

from . import runtime
from .params import SolverParams
from .physics import constants as rt_constants
from .physics import terms as pair_terms
from .physics.numpy_form import numpy_form
from .physics.terms import Pair, dot
from .physics.timestep import stable_time_steps
from .scene import FLUID, WALL

BIG = 1e30

# indices into the stats field
S_VMAX, S_AMAX, S_ACOUSTIC, S_HMIN, S_HMAX, S_BAD, S_BAD_INDEX, S_RHO_MIN, S_RHO_MAX, S_OUT = range(10)
N_STATS = 10
N_CHUNKS = 256  # particle chunks of the stats reduction (at least; runtime.loop_chunks)
BIG_ID = 2147483647
# the guard of the gradient correction, eq. (79): L_i = M_i^-1 where the smallest eigenvalue of
# M_i is >= KGC_FULL, the identity where it is <= KGC_NONE, blended linearly between (the square
# lattice at h = 1.215 dx: 0.9937 inside, 0.93 one row below a free surface, 0.50 on it; with
# 0.6, 0.8 the tank's corners at the free surface grew unstable after 1.5 s: docs/equations.md)
KGC_NONE, KGC_FULL = 0.9, 0.98
# where eq. (81) corrects: b_i = 1 where the kernel sum k_i = sum_j V_j W_ij >= KSC_FULL, 0 where
# <= KSC_NONE (a free surface: the mixed tank's smallest k_i, on its top row, is 0.746, 0.9996
# inside: benchmarks/mixed_psi.py), linear between
KSC_NONE, KSC_FULL = 0.9, 0.95


# ---------------------------------------------------------------------- the pairing of two h
# (a scene's ``h_pairing``; compile-time: plain functions the kernels call while they are built.
# With one radius every pairing gives the same bits: 0.5 (h + h) = max(h, h) = h.)
def pair_h(s, h_i, h_j):
    """The pair's smoothing length h_ij: the mean (eq. (1)) or, for 'max', max(h_i, h_j)
    (eq. (60)), 'geometric' sqrt(h_i h_j), 'harmonic' 2 h_i h_j / (h_i + h_j) (eq. (59));
    'kernel_average' keeps the mean for the h of the viscosity and diffusion terms."""
    if s.h_pairing == "max":
        return ti.max(h_i, h_j)
    if s.h_pairing == "geometric":
        return ti.sqrt(h_i * h_j)
    if s.h_pairing == "harmonic":
        # the same bits for (i, j) and (j, i), and h exactly when h_i = h_j
        return ti.min(h_i, h_j) * (2.0 * ti.max(h_i, h_j) / (h_i + h_j))
    return 0.5 * (h_i + h_j)


def pair_reach(s, h_i, h_j):
    """The h whose support 2 h holds the pair (the mean, which holds the geometric and harmonic
    pairings too, or the larger h when one of the two kernels reaches further: 'max',
    'kernel_average')."""
    if s.h_pairing in ("mean", "geometric", "harmonic"):
        return 0.5 * (h_i + h_j)
    return ti.max(h_i, h_j)


def pair_grad_w_half_difference(s, xs, r, h_i, h_j):
    """(grad W(x_ij, h_i) - grad W(x_ij, h_j)) / 2 as a list of components, for the grad-h
    pressure form (eq. (71)); None unless the scheme uses it (it pairs by kernel averaging,
    eq. (61), so that pair_grad_w + this = grad W(x_ij, h_i)). Symmetric under i <-> j."""
    if s.pressure_form != "grad_h":
        return None
    gi = s.kern.grad_w_parts(xs, r, h_i)
    gj = s.kern.grad_w_parts(xs, r, h_j)
    return [0.5 * (gi[k] - gj[k]) for k in range(len(xs))]


def pair_v_dot_gd(s, vs, gd):
    """v_ij . gd_ij, the antisymmetric part of the own-kernel rates of eq. (72) (continuity and
    energy); None without the grad-h form (decided on the scheme: inside a kernel an assigned
    None is no longer None)."""
    if s.pressure_form != "grad_h":
        return None
    return dot(vs, gd)


def pair_w(s, r, h_i, h_j):
    """W_ij: W(r, h_ij), or (W(r, h_i) + W(r, h_j)) / 2 for 'kernel_average' (eq. (61),
    Hernquist & Katz 1989)."""
    if s.h_pairing == "kernel_average":
        return 0.5 * (s.kern.w(r, h_i) + s.kern.w(r, h_j))
    return s.kern.w(r, pair_h(s, h_i, h_j))


def pair_grad_w(s, xs, r, h_i, h_j):
    """grad_i W_ij as a list of components, of :func:`pair_w` (antisymmetric under i <-> j for
    every pairing)."""
    if s.h_pairing == "kernel_average":
        gi = s.kern.grad_w_parts(xs, r, h_i)
        gj = s.kern.grad_w_parts(xs, r, h_j)
        return [0.5 * (gi[k] + gj[k]) for k in range(len(xs))]
    return s.kern.grad_w_parts(xs, r, pair_h(s, h_i, h_j))


for _f in (pair_h, pair_reach, pair_w, pair_grad_w, pair_grad_w_half_difference, pair_v_dot_gd):
    _f._is_taichi_function = False

_pair_h_numpy = numpy_form(pair_h)


def pair_h_numpy(h_pairing: str, h_i, h_j):
    """:func:`pair_h` on numpy arrays (its own source): the host's pairing (scenes.relax)."""
    import types

    return _pair_h_numpy(types.SimpleNamespace(h_pairing=h_pairing), np.asarray(h_i), np.asarray(h_j))


@ti.data_oriented
class FluidWallMask:
    """What the neighbour lists hold for this scheme: fluid rows list every neighbour, wall rows
    their fluid neighbours (the extrapolation of Adami et al. 2012); fluid-fluid pairs are the
    ones a pass may evaluate once (``shared``)."""

    def __init__(self, kind):
        self.kind = kind

    @ti.func
    def row(self, i) -> bool:
        return self.kind[i] == FLUID or self.kind[i] == WALL

    @ti.func
    def listed(self, i, j) -> bool:
        return self.kind[i] == FLUID or (self.kind[i] == WALL and self.kind[j] == FLUID)

    @ti.func
    def shared(self, i) -> bool:
        return self.kind[i] == FLUID


@ti.data_oriented
class PairStore:
    """The scheme's record of each pair evaluated once (the force, then the terms' channels),
    one array per value over the lists' pair slots: a pass over the slots in lanes writes each
    contiguously (what lets LLVM pack it into SIMD instructions). Placed by the lists at their
    first build, for the pairs they then hold (:meth:`VerletList.allocate`); slot 0 stays
    zero (j = i)."""

    def __init__(self, width: int, dtype, block: int = 0):
        self.width, self.dtype = int(width), dtype
        self.block = int(block)  # slots a block (0: one flat array)
        self.c = []

    def allocate(self, fb, slots: int) -> int:
        """One array per value (one place() of several fields would interleave them). With lanes,
        each array is placed in blocks of ``block`` slots (a dense of denses, the same 1-D
        index): the lanes ``blk * block + l`` of a block then lie at constant offsets from one
        address, which LLVM packs into SIMD stores in a parallel loop too (in a flat array it
        cannot prove them adjacent there: benchmarks/lane_codegen.py). Returns the slots placed
        (``slots`` rounded up to a whole number of blocks)."""
        self.c = [ti.field(self.dtype) for _ in range(self.width)]
        b = max(self.block, 1)
        slots = (int(slots) + b - 1) // b * b
        for f in self.c:
            if self.block > 1:
                fb.dense(ti.i, slots // self.block).dense(ti.i, self.block).place(f)
            else:
                fb.dense(ti.i, slots).place(f)
        return slots

    def bytes_per_slot(self) -> int:
        return self.width * (8 if self.dtype == ti.f64 else 4)

    @property
    def first_slot(self) -> int:
        """The storing pass's first slot (WCSPH._store_lanes): 1 in a flat array (slot 0 is
        never written: zero), 0 in blocks of lanes (the pass's blocks must be the storage's;
        slot 0 masked to zero). From slot 0 in a flat array cost 4.6 % more instructions a step
        (2-D dam break, f64, one thread: 6.419 against 6.138 M, benchmarks/instructions.py,
        docs/performance.md)."""
        return 0 if self.block > 1 else 1

    @ti.func
    def record(self, p):
        """The stored record of slot p (a vector of ``width``)."""
        t = ti.Vector.zero(self.dtype, self.width)
        for k in ti.static(range(self.width)):
            t[k] = self.c[k][p]
        return t

    @ti.func
    def store(self, p, t):
        for k in ti.static(range(self.width)):
            self.c[k][p] = t[k]

    @ti.func
    def clear(self, p):
        for k in ti.static(range(self.width)):
            self.c[k][p] = 0.0


@ti.data_oriented
class WCSPH(rt_constants.RuntimeConstants):
    """Right-hand side and time-step rule of weakly-compressible SPH over a ParticleState.

    The scalar constants that need no new code (rho0, c0 and what derives from it, p_b, the
    ideal gas's gamma, av_alpha, av_beta, nu, delta, shifting, gravity: see
    :mod:`taisph.physics.constants`) are read at run time from the small field ``rt``
    (:meth:`const` in the kernels), set by :meth:`set_constants`: changing them reuses the
    compiled kernels. The attributes of the same names (``self.c0``, ...) are the values at
    construction, for host-side code."""

    def __init__(self, fb, params: SolverParams, state, cells, kernel, eos, real, search=None,
                 half_pairs=False, terms=()):
        self.prm = params
        self.n = state.n
        self.dim = params.dim
        self.cells = cells
        self.search = cells if search is None else search  # the neighbour loops' source
        self.kern = kernel
        self.eos = eos
        self.support = float(kernel.support)
        self.alpha = params.alpha
        self.gravity = ti.Vector(list(params.gravity), dt=real)
        self.gravity_list = params.gravity
        self.continuity = params.continuity
        self.summation = not params.continuity
        self.energy = params.energy
        self.radvary = params.radvary
        self.h_pairing = params.h_pairing  # eqs. (1), (60), (61): compile-time
        self.pressure_form = params.pressure_form  # eq. (5), (62) or (71): compile-time
        # the kernel-gradient correction of the pressure term, eqs. (77)-(79): compile-time
        self.gradient_correction = bool(getattr(params, "gradient_correction", False))
        # the sweeps of the zeroth-order correction of the pressure term, eq. (81): compile-time
        self.kernel_sum_correction = int(getattr(params, "kernel_sum_correction", 0))
        self.av = params.artificial_viscosity
        self.av_form = params.av_form  # Pi_ij of eq. (27) or (63)
        # what Pi_ij sees against a wall particle (eq. (27), (69) or (70)): compile-time
        self.av_walls = params.av_walls
        self.conduction = params.energy and params.conduction > 0  # eq. (64) compiled in
        self.av_alpha, self.av_beta = params.av_alpha, params.av_beta
        self.nu = params.nu
        self.background_pressure = params.background_pressure
        self.delta = params.delta if params.continuity else 0.0
        self.rho0, self.c0 = params.rho0, params.c0
        self.rho0_over_c02 = params.rho0 / (params.c0 * params.c0)  # no division per pair
        # the runtime constants (physics/constants.py), shared with the EOS
        self.rt_host = rt_constants.from_params(params)
        self.rt = ti.field(real)
        fb.dense(ti.i, len(rt_constants.NAMES)).place(self.rt)
        self._rt_np = np.float32 if real == ti.f32 else np.float64
        eos.rt = self.rt
        self.viscous = params.nu > 0
        self.has_walls = params.has_walls
        # the wall normals of eq. (33): (outer lo, outer hi, inner lo, inner hi, a slab?) per
        # wall region, compile-time constants
        self.wall_boxes = [b + (any(lo > hi for lo, hi in zip(b[2], b[3])),)
                           for b in params.wall_boxes]
        self.volume_coefficient = params.volume_coefficient
        lay = state.layout
        self.rad_field = lay.rad_field
        self.m_field = lay.m_field
        self.rad_value, self.m_value = lay.rad_value, lay.m_value
        self.wall_velocity = lay.wall_velocity
        self.ghosts = lay.ghosts
        # fields (bound here so the kernels read them directly)
        self.x, self.v, self.a, self.a_prev = state.x, state.v, state.a, state.a_prev
        self.rho, self.p, self.kind, self.id = state.rho, state.p, state.kind, state.id
        self.drho, self.drho_prev = state.drho, state.drho_prev
        self.e, self.de, self.de_prev = state.e, state.de, state.de_prev
        self.rad, self.m, self.vw = state.rad, state.m, state.vw
        self.ghost = state.ghost
        self.tmp_s = state._tmp_s
        self.tmp_v = state._tmp_v  # scratch of the re-ordering, free between steps
        self.shifting = params.shifting
        self.n_chunks = runtime.loop_chunks(self.n, N_CHUNKS)
        self.chunk = (self.n + self.n_chunks - 1) // self.n_chunks
        self.chunk_stats = ti.field(real)
        self.chunk_bad_id = ti.field(ti.i32)
        fb.dense(ti.ij, (self.n_chunks, N_STATS)).place(self.chunk_stats)
        fb.dense(ti.i, self.n_chunks).place(self.chunk_bad_id)
        self.pr2 = ti.field(real)  # p / rho^2 per particle, set with p: no division per pair
        fb.dense(ti.i, self.n).place(self.pr2)
        self.kgc = None  # L_i = M_i^-1 per particle (eqs. (77), (79)), with gradient_correction
        if self.gradient_correction:
            self.kgc = ti.Matrix.field(self.dim, self.dim, real)
            fb.dense(ti.i, self.n).place(self.kgc)
        # psi_i of eq. (81), and the next sweep's (each sweep reads its neighbours' psi)
        self.psi = self.psi_next = None
        if self.kernel_sum_correction:
            self.psi = ti.Vector.field(self.dim, real)
            self.psi_next = ti.Vector.field(self.dim, real)
            fb.dense(ti.i, self.n).place(self.psi, self.psi_next)
        self.vol = None  # m / rho per particle, for the delta-SPH term
        if self.delta > 0:
            self.vol = ti.field(real)
            fb.dense(ti.i, self.n).place(self.vol)
        # the pair terms this scene needs (eqs. 4, 5, 7; physics/terms.py), then the user's
        self.terms = pair_terms.standard_terms(self) + list(terms)
        self.channels = pair_terms.channels(self.terms)
        self.pair_width = self.dim + len(self.channels)  # a pair's record: F_ij, then channels
        self.half_pairs = bool(half_pairs) and hasattr(self.search, "request_pairs")
        # the storing pass evaluates the pairs ``lanes`` at a time (0: row by row)
        self.lanes = runtime.pair_lanes(real) if self.half_pairs else 0
        self.pairs = None
        if self.half_pairs:
            # in blocks of lanes for Taichi's parallel loops; flat where the loops are serial
            # (LLVM packs the lanes there anyway, and the rows' reads of a flat array cost
            # less: a 2-D f64 step on one thread 4.3-4.6 against 5.1-5.3 ms, kernel profiler)
            block = 0 if runtime.serial_loops() else self.lanes
            self.pairs = PairStore(self.pair_width, real, block)
            self.search.request_pairs(self.pairs, self.lanes)
        self.lane_type = ti.types.vector(max(self.lanes, 1), real)
        self.stats_host = None
        # the reduced statistics come back through a host array the kernel writes: measured
        # on one thread, a launch that returns 10 values took 59 us, one writing them 19 us
        self.stats_out = np.zeros(N_STATS, np.float32 if real == ti.f32 else np.float64)
        self.stats_array = ti.types.ndarray(dtype=real, ndim=1)

        @ti.kernel
        def _reduce(out: self.stats_array):
            self.write_stats(out, self._reduce_all())

        self._reduce = _reduce

    # ------------------------------------------------------------------ runtime constants
    def set_constants(self, params) -> None:
        """Load the runtime constants of ``params`` (:func:`taisph.physics.constants.from_params`,
        each computed in f64 and cast once to the run's precision) into the field ``rt``; the
        host-side values (``prm``, ``nu``, ...) follow. Only the values may change: which terms
        are compiled in is fixed at construction."""
        self.prm = params
        self.rt_host = rt_constants.from_params(params)
        self.av_alpha, self.av_beta = params.av_alpha, params.av_beta
        self.nu = params.nu
        self.background_pressure = params.background_pressure
        self.delta = params.delta if params.continuity else 0.0
        self.rho0, self.c0 = params.rho0, params.c0
        self.rho0_over_c02 = params.rho0 / (params.c0 * params.c0)
        self.shifting = params.shifting
        self.gravity_list = params.gravity
        self.rt.from_numpy(np.array([self.rt_host[k] for k in rt_constants.NAMES],
                                    np.float64).astype(self._rt_np))

    @ti.func
    def gravity_now(self):
        """The gravity vector g (read at run time)."""
        return ti.Vector([self.rt[rt_constants.GRAVITY_INDEX[k]] for k in ti.static(range(self.dim))])

    # ------------------------------------------------------------------ per-particle accessors
    @ti.func
    def rad_of(self, j):
        r = ti.cast(self.rad_value, float)
        if ti.static(self.rad_field):
            r = self.rad[j]
        return r

    @ti.func
    def m_of(self, j):
        m = ti.cast(self.m_value, float)
        if ti.static(self.m_field):
            m = self.m[j]
        return m

    @ti.func
    def owned(self, i):
        """False for a ghost (a copy of another rank's particle); always True in one process."""
        ok = True
        if ti.static(self.ghosts):
            ok = self.ghost[i] == 0
        return ok

    @ti.func
    def h_of(self, j):
        """Smoothing length h_j = alpha rad_j, eq. (1)."""
        return self.alpha * self.rad_of(j)

    @ti.func
    def e_of(self, j):
        e = ti.cast(0.0, float)
        if ti.static(self.energy):
            e = self.e[j]
        return e

    # ------------------------------------------------------------------ density, eq. (3)
    @ti.func
    def _summation_task(self, i, j, x_ij, r, acc: ti.template()):
        """rho_i = sum_j m_j W(r_ij, h_ij), eq. (3) (the pair's mean h, self term included);
        with the grad-h pressure form, particle i's own kernel W(r_ij, h_i) (eq. (72))."""
        if ti.static(self.pressure_form == "grad_h"):
            acc.rho += self.m_of(j) * self.kern.w(r, acc.h_i)
        else:
            acc.rho += self.m_of(j) * pair_w(self, r, acc.h_i, self.h_of(j))

    @ti.func
    def density_summation_one(self, i, ns, cutoff):
        if self.kind[i] == FLUID:
            acc = ti.Struct(rho=0.0, h_i=self.h_of(i))
            self.search.for_each_neighbor(i, ns, cutoff, self._summation_task, acc)
            self.rho[i] = acc.rho

    @ti.func
    def density_summation_body(self, ns, cutoff):
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            self.density_summation_one(i, ns, cutoff)

    @ti.func
    def _shepard_task(self, i, j, x_ij, r, acc: ti.template()):
        wij = pair_w(self, r, acc.h_i, self.h_of(j))
        acc.num += self.m_of(j) * wij
        acc.den += self.m_of(j) / self.rho[j] * wij

    @ti.kernel
    def shepard(self, ns: ti.i32, cutoff: float):
        """Shepard re-initialisation of a continuity density (Colagrossi & Landrini 2003):
        rho_i = sum_j m_j W_ij / sum_j (m_j / rho_j) W_ij."""
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            self.tmp_s[i] = self.rho[i]
            if self.kind[i] == FLUID:
                acc = ti.Struct(num=0.0, den=0.0, h_i=self.h_of(i))
                self.search.for_each_neighbor(i, ns, cutoff, self._shepard_task, acc)
                if acc.den > 0:
                    self.tmp_s[i] = acc.num / acc.den
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            self.rho[i] = self.tmp_s[i]
            if self.kind[i] == FLUID:
                self.p[i] = self.eos.pressure(self.rho[i], self.e_of(i))

    # ------------------------------------------------------------------ particle shifting
    @ti.func
    def _shift_task(self, i, j, x_ij, r, acc: ti.template()):
        h_j = self.h_of(j)
        if j != i and r < self.support * pair_reach(self, acc.h_i, h_j):
            acc.grad_c += self.m_of(j) / self.rho[j] * ti.Vector(pair_grad_w(
                self, [x_ij[k] for k in ti.static(range(self.dim))], r, acc.h_i, h_j))

    @ti.kernel
    def shift(self, ns: ti.i32, cutoff: float):
        """Fickian particle shifting (Xu et al. 2009; Lind et al. 2012) with a step-independent
        coefficient in the h^2 form of Sun et al. (2017):
        dr_i = -beta h_i^2 grad C_i, grad C_i = sum_j (m_j / rho_j) grad W_ij, capped at
        |dr_i| <= 0.1 h_i; fluid particles only, velocities and densities are kept (no Taylor
        correction). Moves particles down the gradient of their concentration: it undoes the
        clumping of the tensile instability in flows without a free surface."""
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            self.tmp_v[i] = ti.Vector.zero(float, self.dim)
            if self.kind[i] == FLUID and self.owned(i):  # (a ghost moves with its owner)
                acc = ti.Struct(grad_c=ti.Vector.zero(float, self.dim), h_i=self.h_of(i))
                self.search.for_each_neighbor(i, ns, cutoff, self._shift_task, acc)
                dr = self.const("neg_shifting") * acc.h_i * acc.h_i * acc.grad_c
                cap = 0.1 * acc.h_i
                nrm = dr.norm()
                if nrm > cap:
                    dr *= cap / nrm
                self.tmp_v[i] = dr
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            if self.kind[i] == FLUID and self.owned(i):
                x = self.x[i] + self.tmp_v[i]
                for k in ti.static(range(self.dim)):
                    if ti.static(self.cells.periodic[k]):
                        lo_k, len_k = self.cells.lo[k], self.cells.length[k]
                        x[k] = lo_k + (x[k] - lo_k) - len_k * ti.floor((x[k] - lo_k) / len_k)
                self.x[i] = x

    # ------------------------------------------------------------------ EOS and walls
    @ti.func
    def _wall_task(self, i, j, x_ij, r, acc: ti.template()):
        if self.kind[j] == FLUID:
            wij = pair_w(self, r, acc.h_i, self.h_of(j))
            acc.sw += wij
            acc.spw += self.p[j] * wij
            acc.srxw += self.rho[j] * wij * x_ij
            if ti.static(self.wall_boxes):
                # eq. (33): along the wall the fluid's own acceleration, the pressure difference
                # bounded by the hydrostatic one (zero where the normal n is unknown)
                n = acc.n_w
                x_t = (x_ij - n.dot(x_ij) * n) * acc.nn
                hydro = self.rho[j] * acc.g.dot(x_t)
                own = self.rho[j] * (acc.g - self.a[j]).dot(x_t)
                own = ti.min(ti.max(own, ti.min(hydro, 0.0)), ti.max(hydro, 0.0))
                acc.sax += wij * (hydro - own)
            if ti.static(self.wall_velocity):
                acc.svw += wij * self.v[j]

    @ti.func
    def eos_one(self, i):
        """Fluid pressure from the EOS (eq. (6) or its Tait / ideal-gas forms), with p / rho^2
        and the volume m / rho that the pair loop reads."""
        if self.kind[i] == FLUID:
            rho = self.rho[i]
            p = self.eos.pressure(rho, self.e_of(i))
            self.p[i] = p
            self.pr2[i] = p / (rho * rho)
            if ti.static(self.delta > 0):
                self.vol[i] = self.m_of(i) / rho

    @ti.func
    def walls_body(self, ns, cutoff):
        """The wall particles (:meth:`wall_one`)."""
        if ti.static(self.has_walls):
            if ti.static(runtime.serial_loops()):
                ti.loop_config(serialize=True)
            for i in range(self.n):
                self.load_constants()  # once a particle, not once a pair (physics/constants.py)
                self.wall_one(i, ns, cutoff)
                self.forget_constants()

    @ti.func
    def wall_normal(self, x):
        """The unit normal of the wall at wall particle position ``x`` (docs/equations.md, eq.
        (33)): outside the free inside of its Scene.add_wall_box region, the direction from the
        nearest point of that inside; in an add_plate slab, the axis of its nearest face; the
        zero vector for a wall particle of no region (eq. (33) is then Adami's as published)."""
        n = ti.Vector.zero(float, self.dim)
        found = 0
        for b in ti.static(self.wall_boxes):
            olo, ohi = ti.Vector(b[0], float), ti.Vector(b[1], float)
            if found == 0 and (x >= olo).all() and (x <= ohi).all():
                found = 1
                if ti.static(b[4]):  # a slab
                    best = ti.cast(1e30, float)
                    for k in ti.static(range(self.dim)):
                        if x[k] - olo[k] < best:
                            best = x[k] - olo[k]
                            n = -ti.Vector.unit(self.dim, k, float)
                        if ohi[k] - x[k] < best:
                            best = ohi[k] - x[k]
                            n = ti.Vector.unit(self.dim, k, float)
                else:
                    ilo, ihi = ti.Vector(b[2], float), ti.Vector(b[3], float)
                    d = x - ti.min(ti.max(x, ilo), ihi)
                    if d.norm() > 0:
                        n = d / d.norm()
        return n

    @ti.func
    def wall_one(self, i, ns, cutoff):
        """Wall particle i by Adami, Hu & Adams (2012) for static walls, eqs. (33)-(35):
        p_w = (sum_f p_f W_wf + sum_f rho_f (g . x_n + [(g - a_f) . x_t]) W_wf) / sum_f W_wf
        with x_n, x_t the parts of x_wf across and along the wall (the hydrostatic balance holds
        across the wall, not along it; [.] bounded between 0 and rho_f g . x_t),
        rho_w = EOS^-1(p_w), no-slip ghost velocity v_w = -sum_f v_f W_wf / sum_f W_wf."""
        if ti.static(self.has_walls):
            if self.kind[i] == WALL:
                n_w = ti.Vector.zero(float, self.dim)
                if ti.static(self.wall_boxes):
                    n_w = self.wall_normal(self.x[i])
                acc = ti.Struct(sw=0.0, spw=0.0, srxw=ti.Vector.zero(float, self.dim),
                                svw=ti.Vector.zero(float, self.dim), h_i=self.h_of(i), n_w=n_w,
                                nn=n_w.dot(n_w), g=self.gravity_now(), sax=0.0)
                self.search.for_each_neighbor(i, ns, cutoff, self._wall_task, acc)
                pw = ti.cast(self.const("pb"), float)
                if acc.sw > 0:
                    pw = (acc.spw + acc.g.dot(acc.srxw) - acc.sax) / acc.sw
                self.p[i] = pw
                rho_w = self.eos.density(pw)
                self.rho[i] = rho_w
                self.pr2[i] = pw / (rho_w * rho_w)
                if ti.static(self.delta > 0):
                    self.vol[i] = 0.0  # delta-SPH diffuses over fluid neighbours only
                if ti.static(self.wall_velocity):
                    vw = ti.Vector.zero(float, self.dim)
                    if acc.sw > 0:
                        vw = -acc.svw / acc.sw
                    self.vw[i] = vw

    @ti.func
    def pressure_and_walls_body(self, ns, cutoff):
        """The fluid's EOS (:meth:`eos_one`), then the wall particles (:meth:`walls_body`)."""
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            self.eos_one(i)
        self.walls_body(ns, cutoff)

    # ------------------------------------------------------------------ gradient correction, eqs. (77)-(79)
    @ti.func
    def _moment_task(self, i, j, x_ij, r, acc: ti.template()):
        """M_i += V_j (x_j - x_i) (x) grad_i W_ij, eq. (77), over fluid and wall neighbours."""
        h_j = self.h_of(j)
        if j != i and r < self.support * pair_reach(self, acc.h_i, h_j):
            xs = [x_ij[k] for k in ti.static(range(self.dim))]
            gw = pair_grad_w(self, xs, r, acc.h_i, h_j)
            v_j = self.m_of(j) / self.rho[j]
            for a in ti.static(range(self.dim)):
                for b in ti.static(range(self.dim)):
                    acc.M[a, b] += v_j * (-xs[a]) * gw[b]

    @ti.func
    def smallest_moment(self, M):
        """The guard's measure of how far M is from singular, eq. (79): its smallest eigenvalue
        (1-D, 2-D: of its symmetric part, exactly); in 3-D the Gershgorin lower bound
        min_a (M_aa - sum_{b != a} |M_ab + M_ba| / 2)."""
        lam = M[0, 0]
        if ti.static(self.dim == 2):
            half_tr = 0.5 * (M[0, 0] + M[1, 1])
            half_d = 0.5 * (M[0, 0] - M[1, 1])
            off = 0.5 * (M[0, 1] + M[1, 0])
            lam = half_tr - ti.sqrt(half_d * half_d + off * off)
        if ti.static(self.dim == 3):
            lam = ti.cast(BIG, float)
            for a in ti.static(range(3)):
                row = M[a, a]
                for b in ti.static(range(3)):
                    if ti.static(b != a):
                        row -= 0.5 * ti.abs(M[a, b] + M[b, a])
                lam = ti.min(lam, row)
        return lam

    @ti.func
    def correction_one(self, i, ns, cutoff):
        """L_i of fluid particle i, eqs. (77), (79): M_i^-1 where the smallest eigenvalue
        lambda of M_i is at least KGC_FULL, the identity where it is at most KGC_NONE (a free
        surface: 0.50 on the square lattice's top row, 0.93 on the next, 0.9937 inside), and
        w M_i^-1 + (1 - w) I between, w = (lambda - KGC_NONE) / (KGC_FULL - KGC_NONE).
        Wall particles keep the identity (a fluid-wall pair uses the fluid's L, eq. (78))."""
        if ti.static(self.gradient_correction):
            eye = ti.Matrix.identity(float, self.dim)
            L = eye
            if self.kind[i] == FLUID:
                acc = ti.Struct(M=ti.Matrix.zero(float, self.dim, self.dim), h_i=self.h_of(i))
                self.search.for_each_neighbor(i, ns, cutoff, self._moment_task, acc)
                lam = self.smallest_moment(acc.M)
                w = ti.min(ti.max((lam - KGC_NONE) / (KGC_FULL - KGC_NONE), 0.0), 1.0)
                if w > 0.0:
                    L = w * acc.M.inverse() + (1.0 - w) * eye
            self.kgc[i] = L

    # ------------------------------------------------------------------ zeroth-order correction, eq. (81)
    @ti.func
    def _kernel_sum_task(self, i, j, x_ij, r, acc: ti.template()):
        """Neighbour j's share of eq. (81)'s residual, S~_i += V_j (grad_i W_ij + (psi_i -
        psi_j) W_ij), and of the kernel sum k_i += V_j W_ij; fluid and wall neighbours (a wall
        particle's psi is 0)."""
        h_j = self.h_of(j)
        if j != i and r < self.support * pair_reach(self, acc.h_i, h_j):
            xs = [x_ij[k] for k in ti.static(range(self.dim))]
            gw = pair_grad_w(self, xs, r, acc.h_i, h_j)
            w = pair_w(self, r, acc.h_i, h_j)
            v_j = self.m_of(j) / self.rho[j]
            acc.k += v_j * w
            d = acc.psi_i - self.psi[j]
            for a in ti.static(range(self.dim)):
                acc.S[a] += v_j * (gw[a] + d[a] * w)

    @ti.func
    def kernel_sum_sweep_one(self, i, ns, cutoff):
        """One Jacobi sweep of eq. (81) for fluid particle i: psi'_i = psi_i - b_i S~_i / k_i.
        b_i scales the sweep's step: 1 with a full kernel (k_i >= KSC_FULL), 0 at a free
        surface (k_i <= KSC_NONE: psi stays 0 there, whose S_i is the surface's own, as eq.
        (79)'s guard leaves L_i = I), a ramp between, where the few sweeps correct part of S~_i
        (a step factor, not a blend of the fixed point: more sweeps correct more of it)."""
        if self.kind[i] == FLUID:
            h_i = self.h_of(i)
            acc = ti.Struct(S=ti.Vector.zero(float, self.dim), h_i=h_i, psi_i=self.psi[i],
                            k=self.m_of(i) / self.rho[i] * pair_w(self, 0.0, h_i, h_i))
            self.search.for_each_neighbor(i, ns, cutoff, self._kernel_sum_task, acc)
            b = ti.min(ti.max((acc.k - KSC_NONE) / (KSC_FULL - KSC_NONE), 0.0), 1.0)
            self.psi_next[i] = acc.psi_i - b * acc.S / acc.k

    @ti.func
    def kernel_sum_zero_one(self, i):
        """psi_i = 0 before the first sweep (each step starts afresh: psi is no state)."""
        self.psi[i] = ti.Vector.zero(float, self.dim)

    @ti.func
    def kernel_sum_copy_one(self, i):
        """The sweep's psi'_i becomes psi_i (fluid; a wall particle keeps 0)."""
        if self.kind[i] == FLUID:
            self.psi[i] = self.psi_next[i]

    @ti.func
    def psi_of(self, i):
        """psi_i of eq. (81) with the correction; 0 (unused) without it."""
        if ti.static(self.kernel_sum_correction):
            return self.psi[i]
        else:
            return 0.0

    @property
    def has_correction(self) -> bool:
        """Whether a step runs the per-particle pass before the forces (eqs. (79), (81))."""
        return self.gradient_correction or self.kernel_sum_correction > 0

    @ti.func
    def correction_body(self, ns, cutoff):
        if ti.static(self.gradient_correction):
            if ti.static(runtime.serial_loops()):
                ti.loop_config(serialize=True)
            for i in range(self.n):
                self.correction_one(i, ns, cutoff)
        if ti.static(self.kernel_sum_correction):
            if ti.static(runtime.serial_loops()):
                ti.loop_config(serialize=True)
            for i in range(self.n):
                self.kernel_sum_zero_one(i)
            for _ in ti.static(range(self.kernel_sum_correction)):
                if ti.static(runtime.serial_loops()):
                    ti.loop_config(serialize=True)
                for i in range(self.n):
                    self.kernel_sum_sweep_one(i, ns, cutoff)
                if ti.static(runtime.serial_loops()):
                    ti.loop_config(serialize=True)
                for i in range(self.n):
                    self.kernel_sum_copy_one(i)

    @ti.kernel
    def correction(self, ns: ti.i32, cutoff: float):
        """One launch of :meth:`correction_body`: L_i of eqs. (77), (79) and the sweeps of psi_i,
        eq. (81), at the current positions and densities (after :meth:`pressure_and_walls`: the
        walls' V_j = m_j / rho_j)."""
        self.correction_body(ns, cutoff)

    @ti.func
    def L_of(self, i):
        """L_i (eq. (79)) with the gradient correction; 0 (unused) without it."""
        if ti.static(self.gradient_correction):
            return self.kgc[i]
        else:
            return 0.0

    # ------------------------------------------------------------------ momentum, continuity, energy
    @ti.func
    def row_pair(self, i, j, x_ij, r, acc: ti.template()):
        """The :class:`~taisph.physics.terms.Pair` (i, j) as row i sees it (``acc``: row i's
        quantities, :meth:`_row_state`); a wall j's no-slip velocity for the viscosity."""
        dim = ti.static(self.dim)
        h_j = self.h_of(j)
        h_ij = pair_h(self, acc.h_i, h_j)
        xs = [x_ij[k] for k in ti.static(range(dim))]
        gw = pair_grad_w(self, xs, r, acc.h_i, h_j)
        gd = pair_grad_w_half_difference(self, xs, r, acc.h_i, h_j)
        rho_j = self.rho[j]
        v_ij = acc.v_i - self.v[j]
        vs = [v_ij[k] for k in ti.static(range(dim))]
        vv = [self._viscous_v(j, acc.v_i, vs[k], k) for k in ti.static(range(dim))]
        v_av = self._av_v(j, v_ij)
        va = [v_av[k] for k in ti.static(range(dim))]
        c_j = (self.eos.sound_speed(rho_j, self.e_of(j))
               if ti.static(self.eos.av_sound_speed == "local") else 0.0 * rho_j)
        inv_d = 1.0 / (r * r + 0.01 * h_ij * h_ij)
        vdotg = dot(vs, gw)
        xdotg = dot(xs, gw)
        # a wall particle j has no L of its own: the pair uses the fluid's (eq. (78)); empty
        # lists without the correction (an assignment inside a static if would make them a
        # Taichi matrix)
        Lj = self.pair_L_j(j, acc)
        D = ti.static(dim if self.gradient_correction else 0)
        L_i = [[acc.L_i[a, b] for b in ti.static(range(D))] for a in ti.static(range(D))]
        L_j = [[Lj[a, b] for b in ti.static(range(D))] for a in ti.static(range(D))]
        # psi_i, psi_j and W_ij of eq. (81): empty lists without it (a wall j's psi is 0)
        K = ti.static(dim if self.kernel_sum_correction else 0)
        psi_j = self.psi_of(j)
        ps_i = [acc.psi_i[a] for a in ti.static(range(K))]
        ps_j = [psi_j[a] for a in ti.static(range(K))]
        w_ij = [pair_w(self, r, acc.h_i, h_j) for _ in ti.static(range(1 if K else 0))]
        return Pair(x=xs, r=r, h=h_ij, gw=gw, gd=gd, v=vs, vv=vv, va=va, rho_i=acc.rho_i, rho_j=rho_j,
                    P_i=acc.P_i, P_j=self.pr2[j], c_i=acc.c_i, c_j=c_j, inv_d=inv_d,
                    vdotg=vdotg, xdotg=xdotg, vdotgd=pair_v_dot_gd(self, vs, gd),
                    m_i=self.m_of(i), m_j=self.m_of(j),
                    e_i=self.e_of(i), e_j=self.e_of(j), L_i=L_i, L_j=L_j,
                    psi_i=ps_i, psi_j=ps_j, w=w_ij)

    @ti.func
    def pair_L_j(self, j, acc: ti.template()):
        """L_j of a pair in row i (eq. (78)): particle j's own, or row i's L_i when j is a wall
        particle; 0 (unused) without the gradient correction."""
        if ti.static(self.gradient_correction):
            Lj = self.kgc[j]
            if self.kind[j] != FLUID:
                Lj = acc.L_i
            return Lj
        else:
            return 0.0

    @ti.func
    def _viscous_v(self, j, v_i, v_ij_k, k: ti.template()):
        """Component k of the velocity difference the viscosity sees: v_i - v_w with a wall j's
        no-slip ghost velocity (Adami et al. 2012, eq. (22)), else v_ij."""
        out = v_ij_k
        if ti.static(self.wall_velocity):
            out = ti.select(self.kind[j] == WALL, v_i[k] - self.vw[j][k], v_ij_k)
        return out

    @ti.func
    def _av_v(self, j, v_ij):
        """The velocity difference the artificial viscosity sees (a vector): v_ij,
        except against a wall particle j with ``av_walls`` 'normal' (its part along the wall's
        normal n_j, eq. (69): (n_j . v_ij) n_j; v_ij where the wall has no normal) or 'none'
        (zero, eq. (70): no Pi_ij against walls)."""
        out = v_ij
        if ti.static(self.has_walls and self.av and self.av_walls == "none"):
            if self.kind[j] == WALL:
                out = ti.Vector.zero(float, self.dim)
        if ti.static(self.has_walls and self.av and self.av_walls == "normal"):
            if self.kind[j] == WALL:
                n = self.wall_normal(self.x[j])
                if n.dot(n) > 0.0:
                    out = n.dot(v_ij) * n
        return out

    @ti.func
    def _pair_terms(self, i, j, x_ij, r, acc: ti.template()):
        """The record of the pair (i, j): its terms (:func:`taisph.physics.terms.evaluate`),
        zero outside the support and for j = i. The force and the antisymmetric channels change
        sign exactly with (i, j) -> (j, i) and the rest do not, so a pair evaluated once serves
        both particles bit for bit."""
        out = ti.Vector.zero(float, self.pair_width)
        # with one radius the loop's cutoff is already 2 h: no second test
        inside = True
        if ti.static(self.rad_field):
            inside = r < self.support * pair_reach(self, acc.h_i, self.h_of(j))
        if j != i and inside:
            rec = pair_terms.evaluate(self, self.terms, self.row_pair(i, j, x_ij, r, acc), self.dim)
            for k in ti.static(range(self.pair_width)):
                out[k] = rec[k]
        return out

    @ti.func
    def _store_lanes(self, blk, cutoff):
        """Slots ``pairs.first_slot + lanes * blk`` .. of the lists' pairs
        (:meth:`VerletList.link`): loads ``lanes`` pairs into lane vectors, evaluates the same
        terms as the rows (:func:`taisph.physics.terms.evaluate` on lanes, its branches being
        selects) and stores them, so that LLVM packs the block into SIMD instructions (the
        force pass on one thread 1.36 against 2.20 ms row by row, benchmarks/profile_step.py).
        Bit for bit the row-by-row values (tests/test_neighbors.py)."""
        L = ti.static(self.lanes)
        first = ti.static(self.pairs.first_slot)
        dim = ti.static(self.dim)
        n_own = self.search.n_own[None]
        xs = [self.lane_type(0.0) for _ in ti.static(range(dim))]
        vs = [self.lane_type(0.0) for _ in ti.static(range(dim))]
        rho_i, rho_j = self.lane_type(0.0), self.lane_type(0.0)
        P_i, P_j = self.lane_type(0.0), self.lane_type(0.0)
        h_a, h_b = self.lane_type(0.0), self.lane_type(0.0)
        c_i, c_j = self.lane_type(0.0), self.lane_type(0.0)
        m_i, m_j = self.lane_type(0.0), self.lane_type(0.0)
        e_i, e_j = self.lane_type(0.0), self.lane_type(0.0)
        D = ti.static(dim if self.gradient_correction else 0)
        La = [[self.lane_type(0.0) for _ in ti.static(range(D))] for _ in ti.static(range(D))]
        Lb = [[self.lane_type(0.0) for _ in ti.static(range(D))] for _ in ti.static(range(D))]
        K = ti.static(dim if self.kernel_sum_correction else 0)
        Pa = [self.lane_type(0.0) for _ in ti.static(range(K))]
        Pb = [self.lane_type(0.0) for _ in ti.static(range(K))]
        for l in ti.static(range(L)):
            p = ti.min(first + blk * L + l, n_own)  # past the end: the last pair again
            i = self.search.own_i[p]
            j = self.search.nbr[self.search.own_q[p]]
            d = self.cells.displacement(self.x[i], self.x[j])
            v_ij = self.v[i] - self.v[j]
            for k in ti.static(range(dim)):
                xs[k][l] = d[k]
                vs[k][l] = v_ij[k]
            ri, rj = self.rho[i], self.rho[j]
            rho_i[l] = ri
            rho_j[l] = rj
            P_i[l] = self.pr2[i]
            P_j[l] = self.pr2[j]
            h_a[l] = self.h_of(i)
            h_b[l] = self.h_of(j)
            if ti.static(self.m_field):
                m_i[l] = self.m[i]
                m_j[l] = self.m[j]
            if ti.static(self.eos.av_sound_speed == "local"):
                c_i[l] = self.eos.sound_speed(ri, self.e_of(i))
                c_j[l] = self.eos.sound_speed(rj, self.e_of(j))
            if ti.static(self.energy):
                e_i[l] = self.e[i]
                e_j[l] = self.e[j]
            if ti.static(self.gradient_correction):  # fluid pairs: both L of their own
                for a in ti.static(range(D)):
                    for b in ti.static(range(D)):
                        La[a][b][l] = self.kgc[i][a, b]
                        Lb[a][b][l] = self.kgc[j][a, b]
            if ti.static(self.kernel_sum_correction):  # fluid pairs: psi of eq. (81)
                for a in ti.static(range(K)):
                    Pa[a][l] = self.psi[i][a]
                    Pb[a][l] = self.psi[j][a]
        if ti.static(not self.m_field):
            m_i = self.lane_type(self.m_value)
            m_j = self.lane_type(self.m_value)
        r2 = dot(xs, xs)
        r = ti.sqrt(r2)
        h_ij = pair_h(self, h_a, h_b)
        inside = ((r2 < cutoff * cutoff) & (r < self.support * pair_reach(self, h_a, h_b))
                  if ti.static(self.rad_field) else r2 < cutoff * cutoff)
        gw = pair_grad_w(self, xs, r, h_a, h_b)
        gd = pair_grad_w_half_difference(self, xs, r, h_a, h_b)
        inv_d = 1.0 / (r * r + 0.01 * h_ij * h_ij)
        vdotg = dot(vs, gw)
        xdotg = dot(xs, gw)
        # fluid pairs only: both viscosities see v_ij
        out = pair_terms.evaluate(self, self.terms, Pair(
            x=xs, r=r, h=h_ij, gw=gw, gd=gd, v=vs, vv=vs, va=vs, rho_i=rho_i, rho_j=rho_j, P_i=P_i, P_j=P_j,
            c_i=c_i, c_j=c_j, inv_d=inv_d, vdotg=vdotg, xdotg=xdotg, vdotgd=pair_v_dot_gd(self, vs, gd),
            m_i=m_i, m_j=m_j,
            e_i=e_i, e_j=e_j, L_i=La, L_j=Lb, psi_i=Pa, psi_j=Pb,
            w=[pair_w(self, r, h_a, h_b) for _ in ti.static(range(1 if K else 0))]), dim)
        # every lane stored (slots past n_own are spare; slot 0 stays zero: j = i), each value's
        # lanes side by side: conditional or interleaved stores would keep LLVM from packing
        keep = [inside[l] & (blk > 0) if ti.static(l == 0 and first == 0) else inside[l]
                for l in ti.static(range(L))]
        for k in ti.static(range(self.pair_width)):
            for l in ti.static(range(L)):
                self.pairs.c[k][first + blk * L + l] = ti.select(keep[l], out[k][l], 0.0)

    @ti.func
    def lane_blocks(self):
        """The blocks of ``lanes`` slots that hold slots ``pairs.first_slot`` .. n_own
        (:meth:`_store_lanes`)."""
        return (self.search.n_own[None] + self.lanes - self.pairs.first_slot) // self.lanes

    @ti.func
    def store_lanes_body(self, cutoff):
        """The storing pass over the pair slots, ``lanes`` pairs an iteration."""
        if ti.static(self.lanes > 0):
            if ti.static(runtime.serial_loops()):
                ti.loop_config(serialize=True)
            for blk in range(self.lane_blocks()):
                self.load_constants()
                self._store_lanes(blk, cutoff)
                self.forget_constants()

    @ti.func
    def _force_task(self, i, j, x_ij, r, acc: ti.template()):
        pair_terms.gather(self, self.terms, acc, j, self._pair_terms(i, j, x_ij, r, acc), 1.0,
                          self.dim)

    @ti.func
    def _store_task(self, i, j, x_ij, r, p, acc: ti.template()):
        self.pairs.store(p, self._pair_terms(i, j, x_ij, r, acc))

    @ti.func
    def _gather_task(self, i, j, p, sgn, acc: ti.template()):
        pair_terms.gather(self, self.terms, acc, j, self.pairs.record(p), sgn, self.dim)

    @ti.func
    def _row_state(self, i):
        rho_i = self.rho[i]
        return ti.Struct(a=ti.Vector.zero(float, self.dim), drho=0.0, de=0.0,
                         h_i=self.h_of(i), v_i=self.v[i], rho_i=rho_i, P_i=self.pr2[i],
                         c_i=self.eos.sound_speed(rho_i, self.e_of(i)), L_i=self.L_of(i),
                         psi_i=self.psi_of(i))

    @ti.func
    def store_pairs_body(self, cutoff):
        """With pair storage (``half_pairs``): each fluid pair evaluated once, in the row that
        holds it (:meth:`VerletList.link`); ghost rows too, an owned particle reads their pairs."""
        if ti.static(self.half_pairs):
            if ti.static(self.lanes > 0):
                self.store_lanes_body(cutoff)
            else:
                if ti.static(runtime.serial_loops()):
                    ti.loop_config(serialize=True)
                for i in range(self.n):
                    self.load_constants()
                    self.store_one(i, cutoff)
                    self.forget_constants()

    @ti.func
    def store_one(self, i, cutoff):
        """The fluid pairs row i holds (:meth:`VerletList.for_each_own_pair`): they read fluid
        neighbours only, so this may run beside :meth:`wall_one`."""
        if ti.static(self.half_pairs and self.lanes == 0):
            if self.kind[i] == FLUID:
                acc = self._row_state(i)
                self.search.for_each_own_pair(i, cutoff, self._store_task, self.pairs.clear, acc)

    @ti.func
    def force_one(self, i, ns, cutoff):
        """a_i (eq. 5, + gravity), drho_i (eq. 4), de_i (eq. 7) of fluid particle i, its row in
        id order (the stored pair terms, or each pair evaluated here); the previous rates are
        kept in *_prev for the leap-frog corrector."""
        if self.kind[i] == FLUID and self.owned(i):
            acc = self._row_state(i)
            if ti.static(self.half_pairs):
                self.search.for_each_pair_term(i, ns, cutoff, self._gather_task,
                                               self._force_task, acc)
            else:
                self.search.for_each_neighbor(i, ns, cutoff, self._force_task, acc)
            self.a_prev[i] = self.a[i]
            self.a[i] = acc.a + self.gravity_now()
            if ti.static(self.continuity):
                self.drho_prev[i] = self.drho[i]
                self.drho[i] = acc.drho
            if ti.static(self.energy):
                self.de_prev[i] = self.de[i]
                self.de[i] = acc.de
        elif self.kind[i] != FLUID:
            # the *_prev scratch stays with the slot, not the particle: clear what a wall
            # particle inherits, so that a checkpoint holds no stale values
            self.a_prev[i] = ti.Vector.zero(float, self.dim)
            if ti.static(self.continuity):
                self.drho_prev[i] = 0.0
            if ti.static(self.energy):
                self.de_prev[i] = 0.0

    @ti.func
    def forces_body(self, ns, cutoff):
        """Fused pass: a_i (eq. 5, + gravity), drho_i (eq. 4), de_i (eq. 7) for every fluid i.
        With pair storage (``half_pairs``) a first pass evaluates each fluid pair once, in the
        row of its lower id, and the second gathers every row in id order (the same sums, bit
        for bit, as evaluating both sides)."""
        self.store_pairs_body(cutoff)
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            self.load_constants()
            self.force_one(i, ns, cutoff)
            self.forget_constants()

    # ------------------------------------------------------------------ time-step rule
    @ti.func
    def outside(self, x) -> bool:
        """Outside the domain on a non-periodic axis (the watchdog's domain check)."""
        out = False
        for k in ti.static(range(self.dim)):
            if ti.static(not self.cells.periodic[k]):
                lo_k = self.cells.lo[k]
                if x[k] < lo_k or x[k] > lo_k + self.cells.length[k]:
                    out = True
        return out

    @ti.func
    def chunk_start(self):
        return ti.Struct(vmax=0.0, amax=0.0, acoustic=BIG, hmin=BIG, hmax=0.0, rmin=BIG,
                         rmax=-BIG, nbad=0, nout=0, bad_id=BIG_ID)

    @ti.func
    def stats_one(self, i, acc: ti.template()):
        h = self.h_of(i)
        acc.hmax = ti.max(acc.hmax, h)
        if self.kind[i] == FLUID and self.owned(i):
            vn = self.v[i].norm()
            an = self.a[i].norm()
            cs = self.eos.sound_speed(self.rho[i], self.e_of(i))
            s = vn + an + self.rho[i] + self.x[i].sum() + cs + self.e_of(i)
            if not (s == s) or ti.abs(s) > BIG:  # NaN or Inf somewhere
                acc.nbad += 1
                acc.bad_id = ti.min(acc.bad_id, self.id[i])
            else:
                acc.vmax = ti.max(acc.vmax, vn)
                acc.amax = ti.max(acc.amax, an)
                acc.acoustic = ti.min(acc.acoustic, h / (cs + vn))
                acc.hmin = ti.min(acc.hmin, h)
                acc.rmin = ti.min(acc.rmin, self.rho[i])
                acc.rmax = ti.max(acc.rmax, self.rho[i])
                if self.outside(self.x[i]):
                    acc.nout += 1

    @ti.func
    def chunk_store(self, c, acc: ti.template()):
        self.chunk_stats[c, S_VMAX] = acc.vmax
        self.chunk_stats[c, S_AMAX] = acc.amax
        self.chunk_stats[c, S_ACOUSTIC] = acc.acoustic
        self.chunk_stats[c, S_HMIN] = acc.hmin
        self.chunk_stats[c, S_HMAX] = acc.hmax
        self.chunk_stats[c, S_BAD] = ti.cast(acc.nbad, float)
        self.chunk_stats[c, S_RHO_MIN] = acc.rmin
        self.chunk_stats[c, S_RHO_MAX] = acc.rmax
        self.chunk_stats[c, S_OUT] = ti.cast(acc.nout, float)
        self.chunk_bad_id[c] = acc.bad_id

    @ti.func
    def chunk_reduce(self):
        """Across the chunks, in a fixed order."""
        out = ti.Vector.zero(float, N_STATS)
        out[S_ACOUSTIC] = BIG
        out[S_HMIN] = BIG
        out[S_RHO_MIN] = BIG
        out[S_RHO_MAX] = -BIG
        ti.loop_config(serialize=True)
        for c in range(self.n_chunks):
            for k in ti.static((S_VMAX, S_AMAX, S_HMAX, S_RHO_MAX)):
                out[k] = ti.max(out[k], self.chunk_stats[c, k])
            for k in ti.static((S_ACOUSTIC, S_HMIN, S_RHO_MIN)):
                out[k] = ti.min(out[k], self.chunk_stats[c, k])
            for k in ti.static((S_BAD, S_OUT)):
                out[k] += self.chunk_stats[c, k]
        return out

    @ti.func
    def write_stats(self, out: ti.template(), vec):
        """The reduced vector into the host array ``out`` (:attr:`stats_out`)."""
        for k in ti.static(range(N_STATS)):
            out[k] = vec[k]

    @ti.func
    def _reduce_all(self):
        # per chunk of particles in parallel, then across the chunks
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for c in range(self.n_chunks):
            acc = self.chunk_start()
            for i in range(c * self.chunk, ti.min((c + 1) * self.chunk, self.n)):
                self.stats_one(i, acc)
            self.chunk_store(c, acc)
        return self.chunk_reduce()

    def reduce_stats(self, vec=None):
        """Maxima/minima for the time-step limits and the watchdog, reduced per chunk of particles
        and then across chunks in a fixed order on the device (no atomics: deterministic and free
        of contention; one small vector comes back, not the chunk table). Non-finite values are
        counted and the lowest such id kept; fluid particles outside the domain on a closed axis
        are counted. ``vec``: the host array (:attr:`stats_out`) a fused step already wrote. Returns
        and stores the vector ``self.stats_host`` indexed by the S_* constants."""
        if vec is None:
            self._reduce(self.stats_out)
            vec = self.stats_out
        out = np.asarray(vec).astype(np.float64)  # exact: real -> f64
        out[S_BAD_INDEX] = float(BIG_ID)
        if out[S_BAD] > 0:
            out[S_BAD_INDEX] = float(self.chunk_bad_id.to_numpy().min())
        self.stats_host = out
        return out

    def time_step_limits(self, stats) -> dict:
        """The stable steps (:func:`taisph.physics.timestep.stable_time_steps`, eqs. (41)-(43))
        from the reduced statistics: min h/(c + |v|), h_min, |a|_max."""
        return stable_time_steps(self.prm.cfl, float(stats[S_ACOUSTIC]), float(stats[S_HMIN]),
                                 float(stats[S_AMAX]), self.nu)

    @ti.kernel
    def density_summation(self, ns: ti.i32, cutoff: float):
        """One launch of :meth:`density_summation_body` (the fused step runs the bodies in one kernel)."""
        self.density_summation_body(ns, cutoff)

    @ti.kernel
    def pressure_and_walls(self, ns: ti.i32, cutoff: float):
        """One launch of :meth:`pressure_and_walls_body` (the fused step runs the bodies in one kernel)."""
        self.pressure_and_walls_body(ns, cutoff)

    @ti.kernel
    def forces(self, ns: ti.i32, cutoff: float):
        """One launch of :meth:`forces_body` (the fused step runs the bodies in one kernel)."""
        self.forces_body(ns, cutoff)
