"""SPH smoothing kernels W(r, h) and their gradients, for 1-D, 2-D and 3-D
(docs/equations.md, eqs. (2), (11)-(14)).

Each kernel's shape is written once, as its pieces: plain functions of q = r / h, each with the
q below which it holds. The Taichi form (``w``, ``grad_w``, ``ti.func`` s of a kernel object
built for one dimension, a compile-time choice of the solver) and the public numpy form
(:func:`w`, :func:`grad_w`, for the pre-flight check and for users' plots) are made from the
same pieces: one pair evaluates the piece that holds its q (a branch); a vector of pairs (SIMD
lanes) evaluates every piece and selects, with the same operations on the piece kept (the same
bits as one pair), and so does numpy on arrays (equal to rounding: it forms q and 1/h^d in its
own order). Both kernels have compact support ``2 h``.
"""

import math

import numpy as np
import taichi as ti
from taichi.lang.expr import Expr

from .errors import bad
from .physics.numpy_form import numpy_form

SUPPORT = 2.0  # every kernel here: W = 0 for r >= 2 h


def smoothing_length(alpha, rad):
    """h = alpha rad, eq. (1) (numpy or Python numbers; the solver's Taichi form is
    ``WCSPH.h_of``, the same product)."""
    return alpha * rad


def max_support(alpha, rad) -> float:
    """The largest kernel support 2 h_max = 2 alpha max(rad) of a set of radii (eq. (1))."""
    return SUPPORT * float(smoothing_length(alpha, np.max(rad)))


@ti.func
def _ipow(x, k: ti.template()):
    """x ** k for a compile-time integer k >= 1, as k - 1 multiplications (IEEE arithmetic is
    kept: taisph compiles without fast-math, so divisions and powers are written out; Vulkan
    compiles no f64 pow)."""
    out = x
    for _ in ti.static(range(k - 1)):
        out = out * x
    return out


# ---------------------------------------------------------------------- the shapes, written once
# w_shape(q) = W h^d / sigma_d;  g_shape(q) = (dW/dr / r) h^(d+2) / sigma_d (the gradient is
# g_shape sigma_d / h^(d+2) x_ij: no division by r in the inner branch). A shape is its pieces:
# ((q_1, f_1), (q_2, f_2), ...), f_k on q_(k-1) <= q < q_k, zero beyond the last.

def _cubic_w_inner(q):
    """Cubic B-spline, eq. (2), q < 1: 1 - 3/2 q^2 + 3/4 q^3."""
    return 1.0 - 1.5 * q * q + 0.75 * q * q * q


def _cubic_w_outer(q):
    """Cubic B-spline, eq. (2), 1 <= q < 2: 1/4 (2 - q)^3."""
    t = 2.0 - q
    return 0.25 * t * t * t


def _cubic_g_inner(q):
    """(dW/dq) / q of eq. (2), eq. (12), q < 1: -3 + 9/4 q."""
    return -3.0 + 2.25 * q


def _cubic_g_outer(q):
    """(dW/dq) / q of eq. (2), eq. (12), 1 <= q < 2: -3/4 (2 - q)^2 / q."""
    t = 2.0 - q
    return -0.75 * t * t / q


def _wendland_w_1d(q):
    """Wendland C2, eq. (13), 1-D: (1 - q/2)^3 (3/2 q + 1)."""
    t = 1.0 - 0.5 * q
    return t * t * t * (1.5 * q + 1.0)


def _wendland_w(q):
    """Wendland C2, eq. (13), 2-D and 3-D: (1 - q/2)^4 (2 q + 1)."""
    t = 1.0 - 0.5 * q
    return t * t * t * t * (2.0 * q + 1.0)


def _wendland_g_1d(q):
    """(dW/dq) / q of eq. (13), eq. (14), 1-D: -3 (1 - q/2)^2."""
    t = 1.0 - 0.5 * q
    return -3.0 * t * t


def _wendland_g(q):
    """(dW/dq) / q of eq. (13), eq. (14), 2-D and 3-D: -5 (1 - q/2)^3."""
    t = 1.0 - 0.5 * q
    return -5.0 * t * t * t


def _pieces_selected(q, pieces: ti.template()):
    """A shape at q by selects (every piece computed, the one that holds q kept: the form of a
    lane of pairs, packed into SIMD instructions, and of numpy arrays)."""
    out = 0.0 * q
    for b, f in ti.static(pieces[::-1]):
        out = ti.select(q < b, f(q), out)
    return out


@ti.func
def _pieces_branched(q, pieces: ti.template()):
    """A shape at one q by branches (only the piece that holds q computed: one pair at a time,
    where a select would also compute the outer piece's division). The same operations as
    :func:`_pieces_selected` on the piece taken: the same bits."""
    ti.static_assert(len(pieces) in (1, 2), "a kernel shape of one or two pieces")
    out = 0.0 * q
    if q < pieces[0][0]:
        out = pieces[0][1](q)
    else:
        if ti.static(len(pieces) == 2):
            if q < pieces[1][0]:
                out = pieces[1][1](q)
    return out


def _is_lanes(x) -> bool:
    """Whether a value inside a kernel is a lane vector (several pairs) rather than one scalar."""
    return isinstance(x, ti.Matrix) or (isinstance(x, Expr) and x.is_tensor())


_PIECES = (_cubic_w_inner, _cubic_w_outer, _cubic_g_inner, _cubic_g_outer, _wendland_w_1d,
           _wendland_w, _wendland_g_1d, _wendland_g)
_TAICHI = {f: ti.func(f) for f in _PIECES + (_pieces_selected,)}
# the pieces re-bound for numpy (ti.static the identity, ti.select numpy.where)
_NUMPY = {f: numpy_form(f) for f in _PIECES + (_pieces_selected,)}


def _shape(q, pieces):
    """A shape at q (a scalar or lanes) inside a kernel: branches for one q, selects for lanes."""
    if _is_lanes(q):
        return _TAICHI[_pieces_selected](q, pieces)
    return _pieces_branched(q, pieces)


_shape._is_taichi_function = False


@ti.data_oriented
class Kernel:
    """A smoothing kernel for one dimension, made from its two shapes' pieces: ``w(r, h)``,
    ``grad_w(x_ij, r, h)`` (Taichi vectors) and ``grad_w_parts(xs, r, h)`` (components as a
    list: one pair or a lane of pairs) in Taichi; :meth:`w_numpy`, :meth:`grad_w_numpy` in numpy."""

    name = ""
    support = SUPPORT  # in units of h
    sigmas = {}
    guard_origin = False  # the gradient zeroed at r <= 1e-12 h (a shape that divides by q)

    @staticmethod
    def shapes(dim: int) -> tuple:
        """(w_shape, g_shape) for ``dim``, each as its pieces ((q_k, f_k), ...)."""
        raise NotImplementedError

    def __init__(self, dim: int):
        if dim not in (1, 2, 3):
            raise bad("dim", dim, "1, 2 or 3")
        self.dim = dim
        self.sigma = self.sigmas[dim]
        # each shape's pieces in their Taichi and their numpy form
        (self._w_shape, self._g_shape), (self._w_numpy, self._g_numpy) = (
            [tuple((b, form[f]) for b, f in shape) for shape in self.shapes(dim)]
            for form in (_TAICHI, _NUMPY))

    @ti.func
    def w(self, r, h):
        """W(r, h) = sigma_d / h^d w_shape(r / h)."""
        inv_h = 1.0 / h  # folded at compile time when h is a constant (one radius)
        return _shape(r * inv_h, self._w_shape) * self.sigma * _ipow(inv_h, self.dim)

    @ti.func
    def grad_w_parts(self, xs: ti.template(), r, h):
        """grad_i W(x_i - x_j, h) = (dW/dr / r) x_ij component by component (``xs``: a list of
        scalars, or of lane vectors), zero at r = 0."""
        inv_h = 1.0 / h
        c = _shape(r * inv_h, self._g_shape) * self.sigma * _ipow(inv_h, self.dim + 2)
        ok = r > 1e-12 * h
        return ([ti.select(ok, c * xs[k], 0.0) for k in ti.static(range(self.dim))]
                if ti.static(self.guard_origin) else [c * xs[k] for k in ti.static(range(self.dim))])

    @ti.func
    def grad_w(self, x_ij, r, h):
        """:meth:`grad_w_parts` as a Taichi vector."""
        return ti.Vector(self.grad_w_parts([x_ij[k] for k in ti.static(range(self.dim))], r, h))

    def w_numpy(self, r, h):
        """:meth:`w` in numpy (float64)."""
        h = np.asarray(h, np.float64)
        q = np.asarray(r, np.float64) / h
        return _NUMPY[_pieces_selected](q, self._w_numpy) * self.sigma / h ** self.dim

    def grad_w_numpy(self, x, h):
        """:meth:`grad_w` in numpy for offsets ``x`` of shape (n, dim)."""
        x = np.asarray(x, np.float64).reshape(-1, self.dim)
        h = np.asarray(h, np.float64)
        r = np.linalg.norm(x, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            c = _NUMPY[_pieces_selected](r / h, self._g_numpy) * self.sigma / h ** (self.dim + 2)
        if self.guard_origin:
            c = np.where(r > 1e-12 * h, c, 0.0)
        return c[:, None] * x


@ti.data_oriented
class CubicSpline(Kernel):
    """Cubic B-spline, eq. (2) (Monaghan & Lattanzio 1985):
    W = sigma_d / h^d {1 - 3/2 q^2 + 3/4 q^3 (q < 1); 1/4 (2 - q)^3 (q < 2); 0},
    sigma_1 = 2/3, sigma_2 = 10/(7 pi), sigma_3 = 1/pi."""

    name = "cubic"
    sigmas = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}
    guard_origin = True

    @staticmethod
    def shapes(dim: int) -> tuple:
        return (((1.0, _cubic_w_inner), (2.0, _cubic_w_outer)),
                ((1.0, _cubic_g_inner), (2.0, _cubic_g_outer)))


@ti.data_oriented
class WendlandC2(Kernel):
    """Wendland C2 kernel, eq. (13) (Wendland 1995; Dehnen & Aly 2012), q = r/h in [0, 2):
    1-D 5/(8h) (1 - q/2)^3 (1.5 q + 1); 2-D/3-D sigma_d/h^d (1 - q/2)^4 (2 q + 1),
    sigma_2 = 7/(4 pi), sigma_3 = 21/(16 pi)."""

    name = "wendland"
    sigmas = {1: 5.0 / 8.0, 2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}

    @staticmethod
    def shapes(dim: int) -> tuple:
        if dim == 1:
            return ((2.0, _wendland_w_1d),), ((2.0, _wendland_g_1d),)
        return ((2.0, _wendland_w),), ((2.0, _wendland_g),)


KERNELS = {"cubic": CubicSpline, "wendland": WendlandC2}


def make_kernel(name: str, dim: int):
    """Kernel object by name ('cubic' or 'wendland') for dimension ``dim``."""
    try:
        cls = KERNELS[name]
    except KeyError:
        raise bad("kernel", name, f"one of {sorted(KERNELS)}") from None
    return cls(dim)


def w(r, h, dim: int = 2, kind: str = "cubic"):
    """W(r, h) in numpy (float64), from the same pieces as the solver's Taichi kernel:
    ``taisph.kernels.w(np.linspace(0, 2, 50), h=1.0, dim=2)``. ``r`` and ``h``: arrays or
    scalars that broadcast. No Taichi runtime needed."""
    return make_kernel(kind, dim).w_numpy(r, h)


def grad_w(x, h, dim: int = 2, kind: str = "cubic"):
    """grad_i W(x_ij, h) in numpy for offsets ``x`` = x_i - x_j of shape (n, dim) (float64),
    from the same pieces as the solver's Taichi kernel; zero at x = 0."""
    return make_kernel(kind, dim).grad_w_numpy(x, h)


def lattice_stability(h_dx: float, dim: int = 2, kind: str = "cubic", n_k: int = 9) -> dict:
    """Linear stability of a square (cubic) lattice of spacing dx under a uniform pressure
    (docs/equations.md, eq. (57)), in numpy: for each wave vector k on an ``n_k``-point grid of
    [0, pi/dx]^d, the pressure part of the dynamical matrix
    D(k) = -sum_j 2 (1 - cos k.x_j) Hess W(x_j) (a displacement u e^{ik.x} feels the force
    (m p / rho^2) D(k) u from the pair forces -m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij), and
    its largest eigenvalue on the modes with no discrete divergence (u normal to
    K = sum_j sin(k.x_j) grad W(x_j)), which no density change opposes: positive means the
    lattice shears away under pressure (Morris 1996, Dehnen & Aly 2012 for the method).
    Returns ``{"d_max": ..., "kappa": ...}`` in units of dx (``kappa`` = -sum_j x_j,y
    d_y W(x_j) dx^d, the lattice's gradient normalisation, 1 in the continuum)."""
    import itertools

    if dim not in (2, 3):
        raise bad("dim", dim, "2 or 3")
    n = int(math.ceil(SUPPORT * h_dx)) + 1
    pts = np.array([c for c in itertools.product(range(-n, n + 1), repeat=dim) if any(c)], float)
    e = 1e-5
    hess = np.zeros((len(pts), dim, dim))
    for a in range(dim):
        d = np.zeros(dim)
        d[a] = e
        hess[:, :, a] = (grad_w(pts + d, h_dx, dim, kind) - grad_w(pts - d, h_dx, dim, kind)) / (2 * e)
    gw = grad_w(-pts, h_dx, dim, kind)  # grad_i W_ij with x_ij = -x_j
    kappa = float(lattice_moment((1.0,) * dim, h_dx, kind)[-1, -1])  # eq. (65) of the square lattice
    worst = -np.inf
    for k in itertools.product(np.linspace(0.0, math.pi, n_k), repeat=dim):
        k = np.asarray(k)
        if not k.any():
            continue
        dmat = -np.einsum("j,jab->ab", 2.0 * (1.0 - np.cos(pts @ k)), hess)
        kd = np.einsum("j,ja->a", np.sin(pts @ k), gw)
        kd = kd if np.linalg.norm(kd) > 1e-12 else k
        kd = kd / np.linalg.norm(kd)
        proj = np.eye(dim) - np.outer(kd, kd)
        worst = max(worst, float(np.linalg.eigvalsh(proj @ dmat @ proj).max()))
    return {"d_max": worst, "kappa": kappa}


def lattice_moment(spacing, h: float, kind: str = "cubic") -> np.ndarray:
    """The gradient-consistency (first-moment) matrix of eq. (65) at a particle of a rectangular
    lattice of spacings ``spacing`` = (s_x, s_y[, s_z]) (one volume s_x s_y [s_z] each), in numpy:
    M = sum_j V_j (x_j - x_i) (x) grad_i W_ij, the identity in the continuum. A diagonal entry
    below 1 is a direction in which the kernel sees too few lattice rows: SPH gradients and
    divergences (eqs. (4), (5)) are that much too weak along it (the matrix of the gradient
    correction of Bonet & Lok 1999; here a diagnostic). Returns a (dim, dim) array."""
    import itertools

    s = np.asarray(spacing, dtype=np.float64).reshape(-1)
    dim = s.size
    if dim not in (1, 2, 3) or not np.all(s > 0):
        raise bad("spacing", spacing, "1 to 3 positive lattice spacings")
    n = [int(math.ceil(SUPPORT * h / si)) + 1 for si in s]
    idx = np.array(list(itertools.product(*[range(-k, k + 1) for k in n])), dtype=np.float64)
    xj = idx * s  # x_j - x_i, the particle i at the origin
    g = grad_w(-xj, h, dim, kind)  # grad_i W_ij, x_ij = -x_j
    return float(np.prod(s)) * np.einsum("ja,jb->ab", xj, g)


def evaluate(name: str, dim: int, x, h: float):
    """W and grad W at the offsets ``x`` (shape (n, dim)) for one h, evaluated by the Taichi code.

    Needs an initialised Taichi runtime (a :class:`taisph.Simulation` or ``taisph.runtime.ensure``).
    Returns ``(w, grad_w)`` as numpy arrays of shapes (n,) and (n, dim).
    """
    kern = make_kernel(name, dim)
    x = np.asarray(x, dtype=np.float64).reshape(-1, dim)
    n = len(x)
    xf = ti.Vector.field(dim, ti.f64, n)
    wf = ti.field(ti.f64, n)
    gf = ti.Vector.field(dim, ti.f64, n)
    xf.from_numpy(x)

    @ti.kernel
    def _eval(hh: ti.f64):
        for i in range(n):
            r = xf[i].norm()
            wf[i] = kern.w(r, hh)
            gf[i] = kern.grad_w(xf[i], r, hh)

    _eval(h)
    return wf.to_numpy(), gf.to_numpy()
