"""SPH smoothing kernels W(r, h) and their gradients, for 1-D, 2-D and 3-D.

Each kernel is a small object built for one dimension; ``w`` and ``grad_w`` are ``ti.func`` s, so a
kernel is a compile-time choice of the solver (no runtime switch). Both kernels here have compact
support ``2 h`` (``q = r / h < 2``), so the neighbour search does not depend on the choice.
"""

import math

import taichi as ti

from .errors import bad


@ti.func
def _ipow(x, k: ti.template()):
    """x ** k for a compile-time integer k >= 1, as k - 1 multiplications (IEEE arithmetic is
    kept: taisph compiles without fast-math, so divisions and powers are written out)."""
    out = x
    for _ in ti.static(range(k - 1)):
        out = out * x
    return out


@ti.data_oriented
class CubicSpline:
    """Cubic B-spline, seed eq. (2) (Monaghan & Lattanzio 1985).

    W = sigma_d / h^d * { 1 - 3/2 q^2 + 3/4 q^3  (0 <= q < 1);  1/4 (2 - q)^3  (1 <= q < 2);  0 },
    with sigma_1 = 2/3, sigma_2 = 10/(7 pi), sigma_3 = 1/pi.
    """

    name = "cubic"
    support = 2.0  # in units of h

    def __init__(self, dim: int):
        if dim not in (1, 2, 3):
            raise bad("dim", dim, "1, 2 or 3")
        self.dim = dim
        self.sigma = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}[dim]

    @ti.func
    def w(self, r, h):
        inv_h = 1.0 / h  # folded at compile time when h is a constant (one radius)
        q = r * inv_h
        val = 0.0 * q
        if q < 1.0:
            val = 1.0 - 1.5 * q * q + 0.75 * q * q * q
        elif q < 2.0:
            t = 2.0 - q
            val = 0.25 * t * t * t
        return val * self.sigma * _ipow(inv_h, self.dim)

    @ti.func
    def dw_dr(self, r, h):
        inv_h = 1.0 / h  # folded at compile time when h is a constant (one radius)
        q = r * inv_h
        val = 0.0 * q
        if q < 1.0:
            val = -3.0 * q + 2.25 * q * q
        elif q < 2.0:
            t = 2.0 - q
            val = -0.75 * t * t
        return val * self.sigma * _ipow(inv_h, self.dim + 1)

    @ti.func
    def grad_w(self, x_ij, r, h):
        """grad_i W(x_i - x_j, h) = (dW/dr / r) x_ij, zero at r = 0. The inner branch needs no
        division by r: (dW/dr)/r = sigma/h^(d+2) (-3 + 9/4 q) for q < 1."""
        inv_h = 1.0 / h  # folded at compile time when h is a constant (one radius)
        q = r * inv_h
        f = 0.0 * q
        if q < 1.0:
            f = -3.0 + 2.25 * q
        elif q < 2.0:
            t = 2.0 - q
            f = -0.75 * t * t / q
        g = ti.Vector.zero(float, self.dim)
        if r > 1e-12 * h:
            g = (f * self.sigma * _ipow(inv_h, self.dim + 2)) * x_ij
        return g

    @ti.func
    def grad_w_lanes(self, xs: ti.template(), r, h):
        """:meth:`grad_w` for a vector of pairs at once (``xs``: x_ij component by component,
        ``r`` and ``h`` lane vectors), its branches as selects: bit for bit the same values, and
        code LLVM packs into SIMD instructions."""
        inv_h = 1.0 / h
        q = r * inv_h
        t = 2.0 - q
        f = ti.select(q < 1.0, -3.0 + 2.25 * q, ti.select(q < 2.0, -0.75 * t * t / q, 0.0 * q))
        c = f * self.sigma * _ipow(inv_h, self.dim + 2)
        ok = r > 1e-12 * h
        return [ti.select(ok, c * xs[k], 0.0) for k in ti.static(range(self.dim))]


@ti.data_oriented
class WendlandC2:
    """Wendland C2 kernel (Wendland 1995; Dehnen & Aly 2012), q = r/h in [0, 2).

    1-D: W = 5/(8h) (1 - q/2)^3 (1.5 q + 1);
    2-D/3-D: W = sigma_d/h^d (1 - q/2)^4 (2 q + 1), sigma_2 = 7/(4 pi), sigma_3 = 21/(16 pi).
    """

    name = "wendland"
    support = 2.0

    def __init__(self, dim: int):
        if dim not in (1, 2, 3):
            raise bad("dim", dim, "1, 2 or 3")
        self.dim = dim
        self.sigma = {1: 5.0 / 8.0, 2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}[dim]

    @ti.func
    def w(self, r, h):
        inv_h = 1.0 / h  # folded at compile time when h is a constant (one radius)
        q = r * inv_h
        val = 0.0 * q
        if q < 2.0:
            t = 1.0 - 0.5 * q
            if ti.static(self.dim == 1):
                val = t * t * t * (1.5 * q + 1.0)
            else:
                val = t * t * t * t * (2.0 * q + 1.0)
        return val * self.sigma * _ipow(inv_h, self.dim)

    @ti.func
    def dw_dr(self, r, h):
        inv_h = 1.0 / h  # folded at compile time when h is a constant (one radius)
        q = r * inv_h
        val = 0.0 * q
        if q < 2.0:
            t = 1.0 - 0.5 * q
            if ti.static(self.dim == 1):
                # d/dq [t^3 (1.5 q + 1)] = -1.5 t^2 (1.5 q + 1) + 1.5 t^3 = -3 q t^2
                val = -3.0 * q * t * t
            else:
                # d/dq [t^4 (2q + 1)] = -2 t^3 (2q+1) + 2 t^4 = -5 q t^3
                val = -5.0 * q * t * t * t
        return val * self.sigma * _ipow(inv_h, self.dim + 1)

    @ti.func
    def grad_w(self, x_ij, r, h):
        """(dW/dr / r) x_ij without a division: -5 t^3 sigma/h^(d+2) (2-D/3-D), -3 t^2 sigma/h^3
        (1-D), t = 1 - q/2."""
        inv_h = 1.0 / h  # folded at compile time when h is a constant (one radius)
        q = r * inv_h
        f = 0.0 * q
        if q < 2.0:
            t = 1.0 - 0.5 * q
            if ti.static(self.dim == 1):
                f = -3.0 * t * t
            else:
                f = -5.0 * t * t * t
        return (f * self.sigma * _ipow(inv_h, self.dim + 2)) * x_ij

    @ti.func
    def grad_w_lanes(self, xs: ti.template(), r, h):
        """:meth:`grad_w` for a vector of pairs at once (see CubicSpline.grad_w_lanes)."""
        inv_h = 1.0 / h
        q = r * inv_h
        t = 1.0 - 0.5 * q
        f = 0.0 * q
        if ti.static(self.dim == 1):
            f = ti.select(q < 2.0, -3.0 * t * t, 0.0 * q)
        else:
            f = ti.select(q < 2.0, -5.0 * t * t * t, 0.0 * q)
        c = f * self.sigma * _ipow(inv_h, self.dim + 2)
        return [c * xs[k] for k in ti.static(range(self.dim))]


KERNELS = {"cubic": CubicSpline, "wendland": WendlandC2}


def make_kernel(name: str, dim: int):
    """Kernel object by name ('cubic' or 'wendland') for dimension ``dim``."""
    try:
        cls = KERNELS[name]
    except KeyError:
        raise bad("kernel", name, f"one of {sorted(KERNELS)}") from None
    return cls(dim)


def evaluate(name: str, dim: int, x, h: float):
    """W and grad W at the offsets ``x`` (shape (n, dim)) for one h, evaluated by the Taichi code.

    Needs an initialised Taichi runtime (a :class:`taisph.Simulation` or ``taisph.runtime.ensure``).
    Returns ``(w, grad_w)`` as numpy arrays of shapes (n,) and (n, dim).
    """
    import numpy as np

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
