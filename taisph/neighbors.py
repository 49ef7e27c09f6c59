"""Cell-linked neighbour search: counting sort + prefix sum, with periodic axes.

Particles are binned into a uniform grid of cells at least as wide as the cell size chosen at
start (the largest kernel support then). Each build counts particles per cell (integer atomics),
takes an exclusive prefix sum, scatters particle indices and sorts each cell's slice by particle
``id``, so the resulting ``order`` is deterministic whatever the thread count. The state is then
physically re-ordered by cell (:meth:`taisph.state.ParticleState.permute`) for memory locality,
and a cell's particles are the contiguous range ``start[c] .. start[c+1]``.

There is no per-particle neighbour list and hence no cap that could truncate: the loop visits
every particle of the ``(2 ns + 1)^d`` cells around a particle, where ``ns`` (passed at run time)
is ``ceil(max support / cell size)``, so the search stays exact when radii grow (``radvary``).
"""

import math

import numpy as np
import taichi as ti

from . import runtime
from .errors import TaisphError

SCAN_BLOCK = 1024
MAX_CELLS = 50_000_000
# Headroom over the first build, measured over dam breaks (f64, one thread,
# benchmarks/list_headroom.py): the most list entries / pairs of any
# rebuild over the first build's were 1.105 / 1.101 (2-D, dx = 0.02, to t = 2 s, through the
# impact) and 1.192 / 1.148 (3-D, dx = 0.05, to t = 1.2 s). Past them a row is searched
# through the cells and a pair evaluated in both rows (exact, slower, with a warning).
LIST_MARGIN = 1.3  # neighbour-list entries allocated per entry of the first build
PAIR_MARGIN, PAIR_EXTRA = 1.25, 1024  # pair slots: PAIR_MARGIN x the first build's pairs + PAIR_EXTRA
# On MPI ranks a slab's particles may grow by the local capacity factor (1.4) before its state,
# and the lists with it, are reallocated: there the lists keep the former margins of 1.5
RANK_LIST_MARGIN = RANK_PAIR_MARGIN = 1.5


@ti.func
def exclusive_scan(count: ti.template(), start: ti.template(), block_sum: ti.template(),
                   n: ti.template(), n_blocks: ti.template()):
    """start[k] = count[0] + ... + count[k-1] for k = 0..n (start has n + 1 entries), in blocks
    of SCAN_BLOCK: block sums in parallel, a serial scan of the sums, local scans in parallel.
    Called at a kernel's top level, so that its loops are the kernel's parallel tasks."""
    if ti.static(runtime.serial_loops()):
        ti.loop_config(serialize=True)
    for b in range(n_blocks):
        s = 0
        for k in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, n)):
            s += count[k]
        block_sum[b + 1] = s
    ti.loop_config(serialize=True)
    for b in range(1, n_blocks + 1):
        if b == 1:
            block_sum[0] = 0
        block_sum[b] += block_sum[b - 1]
    if ti.static(runtime.serial_loops()):
        ti.loop_config(serialize=True)
    for b in range(n_blocks):
        s = block_sum[b]
        for k in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, n)):
            start[k] = s
            s += count[k]
    start[n] = block_sum[n_blocks]


def grid_shape(dim, lo, hi, periodic, cell_size: float, max_cells: int = MAX_CELLS):
    """Cells per axis and their sizes for a grid of cells at least ``cell_size`` wide over
    [lo, hi] (a periodic axis holds a whole number of cells); a TaisphError when there would
    be more than ``max_cells`` (checked before any field is placed)."""
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    nc, cs = [], []
    for k in range(dim):
        length = float(hi[k] - lo[k])
        if periodic[k]:
            c = max(1, int(math.floor(length / cell_size * (1 + 1e-12))))
            nc.append(c)
            cs.append(length / c)
        else:
            c = max(1, int(math.ceil(length / cell_size)))
            nc.append(c)
            cs.append(cell_size)
    total = int(np.prod(nc))
    if total > max_cells:
        raise TaisphError(
            f"domain={lo.tolist()}..{hi.tolist()} needs {total} neighbour cells of size "
            f"{cell_size:.3g}, more than {max_cells}: give a tighter domain")
    return nc, cs


@ti.func
def sort_by_id(idx: ti.template(), pid: ti.template(), a, b):
    """Insertion sort of the particle indices idx[a:b] by pid (short runs: a cell, a row)."""
    for k in range(a + 1, b):
        item = idx[k]
        key = pid[item]
        m = k - 1
        while m >= a:
            if pid[idx[m]] > key:
                idx[m + 1] = idx[m]
                m -= 1
            else:
                break
        idx[m + 1] = item


@ti.data_oriented
class CellList:
    """Uniform-grid cell list over the box ``[lo, hi]``; non-periodic axes clamp outliers to the
    edge cells (still exact: clamping never separates two particles closer than a cell)."""

    def __init__(self, fb: ti.FieldsBuilder, x, pid, n: int, dim: int, lo, hi, periodic,
                 cell_size: float, max_cells: int = None, kind=None, void_kind: int = -1):
        self.dim, self.n = dim, n
        self.x, self.pid = x, pid
        # distributed runs: slots whose kind is void_kind go to one trailing bin after the cells,
        # which no search visits and the id sort skips (compiled in only when kind is given)
        self.kind = kind
        self.has_void = kind is not None
        self.void_kind = int(void_kind)
        lo = np.asarray(lo, np.float64)
        hi = np.asarray(hi, np.float64)
        self.periodic = tuple(bool(p) for p in periodic)
        self.length = tuple(float(v) for v in (hi - lo))
        nc, cs = grid_shape(dim, lo, hi, periodic, cell_size, max_cells or MAX_CELLS)
        total = int(np.prod(nc))
        self.nc = tuple(nc)
        self.cell = tuple(cs)
        self.lo = tuple(float(v) for v in lo)
        self.inv_cell = tuple(1.0 / c for c in cs)
        self.n_cells = total
        self.n_bins = total + (1 if self.has_void else 0)
        strides, s = [], 1
        for k in reversed(range(dim)):
            strides.insert(0, s)
            s *= nc[k]
        self.strides = tuple(strides)
        self.n_blocks = (self.n_bins + SCAN_BLOCK - 1) // SCAN_BLOCK

        self.count = ti.field(ti.i32)
        self.start = ti.field(ti.i32)
        self.cursor = ti.field(ti.i32)
        self.order = ti.field(ti.i32)
        self.cell_of = ti.field(ti.i32)
        self.block_sum = ti.field(ti.i32)
        fb.dense(ti.i, self.n_bins).place(self.count, self.cursor)
        fb.dense(ti.i, self.n_bins + 1).place(self.start)
        fb.dense(ti.i, n).place(self.order, self.cell_of)
        fb.dense(ti.i, self.n_blocks + 1).place(self.block_sum)

    # --------------------------------------------------------------- host side
    def search_range(self, max_support: float) -> int:
        """Cells to visit on each side so that every pair within ``max_support`` is seen."""
        ns = int(math.ceil(max_support / min(self.cell) - 1e-9))
        ns = max(ns, 1)
        for k in range(self.dim):
            if self.periodic[k] and 2 * ns + 1 > self.nc[k]:
                raise TaisphError(
                    f"periodic axis {k} of length {self.length[k]:.4g} is too short for the kernel "
                    f"support {max_support:.4g}: it needs at least {2 * ns + 1} cells; enlarge the "
                    "domain or lower alpha/radius")
        return ns

    # --------------------------------------------------------------- device side
    @ti.func
    def cell_coord(self, xi):
        c = ti.Vector.zero(ti.i32, self.dim)
        for k in ti.static(range(self.dim)):
            ck = ti.cast(ti.floor((xi[k] - self.lo[k]) * self.inv_cell[k]), ti.i32)
            if ti.static(self.periodic[k]):
                ck = (ck % self.nc[k] + self.nc[k]) % self.nc[k]
            else:
                ck = ti.min(ti.max(ck, 0), self.nc[k] - 1)
            c[k] = ck
        return c

    @ti.func
    def linear(self, c):
        idx = 0
        for k in ti.static(range(self.dim)):
            idx += c[k] * self.strides[k]
        return idx

    @ti.func
    def displacement(self, xi, xj):
        """x_ij = x_i - x_j, by the minimum image along periodic axes."""
        d = xi - xj
        for k in ti.static(range(self.dim)):
            if ti.static(self.periodic[k]):
                d[k] -= self.length[k] * ti.round(d[k] / self.length[k])
        return d

    @ti.kernel
    def build(self):
        """Counting sort of particles by cell: fills ``order`` (slot -> particle index)."""
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for c in range(self.n_bins):
            self.count[c] = 0
            self.cursor[c] = 0
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            c = self.linear(self.cell_coord(self.x[i]))
            if ti.static(self.has_void):
                if self.kind[i] == self.void_kind:
                    c = self.n_cells
            self.cell_of[i] = c
            ti.atomic_add(self.count[c], 1)
        exclusive_scan(self.count, self.start, self.block_sum, self.n_bins, self.n_blocks)
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            c = self.cell_of[i]
            slot = self.start[c] + ti.atomic_add(self.cursor[c], 1)
            self.order[slot] = i
        # each cell sorted by id: a deterministic order
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for c in range(self.n_cells):
            sort_by_id(self.order, self.pid, self.start[c], self.start[c + 1])

    @ti.func
    def _visit(self, i, xi, first, last, cut2, task: ti.template(), acc: ti.template()):
        for j in range(first, last):
            x_ij = self.displacement(xi, self.x[j])
            r2 = x_ij.dot(x_ij)
            if r2 < cut2:
                task(i, j, x_ij, ti.sqrt(r2), acc)

    @ti.func
    def for_each_neighbor(self, i, ns, cutoff, task: ti.template(), acc: ti.template()):
        """Call ``task(i, j, x_ij, r, acc)`` for every particle j (i itself included) with
        r = |x_ij| < cutoff. Requires the state to be ordered by the last :meth:`build`.

        The last axis varies fastest in the cell index, so the 2 ns + 1 cells along it form one
        contiguous range of particles: a 2-D search visits 3 ranges instead of 9 cells, a 3-D one
        9 instead of 27 (unless the last axis is periodic, where cells are visited one by one)."""
        xi = self.x[i]
        ci = self.cell_coord(xi)
        cut2 = cutoff * cutoff
        last = ti.static(self.dim - 1)
        if ti.static(self.periodic[last]):
            for off in ti.grouped(ti.ndrange(*([(-ns, ns + 1)] * self.dim))):
                cj = ci + off
                inside = True
                for k in ti.static(range(self.dim)):
                    if ti.static(self.periodic[k]):
                        cj[k] = (cj[k] % self.nc[k] + self.nc[k]) % self.nc[k]
                    elif cj[k] < 0 or cj[k] >= self.nc[k]:
                        inside = False
                if inside:
                    c = self.linear(cj)
                    self._visit(i, xi, self.start[c], self.start[c + 1], cut2, task, acc)
        else:
            lo_l = ti.max(ci[last] - ns, 0)
            hi_l = ti.min(ci[last] + ns, self.nc[last] - 1)
            if ti.static(self.dim == 1):
                self._visit(i, xi, self.start[lo_l], self.start[hi_l + 1], cut2, task, acc)
            else:
                for off in ti.grouped(ti.ndrange(*([(-ns, ns + 1)] * (self.dim - 1)))):
                    cj = ci
                    inside = True
                    for k in ti.static(range(self.dim - 1)):
                        cj[k] = ci[k] + off[k]
                        if ti.static(self.periodic[k]):
                            cj[k] = (cj[k] % self.nc[k] + self.nc[k]) % self.nc[k]
                        elif cj[k] < 0 or cj[k] >= self.nc[k]:
                            inside = False
                    if inside:
                        cj[last] = lo_l
                        c_first = self.linear(cj)
                        cj[last] = hi_l
                        c_last = self.linear(cj)
                        self._visit(i, xi, self.start[c_first], self.start[c_last + 1], cut2,
                                    task, acc)


@ti.data_oriented
class VerletList:
    """Verlet (1967) neighbour lists with a skin, built from a :class:`CellList`.

    Each particle's list holds every j within ``support + skin`` at the build, which stays a
    superset of its neighbours within ``support`` while ``2 * displacement + growth of the
    support < skin`` (the owner decides when to rebuild). A wall particle lists only fluid
    neighbours (the wall pass reads nothing else). Lists are sorted by particle ``id``: every
    sum over neighbours then runs in the same order whenever the list was built, whatever the
    slot order and the thread count, so a run does not depend on its rebuild schedule (restarts
    and the MPI decomposition stay bit-exact).

    Storage is compressed rows (``start``/``count`` + ``nbr``) of a capacity fixed when the
    lists are allocated (:meth:`allocate`, sized from a first count). A particle whose row does
    not fit is marked (``count = -1``) and searched through the cells instead: never truncated.

    The rebuild schedule lives here too: the owner reports each step's displacement bound
    (:meth:`moved`), asks :meth:`valid` before a pass, and after re-ordering the state by cell
    calls :meth:`build`; ``stale = True`` forces a rebuild (a state loaded or re-ordered).
    """

    def __init__(self, fb: ti.FieldsBuilder, cells: CellList, mask, n: int,
                 skin_length: float = 0.0, on_ranks: bool = False):
        self.cells, self.mask, self.n = cells, mask, n
        # entries and pair slots allocated per entry and pair of the first build
        self.list_margin = RANK_LIST_MARGIN if on_ranks else LIST_MARGIN
        self.pair_margin = RANK_PAIR_MARGIN if on_ranks else PAIR_MARGIN
        self.fb = fb  # request_pairs places its row fields here
        self.skin_length = float(skin_length)
        self.stale = True  # rebuild before the next pass
        self.spills = 0  # rows of the last build that did not fit (they use the cell search)
        self.disp = 0.0  # bound on any particle's displacement since the last build
        self.built_support = 0.0  # the support the lists were built for
        self.x, self.pid = cells.x, cells.pid
        self.n_blocks = (n + SCAN_BLOCK - 1) // SCAN_BLOCK
        self.count = ti.field(ti.i32)
        self.start = ti.field(ti.i32)
        self.block_sum = ti.field(ti.i32)
        fb.dense(ti.i, n).place(self.count)
        fb.dense(ti.i, n + 1).place(self.start)
        fb.dense(ti.i, self.n_blocks + 1).place(self.block_sum)
        self.nbr = None
        self.capacity = 0
        self._tree = None
        self.pairs = None  # the storage of a scheme that evaluates each pair once (request_pairs)
        self.rev = None
        self.own_i = None
        self.pair_slots = 0
        self.pair_spills = 0  # pairs of the last build past the slots (evaluated in both rows)
        # entries the last build counted (every row's), and fluid pairs (of the rows that fitted)
        self.counted = self.pairs_counted = 0
        # the least entries and pair slots the first build allocates (a rank's share of the
        # lists of all ranks: DistributedSimulation._lists_outgrown)
        self.least_entries = self.least_pairs = 0

    def request_pairs(self, storage, lanes: int = 0) -> None:
        """The "each pair once" format (:meth:`link`), for a scheme that evaluates each pair
        ``mask.shared`` admits once: the link ``rev`` of each entry to its pair's slot (sign:
        which row holds it), and the flat list of the pairs the rows hold (``own_i``,
        ``own_q``: row and entry of slot p; ``n_own`` of them, slots 1 .. n_own; slot 0 means
        "zero terms"), for a pass over pairs rather than rows, ``lanes`` at a time (the slots
        run on to a whole number of lanes). The values stored per slot belong to the scheme:
        ``storage.allocate(fb, slots)`` places them with the lists at the first :meth:`build`
        (:meth:`allocate`). Before the first :meth:`build`."""
        if self.nbr is not None:
            raise RuntimeError("request_pairs after the lists were allocated")
        self.pairs = storage
        self.pair_pad = max(int(lanes), 1) + 1
        self.own_count = ti.field(ti.i32)
        self.own_base = ti.field(ti.i32)
        self.own_block_sum = ti.field(ti.i32)
        self.n_own = ti.field(ti.i32)
        # its own tree: a root-level scalar next to 64-bit fields shared a word with the first
        # f64 element on Vulkan/OpenGL (every build overwrote rho and drho_prev of slot 0)
        self.pairs_seen = ti.field(ti.i32)  # fluid pairs (each once) that count_rows met
        own_fb = ti.FieldsBuilder()
        own_fb.place(self.n_own, self.pairs_seen)
        self._n_own_tree = own_fb.finalize()
        self.fb.dense(ti.i, self.n).place(self.own_count)
        self.fb.dense(ti.i, self.n + 1).place(self.own_base)
        self.fb.dense(ti.i, self.n_blocks + 1).place(self.own_block_sum)

    @property
    def has_pairs(self) -> bool:
        """Whether a scheme requested the pair format (a compile-time choice of the kernels)."""
        return self.pairs is not None

    def allocate(self, capacity: int, pairs: int = 0) -> None:
        """Place the neighbour array (its own SNode tree); before any list kernel is compiled.
        With the pair format, the links and the pair slots for ``pairs`` pairs in the same tree:
        the scheme's values per slot and the slot's row and entry. Sized by the pairs the rows
        hold, not by the lists' entries (about 2/5 of them in the dam break: each fluid pair
        once, no walls); pairs past the slots are evaluated in both rows (:meth:`link`: exact,
        the lists then count as incomplete). One tree, not two: the pair slots in a tree of
        their own cost 2.4 % more instructions a step (2-D dam break, f64, one thread: 6.138
        against 5.996 M, benchmarks/instructions.py, docs/performance.md)."""
        fb = ti.FieldsBuilder()
        self.capacity = int(max(capacity, 1))
        self.nbr = ti.field(ti.i32)
        fb.dense(ti.i, self.capacity).place(self.nbr)
        if self.pairs is not None:
            self.rev = ti.field(ti.i32)
            self.own_start = ti.field(ti.i32)  # row i's entry of i itself: the stored pairs follow
            fb.dense(ti.i, self.capacity).place(self.rev)
            fb.dense(ti.i, self.n).place(self.own_start)
            self.pair_slots = self.pairs.allocate(fb, int(max(pairs, 1)) + self.pair_pad)
            self.own_i = ti.field(ti.i32)
            self.own_q = ti.field(ti.i32)
            fb.dense(ti.i, self.pair_slots).place(self.own_i, self.own_q)
        self._tree = fb.finalize()

    def bytes_allocated(self) -> int:
        """Bytes of the lists (indices, and with the pair format the links and the pair slots
        with the scheme's values)."""
        b = 4 * self.capacity
        if self.pairs is not None:
            b += 4 * self.capacity + 4 * self.n + self.pair_slots * (8 + self.pairs.bytes_per_slot())
        return b

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None

    @ti.func
    def _count_task(self, i, j, x_ij, r, acc: ti.template()):
        if self.mask.listed(i, j):
            acc.k += 1
            if ti.static(self.has_pairs):  # a pair row i would hold (:meth:`link`)
                if self.mask.shared(i) and self.mask.shared(j) and self.pid[j] > self.pid[i]:
                    acc.p += 1

    @ti.func
    def _fill_task(self, i, j, x_ij, r, acc: ti.template()):
        if self.mask.listed(i, j):
            self.nbr[acc.k] = j
            acc.k += 1

    @ti.kernel
    def count_rows(self, ns: ti.i32, cutoff: float) -> ti.i32:
        """Row lengths for the list cutoff; returns their total (with the pair format, the
        fluid pairs in ``pairs_seen``)."""
        total = 0
        if ti.static(self.has_pairs):
            self.pairs_seen[None] = 0
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            acc = ti.Struct(k=0, p=0)
            if self.mask.row(i):
                self.cells.for_each_neighbor(i, ns, cutoff, self._count_task, acc)
            self.count[i] = acc.k
            total += acc.k
            if ti.static(self.has_pairs):
                self.pairs_seen[None] += acc.p
        return total

    @ti.kernel
    def _fill(self, ns: ti.i32, cutoff: float) -> ti.i32:
        exclusive_scan(self.count, self.start, self.block_sum, self.n, self.n_blocks)
        spilled = 0
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            a = self.start[i]
            k = self.count[i]
            if a + k <= self.capacity:
                acc = ti.Struct(k=a)
                if k > 0:
                    self.cells.for_each_neighbor(i, ns, cutoff, self._fill_task, acc)
                sort_by_id(self.nbr, self.pid, a, a + k)  # the canonical order of the sums
            else:
                self.count[i] = -1
                spilled += 1
        return spilled

    def link(self) -> None:
        """Links each entry of a fluid row to the pair's slot (``rev``), for a pass that stores
        the terms of a fluid pair once, for the row of the particle with the lower id:
        ``rev[q] = p > 0`` where row i holds the pair itself (j's id above i's; slot p, listed
        in ``own_i``/``own_q``), ``0`` for j = i (slot 0: zero terms), ``-(p + 2)`` where row j
        holds it in slot p (j's id below i's: the terms are read back with their antisymmetric
        parts negated), ``-1`` where row i evaluates the pair when it sums (j a wall: the
        storing pass then reads no wall, so it may run beside the wall pass; or j's row did
        not fit; or no pair slot was left, :meth:`allocate`). Row j holds i: both are fluid and
        the cutoff is one for all."""
        total = int(self._link_rows())
        self.pairs_counted = total
        last = self.pair_slots - self.pair_pad  # the lane pass writes up to lanes slots past
        self.pair_spills = max(0, total - last)
        self._link_slots(last)

    @ti.kernel
    def _link_rows(self) -> ti.i32:
        """:meth:`link`'s codes of each entry, and the pairs each row holds; returns their total."""
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            k = self.count[i]
            if k > 0 and self.mask.shared(i):
                a = self.start[i]
                pid_i = self.pid[i]
                self.own_start[i] = a  # (the whole row, were i itself not listed)
                for q in range(a, a + k):
                    j = self.nbr[q]
                    if j == i:
                        self.own_start[i] = q
                    code = q
                    if not self.mask.shared(j):
                        code = -1
                    elif self.pid[j] < pid_i:
                        code = -1
                        kj = self.count[j]
                        if kj >= 0:
                            lo = self.start[j]
                            hi = lo + kj
                            while lo < hi:  # row j is sorted by id: bisect for i
                                mid = (lo + hi) // 2
                                if self.pid[self.nbr[mid]] < pid_i:
                                    lo = mid + 1
                                else:
                                    hi = mid
                            code = -(lo + 2)
                    self.rev[q] = code
            self.own_count[i] = 0
            if k > 0 and self.mask.shared(i):
                c = 0
                for q in range(self.start[i], self.start[i] + k):
                    if self.rev[q] == q and self.nbr[q] != i:
                        c += 1
                self.own_count[i] = c
        # the slots: the pairs row by row from slot 1
        exclusive_scan(self.own_count, self.own_base, self.own_block_sum, self.n, self.n_blocks)
        return self.own_base[self.n]

    @ti.kernel
    def _link_slots(self, last: ti.i32):
        """:meth:`link`'s slots 1 .. ``last`` for the pairs, each entry's code now naming its
        slot; a pair past ``last`` gets none (-1 in both rows: each evaluates it)."""
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            k = self.count[i]
            if k > 0 and self.mask.shared(i):
                p = 1 + self.own_base[i]
                for q in range(self.start[i], self.start[i] + k):
                    if self.rev[q] == q:
                        if self.nbr[q] == i:
                            self.rev[q] = 0  # slot 0: zero terms
                        else:
                            if p <= last:
                                self.own_i[p] = i
                                self.own_q[p] = q
                                self.rev[q] = p
                            else:
                                self.rev[q] = -1
                            p += 1
        if ti.static(runtime.serial_loops()):
            ti.loop_config(serialize=True)
        for i in range(self.n):
            k = self.count[i]
            if k > 0 and self.mask.shared(i):
                for q in range(self.start[i], self.start[i] + k):
                    code = self.rev[q]
                    if code < -1:  # the partner's entry -> the slot it now names (or -1)
                        p = self.rev[-code - 2]
                        self.rev[q] = -(p + 2) if p > 0 else -1
        self.n_own[None] = ti.min(self.own_base[self.n], last)

    def build(self, support: float) -> int:
        """Rebuild every row for ``support`` + the skin over the cells as last built (the state
        ordered by them); returns the number of particles that did not fit (they use the cell
        search). The first build allocates ``list_margin`` times the entries it counts (room for
        compression; ``LIST_MARGIN``, on ranks ``RANK_LIST_MARGIN``), and at least
        ``least_entries``; with the pair format ``pair_margin`` times the fluid pairs it counts
        (``PAIR_MARGIN``, ``RANK_PAIR_MARGIN``) and ``PAIR_EXTRA``, at least ``least_pairs``."""
        cutoff = support + self.skin_length
        ns = self.cells.search_range(cutoff)
        total = int(self.count_rows(ns, cutoff))
        self.counted = total
        if self.nbr is None:
            pairs = int(self.pairs_seen[None]) if self.has_pairs else 0
            self.allocate(max(int(self.list_margin * total), self.least_entries) + 1024,
                          max(int(self.pair_margin * pairs), self.least_pairs) + PAIR_EXTRA)
        spills = int(self._fill(ns, cutoff))
        if self.pairs is not None:
            self.link()
        self.built_support, self.disp, self.stale = float(support), 0.0, False
        self.spills = spills
        return spills

    def moved(self, displacement: float) -> None:
        """Add a bound on how far any particle moved since the last report."""
        self.disp += displacement

    def valid(self, support: float) -> bool:
        """Lists built for support s_b + skin hold every pair within the current support s while
        2 x displacement + (s - s_b) < skin (Verlet 1967); 0.1 % spare for f32 round-off."""
        return (not self.stale and
                2.0 * self.disp + (support - self.built_support) < 0.999 * self.skin_length)

    def complete(self, support: float) -> bool:
        """:meth:`valid`, and every row fitted: each pair within the support is listed (a row
        that did not fit is searched through the cells instead), and with the pair format each
        pair has its slot."""
        return self.valid(support) and self.spills == 0 and self.pair_spills == 0

    def search_range(self, support: float) -> int:
        """Cells each side for a particle whose row did not fit (the cells are as old as the
        lists: the particles may have moved ``disp`` since)."""
        return self.cells.search_range(support + self.disp)

    @ti.func
    def _evaluate(self, i, xi, j, cut2, task: ti.template(), acc: ti.template()):
        x_ij = self.cells.displacement(xi, self.x[j])
        r2 = x_ij.dot(x_ij)
        if r2 < cut2:
            task(i, j, x_ij, ti.sqrt(r2), acc)

    @ti.func
    def for_each_neighbor(self, i, ns, cutoff, task: ti.template(), acc: ti.template()):
        """As :meth:`CellList.for_each_neighbor` (every listed j with r < cutoff, i included),
        in id order; ``ns`` serves the cell search of particles whose row did not fit."""
        k = self.count[i]
        if k >= 0:
            xi = self.x[i]
            cut2 = cutoff * cutoff
            a = self.start[i]
            for q in range(a, a + k):
                self._evaluate(i, xi, self.nbr[q], cut2, task, acc)
        else:
            self.cells.for_each_neighbor(i, ns, cutoff, task, acc)

    @ti.func
    def for_each_own_pair(self, i, cutoff, task: ti.template(), clear: ti.template(),
                          acc: ti.template()):
        """Call ``task(i, j, x_ij, r, p, acc)`` for each entry of row i that holds its own pair
        (slot ``p = rev[q] > 0``) with r < cutoff, and ``clear(p)`` for those beyond it."""
        k = self.count[i]
        if k >= 0:
            xi = self.x[i]
            cut2 = cutoff * cutoff
            # the row is in id order: lower ids, i itself, higher ids (walls anywhere, rev -1)
            for q in range(self.own_start[i], self.start[i] + k):
                p = self.rev[q]
                if p > 0:
                    j = self.nbr[q]
                    x_ij = self.cells.displacement(xi, self.x[j])
                    r2 = x_ij.dot(x_ij)
                    if r2 < cut2:
                        task(i, j, x_ij, ti.sqrt(r2), p, acc)
                    else:
                        clear(p)

    @ti.func
    def for_each_pair_term(self, i, ns, cutoff, gather: ti.template(), evaluate: ti.template(),
                           acc: ti.template()):
        """Row i in id order after the pairs' slots were filled (:meth:`for_each_own_pair`):
        ``gather(i, j, p, sign, acc)`` for each entry with its slot p (sign -1 where j's row
        holds the pair; slot 0 for j = i),
        ``evaluate(i, j, x_ij, r, acc)`` (r < cutoff) where no row holds it or row i did not
        fit (cell search with ``ns``)."""
        k = self.count[i]
        if k >= 0:
            xi = self.x[i]
            cut2 = cutoff * cutoff
            a = self.start[i]
            for q in range(a, a + k):
                j = self.nbr[q]
                code = self.rev[q]
                if code >= 0:
                    gather(i, j, code, 1.0, acc)
                elif code < -1:
                    gather(i, j, -code - 2, -1.0, acc)
                else:
                    self._evaluate(i, xi, j, cut2, evaluate, acc)
        else:
            self.cells.for_each_neighbor(i, ns, cutoff, evaluate, acc)


def brute_force_pairs(x: np.ndarray, cutoff_ij, periodic_lengths=None) -> set:
    """All pairs (i, j), i != j, with |x_i - x_j| < cutoff_ij[i, j] (minimum image where periodic).

    ``cutoff_ij`` is a scalar or an (n, n) array; ``periodic_lengths`` one length (or None) per axis.
    """
    d = x[:, None, :] - x[None, :, :]
    if periodic_lengths is not None:
        for k, length in enumerate(periodic_lengths):
            if length:
                d[..., k] -= length * np.round(d[..., k] / length)
    r = np.sqrt(np.sum(d * d, axis=-1))
    mask = r < cutoff_ij
    np.fill_diagonal(mask, False)
    ii, jj = np.nonzero(mask)
    return set(zip(ii.tolist(), jj.tolist()))
