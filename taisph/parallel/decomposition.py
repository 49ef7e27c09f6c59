"""Slab decomposition along one axis, with cuts that move to balance the particle count.

Rank r owns the particles with ``cuts[r] <= x[axis] < cuts[r + 1]`` (non-periodic axes: the first
and last slabs also own whatever lies beyond the domain). Its ghosts are the particles of the
neighbouring slabs within ``ghost_width`` of its own slab (the periodic distance along a periodic
axis, so periodic axes go through the same machinery). Every slab is kept at least
``ghost_width`` wide, so ghosts only ever come from the two adjacent ranks.

Pure numpy: no MPI here (the histogram reduction is passed in), so it is tested in one process.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import TaisphError


# Scene options the MPI ranks refuse, in one place (DistributedSimulation's refusal,
# rank_limit, taisph run's --procs choice and help): (field, the value ranks take, what it is,
# why the ranks cannot, the command's remedy)
ONE_PROCESS_OPTIONS = (
    ("gradient_correction", False, "the kernel-gradient correction (eqs. (77)-(79))",
     "the ghosts would need their owners' L_j, which no exchange forwards",
     "--set gradient_correction=false"),
    ("kernel_sum_correction", 0, "the zeroth-order correction (eq. (81))",
     "each sweep would need the ghosts' psi_j of the sweep before",
     "--set kernel_sum_correction=0"),
)


def one_process_options(scene) -> list[tuple]:
    """The entries of :data:`ONE_PROCESS_OPTIONS` that ``scene`` turns on (an empty list: it may
    run on MPI ranks). Reads the fields with getattr: any object with them will do."""
    return [o for o in ONE_PROCESS_OPTIONS if getattr(scene, o[0], None)]

N_BINS = 4096  # resolution of the balancing histogram along the axis


def choose_axis(x: np.ndarray) -> int:
    """The longest axis of the particles' bounding box (ties: the first)."""
    ext = x.max(axis=0) - x.min(axis=0)
    return int(np.argmax(ext))


def _cut_limits(length: float, cell: float, ghost_width: float) -> tuple[int, int]:
    """The neighbour cells along the axis, and the slabs that can each hold the ghost layer."""
    n_cells = max(1, int(math.floor(length / cell * (1 + 1e-12))))
    return n_cells, int(math.floor(length / ghost_width * (1 + 1e-12)))


def most_ranks(length: float, cell: float, ghost_width: float, n_particles: int) -> int:
    """The most ranks :func:`check_ranks` accepts (at least 1)."""
    n_cells, max_ranks = _cut_limits(length, cell, ghost_width)
    return max(1, min(n_cells, int(n_particles), max_ranks))


def check_ranks(size: int, axis: int, length: float, cell: float, ghost_width: float,
                n_particles: int) -> None:
    """Refuse rank counts the domain cannot take, before any kernel runs."""
    n_cells, max_ranks = _cut_limits(length, cell, ghost_width)
    if size > n_cells or size > n_particles:
        raise TaisphError(
            f"{size} MPI ranks are more than the domain can be cut into: slabs are cut along axis "
            f"{axis} (the longest), {length:.4g} long, which holds {n_cells} neighbour cells of the "
            f"kernel support {cell:.4g} ({n_particles} particles); run on at most "
            f"{min(n_cells, n_particles)} ranks")
    if size > max_ranks:
        raise TaisphError(
            f"{size} MPI ranks cannot each hold the ghost layer: slabs along axis {axis} would be "
            f"{length / size:.4g} wide, less than the ghost layer {ghost_width:.4g} (the passes that "
            "read neighbours' results times the kernel support 2 h_max, plus the skin); run on at "
            f"most {max_ranks} ranks, or give the domain more length along axis {axis}")


@dataclass
class Slabs:
    axis: int
    lo: float
    length: float
    periodic: bool
    size: int
    ghost_width: float
    cuts: np.ndarray  # size + 1 values, cuts[0] = lo, cuts[-1] = lo + length

    @classmethod
    def even(cls, axis, lo, length, periodic, size, ghost_width):
        cuts = lo + length * np.arange(size + 1) / size
        return cls(axis, float(lo), float(length), bool(periodic), int(size), float(ghost_width),
                   cuts)

    # ------------------------------------------------------------------ balance
    def histogram(self, xa: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """Counts (or summed ``weights``) of positions ``xa`` along the axis in N_BINS bins."""
        b = np.floor((xa - self.lo) / self.length * N_BINS).astype(np.int64)
        if self.periodic:
            b %= N_BINS
        else:
            b = np.clip(b, 0, N_BINS - 1)
        return np.bincount(b, weights=weights, minlength=N_BINS).astype(np.float64)

    def balance(self, hist: np.ndarray) -> np.ndarray:
        """New cuts from the global histogram: equal counts per slab, each slab at least
        ``ghost_width`` wide (cuts on bin edges). Sets and returns ``self.cuts``."""
        p, n = self.size, N_BINS
        edges = self.lo + self.length * np.arange(n + 1) / n
        if p == 1:
            self.cuts = np.array([edges[0], edges[-1]])
            return self.cuts
        cum = np.concatenate([[0.0], np.cumsum(hist)])
        total = cum[-1]
        min_bins = int(math.ceil(self.ghost_width / self.length * n - 1e-9))
        k = np.zeros(p + 1, np.int64)
        k[p] = n
        for r in range(1, p):
            k[r] = int(np.searchsorted(cum, total * r / p, side="left"))
        for r in range(1, p):  # push right so that every slab keeps min_bins
            k[r] = max(k[r], k[r - 1] + min_bins)
        for r in range(p - 1, 0, -1):  # then left, from the far end
            k[r] = min(k[r], k[r + 1] - min_bins)
        if np.any(np.diff(k) < min_bins):
            raise TaisphError(f"{p} ranks cannot each hold the ghost layer {self.ghost_width:.4g}")
        self.cuts = edges[k]
        return self.cuts

    # ------------------------------------------------------------------ ownership and ghosts
    def owner(self, xa: np.ndarray) -> np.ndarray:
        """The owning rank of each position along the axis."""
        if self.periodic:
            xa = self.lo + np.mod(xa - self.lo, self.length)
        r = np.searchsorted(self.cuts, xa, side="right") - 1
        return np.clip(r, 0, self.size - 1)

    def neighbours(self, rank: int) -> list[int]:
        """The ranks adjacent to ``rank`` (both ends wrap on a periodic axis), each once."""
        out = []
        for d in (rank - 1, rank + 1):
            if self.periodic:
                d %= self.size
            if 0 <= d < self.size and d != rank and d not in out:
                out.append(d)
        return out

    def distance_to_slab(self, xa: np.ndarray, rank: int) -> np.ndarray:
        a, b = self.cuts[rank], self.cuts[rank + 1]
        if not self.periodic:
            return np.maximum(np.maximum(a - xa, xa - b), 0.0)
        best = np.full(len(xa), np.inf)
        for shift in (-self.length, 0.0, self.length):
            y = xa + shift
            best = np.minimum(best, np.maximum(np.maximum(a - y, y - b), 0.0))
        return best

    def ghost_mask(self, xa: np.ndarray, dest: int) -> np.ndarray:
        """Which of these (owned) positions rank ``dest`` needs as ghosts."""
        return self.distance_to_slab(xa, dest) < self.ghost_width
