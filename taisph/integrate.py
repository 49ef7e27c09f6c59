"""Leap-frog time integration, eqs. (9)-(10), in its velocity-Verlet (kick-drift-kick) form.

With a^n, drho^n, de^n the rates at t_n:

    predict:  x^{n+1} = x^n + dt v^n + dt^2/2 a^n          (eq. 10 with v^{n+1/2} = v^n + dt/2 a^n)
              v*      = v^n + dt a^n,  rho* = rho^n + dt drho^n,  e* = e^n + dt de^n
    evaluate: a^{n+1}, drho^{n+1}, de^{n+1} at (x^{n+1}, v*, rho*, e*)
    correct:  v^{n+1} = v* + dt/2 (a^{n+1} - a^n)         (= v^n + dt/2 (a^n + a^{n+1}), eq. 9)
              rho^{n+1}, e^{n+1} likewise

The predicted v*, rho*, e* (the "vest" of LAMMPS' fix sph) make the velocity- and
density-dependent terms (viscosity, continuity density, energy) second-order accurate too; for
position-only forces the scheme is exactly the symplectic kick-drift-kick leap-frog.
With ``radvary`` the radius follows the density by eq. (8): rad = (m / (c_d rho))^(1/d).
Only fluid particles move; walls are fixed. In a distributed run only owned particles are
integrated (ghosts are refreshed from their owners).
"""

import taichi as ti

from . import runtime
from .fpow import real_pow
from .scene import FLUID


@ti.data_oriented
class LeapFrog:
    def __init__(self, solver):
        s = solver
        self.s = s
        self.n, self.dim = s.n, s.dim
        self.x, self.v, self.a, self.a_prev = s.x, s.v, s.a, s.a_prev
        self.rho, self.kind = s.rho, s.kind
        self.drho, self.drho_prev = s.drho, s.drho_prev
        self.e, self.de, self.de_prev = s.e, s.de, s.de_prev
        self.rad = s.rad
        self.continuity, self.energy, self.radvary = s.continuity, s.energy, s.radvary
        self.cells = s.cells
        self.periodic = s.cells.periodic
        self.lo = s.cells.lo
        self.length = s.cells.length
        self.inv_d = 1.0 / s.dim
        self.volume_coefficient = s.volume_coefficient

    @ti.func
    def predict_one(self, i, dt):
        if self.kind[i] == FLUID and self.s.owned(i):
            a = self.a[i]
            x = self.x[i] + dt * self.v[i] + 0.5 * dt * dt * a
            for k in ti.static(range(self.dim)):
                if ti.static(self.periodic[k]):
                    x[k] = self.lo[k] + (x[k] - self.lo[k]) - self.length[k] * ti.floor(
                        (x[k] - self.lo[k]) / self.length[k])
            self.x[i] = x
            self.v[i] += dt * a
            if ti.static(self.continuity):
                self.rho[i] += dt * self.drho[i]
            if ti.static(self.energy):
                self.e[i] += dt * self.de[i]

    @ti.func
    def correct_one(self, i, dt):
        if self.kind[i] == FLUID and self.s.owned(i):
            self.v[i] += 0.5 * dt * (self.a[i] - self.a_prev[i])
            if ti.static(self.continuity):
                self.rho[i] += 0.5 * dt * (self.drho[i] - self.drho_prev[i])
            if ti.static(self.energy):
                self.e[i] += 0.5 * dt * (self.de[i] - self.de_prev[i])
            if ti.static(self.radvary):
                # eq. (8) solved for the radius (mass given): h follows (m / rho)^(1/d)
                self.rad[i] = real_pow(self.s.m_of(i) / (self.volume_coefficient * self.rho[i]),
                                       self.inv_d)

    @ti.func
    def predict_body(self, dt):
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            self.predict_one(i, dt)

    @ti.func
    def correct_body(self, dt):
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            self.correct_one(i, dt)

    @ti.kernel
    def predict(self, dt: float):
        """One launch of :meth:`predict_body` (the fused step runs the bodies in one kernel)."""
        self.predict_body(dt)

    @ti.kernel
    def correct(self, dt: float):
        """One launch of :meth:`correct_body` (the fused step runs the bodies in one kernel)."""
        self.correct_body(dt)


class Stage:
    """One stage of a step that runs over the particles (or the pair slots): ``body(i, env)``
    for each i; ``reads`` what it reads of *other* particles (neighbours), ``writes`` what it
    writes of particle i, both as "kind.field" names ("fluid.x", "wall.p", "pairs", ...).
    ``loop``: "particles", "slots" (the pair slots, a body of its own) or "chunks" (particles
    in chunks, with the statistics' accumulator)."""

    def __init__(self, name, body, reads=(), writes=(), loop="particles"):
        self.name, self.body, self.loop = name, body, loop
        self.reads, self.writes = frozenset(reads), frozenset(writes)
        body._is_taichi_function = False  # (called as it is from the generated kernel)

    def joins(self, group) -> bool:
        """Whether this stage may share a loop with the stages of ``group``: none reads of
        another particle what another writes (a loop visits the particles in any order)."""
        if self.loop == "slots" or any(t.loop == "slots" for t in group):
            return False
        return all(not (self.reads & t.writes) and not (t.reads & self.writes) for t in group)


def fused_stages(solver, integ, predict=True):
    """The stages of a step whose neighbour lists stay valid, in order, with what each reads
    of its neighbours and writes of its particle (docs/equations.md: eqs. (38), (3), (6),
    (33)-(35), (79), (81), (5), (4), (7), (39) and the statistics of eqs. (41)-(43))."""
    s = solver
    own = ("x", "v", "rho", "e", "p", "pr2", "vol", "rad", "kgc", "psi")
    fluid = {f"fluid.{k}" for k in own}
    wall = {f"wall.{k}" for k in ("p", "rho", "pr2", "vol", "vw", "psi")}
    out = []
    if predict:
        out.append(Stage("predict", lambda i, env: integ.predict_one(i, env.dt),
                         writes={"fluid.x", "fluid.v", "fluid.rho", "fluid.e"}))
    if s.summation:
        out.append(Stage("density", lambda i, env: s.density_summation_one(i, env.ns, env.cutoff),
                         reads={"fluid.x", "wall.x", "fluid.rad", "wall.rad"},
                         writes={"fluid.rho"}))
    out.append(Stage("eos", lambda i, env: s.eos_one(i),
                     writes={"fluid.p", "fluid.pr2", "fluid.vol"}))
    if s.has_walls:
        out.append(Stage("walls", lambda i, env: s.wall_one(i, env.ns, env.cutoff),
                         reads={"fluid.x", "fluid.p", "fluid.rho", "fluid.v", "fluid.rad",
                                "fluid.a"},
                         writes=wall))
    if s.gradient_correction:
        # L_i of eqs. (77), (79): the walls' V_j = m_j / rho_j, so after the walls
        out.append(Stage("correction", lambda i, env: s.correction_one(i, env.ns, env.cutoff),
                         reads={"fluid.x", "wall.x", "fluid.rho", "wall.rho", "fluid.rad",
                                "wall.rad"},
                         writes={"fluid.kgc"}))
    if s.kernel_sum_correction:
        # psi_i of eq. (81): from 0, the sweeps; each reads its neighbours' psi of the one before
        out.append(Stage("psi", lambda i, env: s.kernel_sum_zero_one(i),
                         writes={"fluid.psi", "wall.psi"}))
        for _ in range(s.kernel_sum_correction):
            out.append(Stage("psi sweep", lambda i, env: s.kernel_sum_sweep_one(i, env.ns, env.cutoff),
                             reads={"fluid.x", "wall.x", "fluid.rho", "wall.rho", "fluid.rad",
                                    "wall.rad", "fluid.psi", "wall.psi"},
                             writes={"fluid.psi_next"}))
            # (its own loop: the sweep before reads the psi it overwrites)
            out.append(Stage("psi copy", lambda i, env: s.kernel_sum_copy_one(i),
                             writes={"fluid.psi"}))
    if s.half_pairs:
        if s.lanes > 0:
            out.append(Stage("pairs", lambda blk, env: s._store_lanes(blk, env.cutoff),
                             reads=fluid, writes={"pairs"}, loop="slots"))
        else:
            out.append(Stage("pairs", lambda i, env: s.store_one(i, env.cutoff),
                             reads=fluid, writes={"pairs"}))
    # a row reads the stored pairs (and m_j, V_j) or, without them, its neighbours' state
    force_reads = ({"pairs", "fluid.vol", "wall.vol"} if s.half_pairs else fluid | wall)
    out.append(Stage("forces", lambda i, env: s.force_one(i, env.ns, env.cutoff),
                     reads=force_reads, writes={"fluid.a", "fluid.drho", "fluid.de"}))
    out.append(Stage("correct", lambda i, env: integ.correct_one(i, env.dt),
                     writes={"fluid.v", "fluid.rho", "fluid.e", "fluid.rad"}))
    out.append(Stage("statistics", lambda i, env: s.stats_one(i, env.acc), loop="chunks"))
    return out


def group_stages(stages) -> list:
    """Adjacent stages that may share a loop (:meth:`Stage.joins`), as lists: each list is one
    pass over the particles. A "chunks" stage turns its group into a chunked loop."""
    groups = []
    for st in stages:
        if groups and st.joins(groups[-1]):
            groups[-1].append(st)
        else:
            groups.append([st])
    return groups


def make_fused_step(solver, integ, real, predict=True, prologue=None):
    """One kernel for a whole step whose neighbour lists stay valid, generated from the stages
    of :func:`fused_stages`: adjacent stages that read nothing the others write of a neighbour
    share one loop (:func:`group_stages`: 3 loops with stored pair terms, 4 without, one
    more with the gradient correction's stage and two more a sweep of eq. (81), instead of 8
    kernels), the same arithmetic in
    the same order as the separate kernels (bit-identical, tests/test_neighbors.py), without
    a launch and a return to Python between them. ``predict=False``: the step after the predictor, for MPI ranks that exchange ghosts
    in between. Returns ``fused_step(dt, ns, cutoff, out)``, which writes the statistics into
    the host array ``out`` (``solver.stats_out``). ``prologue(rows, buf)``: a ``ti.func`` run
    first, whose two host arrays the kernel takes after ``out`` (the MPI ranks unpack their
    ghosts with it: one launch less a step). (Here, not in simulation.py: kernel annotations
    must not be postponed strings.)"""
    groups = group_stages(fused_stages(solver, integ, predict))
    kinds = [next((st.loop for st in g if st.loop != "particles"), "particles") for g in groups]
    n = solver.n

    @ti.func
    def body(dt, ns, cutoff, out: ti.template()):
        for g in ti.static(range(len(groups))):
            if ti.static(runtime.serial_loops()):
                ti.loop_config(serialize=True)
            # each body reads the runtime constants once (not once a pair: physics/constants.py)
            if ti.static(kinds[g] == "slots"):
                for blk in range(solver.lane_blocks()):
                    solver.load_constants()
                    groups[g][0].body(blk, _Env(dt, ns, cutoff, None))
                    solver.forget_constants()
            elif ti.static(kinds[g] == "chunks"):
                for c in range(solver.n_chunks):
                    solver.load_constants()
                    acc = solver.chunk_start()
                    for i in range(c * solver.chunk, ti.min((c + 1) * solver.chunk, n)):
                        for st in ti.static(groups[g]):
                            st.body(i, _Env(dt, ns, cutoff, acc))
                    solver.chunk_store(c, acc)
                    solver.forget_constants()
            else:
                for i in range(n):
                    solver.load_constants()
                    for st in ti.static(groups[g]):
                        st.body(i, _Env(dt, ns, cutoff, None))
                    solver.forget_constants()
        solver.write_stats(out, solver.chunk_reduce())

    if prologue is None:
        @ti.kernel
        def fused_step(dt: float, ns: ti.i32, cutoff: float, out: solver.stats_array):
            body(dt, ns, cutoff, out)
    else:
        rows_array = ti.types.ndarray(dtype=ti.i32, ndim=1)
        buf_array = ti.types.ndarray(dtype=real, ndim=2)

        @ti.kernel
        def fused_step(dt: float, ns: ti.i32, cutoff: float, out: solver.stats_array,
                       rows: rows_array, buf: buf_array):
            prologue(rows, buf)
            body(dt, ns, cutoff, out)

    fused_step.groups = [[st.name for st in g] for g in groups]
    return fused_step


class _Env:
    """The kernel's arguments handed to a stage's body (built at compile time)."""

    _is_taichi_function = False
    _data_oriented = True

    def __init__(self, dt, ns, cutoff, acc):
        self.dt, self.ns, self.cutoff, self.acc = dt, ns, cutoff, acc
