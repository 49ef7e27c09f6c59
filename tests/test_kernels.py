"""Kernel moments: integral 1, zero first moment, gradient consistency, derivative = finite difference."""
import numpy as np
import pytest

from taisph import kernels, runtime


@pytest.fixture(scope="module", autouse=True)
def _rt():
    runtime.ensure("cpu", "f64")


def lattice(dim, h, spacing):
    n = int(np.ceil(2.5 * h / spacing))
    ax = (np.arange(-n, n + 1)) * spacing
    grid = np.meshgrid(*([ax] * dim), indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


@pytest.mark.parametrize("name", ["cubic", "wendland"])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_moments(name, dim):
    h = 1.0
    spacing = {1: 0.01, 2: 0.04, 3: 0.1}[dim]
    # offset the lattice by an irrational fraction so the sums are not symmetric by construction
    x = lattice(dim, h, spacing) + 0.37 * spacing
    w, g = kernels.evaluate(name, dim, x, h)
    dv = spacing ** dim
    assert np.all(w >= 0)
    assert np.all(w[np.linalg.norm(x, axis=1) >= 2 * h] == 0)
    assert abs(w.sum() * dv - 1.0) < 2e-3                                   # zeroth moment
    assert np.all(np.abs((x * w[:, None]).sum(axis=0) * dv) < 1e-3)           # first moment
    # gradient consistency: sum_j x_j (grad W_j)^T dV = -I
    m = np.einsum("na,nb->ab", x, g) * dv
    assert np.allclose(m, -np.eye(dim), atol=5e-3)
    assert np.all(np.abs(g.sum(axis=0) * dv) < 1e-3)                       # integral of grad W


@pytest.mark.parametrize("name", ["cubic", "wendland"])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_gradient_is_derivative(name, dim):
    h, eps = 0.7, 1e-6
    rng = np.random.default_rng(1)
    x = rng.uniform(-1.4, 1.4, (200, dim))
    _, g = kernels.evaluate(name, dim, x, h)
    for k in range(dim):
        e = np.zeros(dim)
        e[k] = eps
        wp, _ = kernels.evaluate(name, dim, x + e, h)
        wm, _ = kernels.evaluate(name, dim, x - e, h)
        assert np.allclose((wp - wm) / (2 * eps), g[:, k], rtol=1e-5, atol=1e-6)


def test_cubic_values_match_seed_eq2():
    # W(0, h) = sigma / h^d and W(h, h) = sigma / 4 / h^d, with the seed's 3-D sigma = 1/pi
    w, _ = kernels.evaluate("cubic", 3, np.array([[0.0, 0, 0], [0.5, 0, 0], [1.5, 0, 0]]), 0.5)
    assert np.allclose(w, np.array([1.0, 0.25, 0.0]) / (np.pi * 0.125))


def test_unknown_kernel_is_refused():
    with pytest.raises(ValueError, match="kernel"):
        kernels.make_kernel("gaussian", 2)


def test_square_lattice_shear_stability_under_pressure():
    """eq. (57): the cubic spline's square lattice shears away under pressure at h = 2 rad =
    1.128 dx (measured d_max 0.394; the 2-D tank drifted 0.65-1.8 dx at rest) and holds in the
    window 1.20 <= h/dx <= 1.22 (d_max 0 to round-off; 1.23: +0.0049) where the tank sits."""
    import math
    from taisph.kernels import lattice_stability
    from taisph.scenes.water import TANK_H_DX_2D

    assert lattice_stability(2 / math.sqrt(math.pi))["d_max"] > 0.3
    assert lattice_stability(1.19)["d_max"] > 0.01
    assert lattice_stability(1.23)["d_max"] > 0.004
    for h_dx in (1.20, TANK_H_DX_2D, 1.22):
        out = lattice_stability(h_dx)
        assert out["d_max"] < 1e-12, (h_dx, out)
        assert abs(out["kappa"] - 1) < 0.01, out  # the lattice's gradient normalisation


@pytest.mark.parametrize("name", ["cubic", "wendland"])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_one_pair_branches_equal_the_lanes_selects(name, dim):
    """A kernel's shape is written once as its pieces: one pair takes the branch that holds its
    q, a lane of pairs computes every piece and selects. The two must give the same bits (the
    row pass and the SIMD lane pass are held bit-identical by them), and equal the numpy form;
    q runs over both pieces, their joins at 1 and 2, the origin and beyond the support."""
    import taichi as ti

    L = 4
    h = 0.83
    q = np.concatenate([[0.0, 1e-14, 0.5, 1.0, 2.0, 2.5], np.linspace(0.0, 2.2, 222)])
    q = np.concatenate([q, np.zeros((-len(q)) % L)])
    rng = np.random.default_rng(3)
    u = rng.normal(size=(len(q), dim))
    x = (u / np.linalg.norm(u, axis=1, keepdims=True)) * (q * h)[:, None]
    n = len(q)
    kern = kernels.make_kernel(name, dim)
    xf = ti.Vector.field(dim, ti.f64, n)
    xf.from_numpy(x)
    out = ti.field(ti.f64, (n, dim + 1))
    lane = ti.types.vector(L, ti.f64)

    @ti.kernel
    def _eval_lanes():
        for b in range(n // L):
            xs = [lane(0.0) for _ in ti.static(range(dim))]
            rs = lane(0.0)
            for l in ti.static(range(L)):
                rs[l] = xf[b * L + l].norm()
                for k in ti.static(range(dim)):
                    xs[k][l] = xf[b * L + l][k]
            wl = kern.w(rs, h)
            gl = kern.grad_w_parts(xs, rs, h)
            for l in ti.static(range(L)):
                out[b * L + l, 0] = wl[l]
                for k in ti.static(range(dim)):
                    out[b * L + l, 1 + k] = gl[k][l]

    _eval_lanes()
    lanes = out.to_numpy()
    w_row, g_row = kernels.evaluate(name, dim, x, h)  # one pair a loop iteration
    row = np.column_stack([w_row, g_row])
    assert np.array_equal(row.view(np.int64), lanes.view(np.int64))
    assert np.allclose(row[:, 0], kernels.w(np.linalg.norm(x, axis=1), h, dim, name),
                       rtol=1e-13, atol=1e-13)
    assert np.allclose(row[:, 1:], kernels.grad_w(x, h, dim, name), rtol=1e-12, atol=1e-12)
    assert np.all(row[q >= 2.0] == 0.0) and np.any(row[:, 0] > 0)
