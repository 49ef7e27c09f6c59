"""The discrete operators of the scheme on square lattices of one and of two spacings (issue 15).

One force evaluation (the snapshot's ``a`` at t = 0) of a block of fluid, no walls, no gravity,
no artificial viscosity: its left half on the lattice dx, its right half on 2 dx (h = 1.215 times
each particle's own spacing, eq. (57); mass rho dx^d). Far from the jump each half is a uniform
lattice; at the jump the pairs mix two smoothing lengths (h_ij, eq. (1)).
- the pressure gradient of a linear pressure (eq. (5), symmetric; eq. (62), difference);
- a uniform pressure, where the symmetric form leaves -2 p S_i / rho_i with
  S_i = sum_j V_j grad W_ij (zero on a uniform lattice by symmetry, not at the jump);
- the laminar viscosity of Morris et al. (1997), eq. (29), on linear and quadratic velocities.
Lattice factors (kappa of eq. (57) and its Laplacian analogue) are properties of h / dx, the same
at every dx. The bounds at the jump sit just above what the scheme measures (in the comments),
so that a change of the pairing or of the forms that makes them worse fails here.
"""
import numpy as np
import pytest

import taisph
from taisph.scenes.water import stable_lattice_alpha

DX = 0.025  # fine spacing; coarse 0.05
C0, RHO0, EPS = 20.0, 1000.0, 1e-4
KAPPA = 0.993655  # eq. (57) at h = 1.215 dx: sum_j V_j x_ji (x) grad W_ij = kappa I


def _block(*, rho=None, v=None, nu=0.0, pressure_form="symmetric", **kw):
    """The 1:2 block (``kw``: more Scene fields); returns the fluid's x, a, rho and the masks
    (left, right, jump)."""
    s = taisph.Scene(dim=2, rho0=RHO0, c0=C0, eos="linear", density="continuity", av_alpha=0.0,
                     alpha=stable_lattice_alpha(2), nu=nu, pressure_form=pressure_form,
                     domain=((-0.5, -0.5), (1.5, 1.5)), **kw)
    dens = rho if rho is not None else (lambda x: np.full(len(x), RHO0))
    for lo, hi, d in (((0, 0), (0.5, 1), DX), ((0.5, 0), (1, 1), 2 * DX)):
        s.add_block(lo, hi, d, rho=dens, m=lambda x, d=d: dens(x) * d * d, v=v)
    sn = taisph.Simulation(s, precision="f64").snapshot()
    x = sn["x"]
    m = 3 * 2 * DX  # beyond the coarse support (2 h = 2.43 coarse spacings) from every edge
    inside = np.all((x > m) & (x < 1 - m), axis=1)
    masks = (inside & (x[:, 0] < 0.5 - m), inside & (x[:, 0] > 0.5 + m),
             (np.abs(x[:, 0] - 0.5) < m) & (x[:, 1] > m) & (x[:, 1] < 1 - m))
    assert all(k.sum() >= 50 for k in masks), [k.sum() for k in masks]
    return x, sn["a"], sn["rho"], masks


def _linear_rho(x):
    return RHO0 * (1.0 + EPS * (x[:, 0] + 2.0 * x[:, 1]))  # p = c0^2 (rho - rho0), linear


@pytest.mark.parametrize("form", ["symmetric", "difference"])
def test_gradient_of_a_linear_pressure(form):
    """a = -kappa grad p / rho on both uniform halves, for both forms. At the jump the difference
    form gives M_i grad p (measured 0.929..1.217 in x, 0.947..1.076 in y of the exact), the
    symmetric one is swamped by its -2 p S_i term (measured -10.0..12.8 in x)."""
    x, a, rho, (left, right, jump) = _block(rho=_linear_rho, pressure_form=form)
    exact = -(C0 ** 2 * RHO0 * EPS) * np.array([1.0, 2.0])[None, :] / rho[:, None]
    q = a / exact
    for side in (left, right):
        # measured 0.9936547 everywhere
        np.testing.assert_allclose(q[side], np.full(q[side].shape, KAPPA), atol=2e-6)
    if form == "difference":
        assert q[jump, 0].min() > 0.92 and q[jump, 0].max() < 1.23, (q[jump, 0].min(), q[jump, 0].max())
        assert q[jump, 1].min() > 0.94 and q[jump, 1].max() < 1.08, (q[jump, 1].min(), q[jump, 1].max())
    else:
        assert np.abs(q[jump, 0]).max() > 5.0  # the kernel-sum term of issue 15's drift


@pytest.mark.parametrize("form", ["symmetric", "difference"])
def test_a_uniform_pressure_gives_no_force_but_at_the_jump(form):
    """A uniform p (rho = 1.01 rho0, p = 0.01 rho0 c0^2): the difference form gives zero everywhere
    in the interior; the symmetric form zero on both uniform halves and -2 p S_i / rho_i at the
    jump, largest |S_i| h_i there measured 0.0959 (h_i the particle's own)."""
    p = C0 ** 2 * 0.01 * RHO0
    x, a, rho, (left, right, jump) = _block(rho=lambda x: np.full(len(x), 1.01 * RHO0),
                                            pressure_form=form)
    scale = p / (rho[0] * 1.215 * DX)  # |2 p S / rho| for |S| h_fine = 1/2
    for side in (left, right):
        assert np.abs(a[side]).max() < 1e-12 * scale, np.abs(a[side]).max() / scale
    h = np.where(x[:, 0] < 0.5, 1.215 * DX, 2.43 * DX)
    s_h = np.linalg.norm(a[jump], axis=1) * rho[jump] * h[jump] / (2.0 * p)
    print(f"FIGURE uniform pressure, {form}: largest |S_i| h_i at the 1:2 jump {s_h.max():.4g}")
    if form == "difference":
        assert s_h.max() < 1e-12, s_h.max()
    else:
        assert 0.09 < s_h.max() < 0.1, s_h.max()


def test_morris_laplacian_of_linear_and_quadratic_velocities():
    """Eq. (29) with nu: a = nu lap v. v = (y^2, x + 2y): on both halves a / nu = (2 lambda, 0),
    lambda = 0.98345 the lattice's Laplacian factor at h = 1.215 dx (measured 1.96690 / 2), the
    linear part exactly 0; v = (x y, x^2 + y^2) gives (0, 4 lambda). At the jump the operator
    errs by O(1 / h): |a / (nu U) - exact| up to 6.80 and 6.51 (against 2 and 4); a linear field
    alone, v = (y + 2x, -x), up to 12.7 (not even a linear field is reproduced there): the
    viscous analogue of S_i."""
    nu, U = 1e-3, 0.1  # U: speeds well below c0 (the pre-flight check)
    lam = 0.983452
    for vel, exact, worst in (
            (lambda x: np.stack([x[:, 1] ** 2, x[:, 0] + 2.0 * x[:, 1]], axis=1), (2.0, 0.0), 7.5),
            (lambda x: np.stack([x[:, 0] * x[:, 1], x[:, 0] ** 2 + x[:, 1] ** 2], axis=1), (0.0, 4.0), 7.2)):
        x, a, rho, (left, right, jump) = _block(v=lambda x: U * vel(x), nu=nu)
        lap = a / (nu * U)
        for side in (left, right):
            np.testing.assert_allclose(lap[side], np.broadcast_to(np.array(exact) * lam, lap[side].shape),
                                       rtol=0, atol=2e-6)
        err = np.abs(lap[jump] - np.array(exact)[None, :]).max()
        print(f"FIGURE Morris Laplacian at the 1:2 jump: largest error {err:.4g} (exact {exact})")
        assert 1.0 < err < worst, err
