"""Ideal-gas scenes: the Sod (1978) shock tube with the energy equation and variable radius."""
from __future__ import annotations

import math

import numpy as np

from .. import references
from ..errors import bad
from ..scene import Scene
from ..values import is_number


def _check_positive(**values) -> None:
    for name, v in values.items():
        if not (is_number(v) and math.isfinite(v) and v > 0):
            raise bad(name, v, "a positive, finite number")


def _check_states(rho_left, p_left, rho_right, p_right, gamma) -> None:
    """The two gas states of a tube: positive, finite densities and pressures, gamma > 1."""
    _check_positive(rho_left=rho_left, p_left=p_left, rho_right=rho_right, p_right=p_right)
    if not (is_number(gamma) and math.isfinite(gamma) and gamma > 1):
        raise bad("gamma", gamma, "> 1 for an ideal gas")


def sod_spacing_ratio(*, rho_left: float = 1.0, p_left: float = 1.0, rho_right: float = 0.125,
                      p_right: float = 0.1, gamma: float = 1.4) -> float:
    """The thin half's lattice spacing over the dense half's that makes the two equal once the
    waves have passed (in the star region, Toro 2009 ch. 4): each spacing grows by rho / rho*
    of its side, so the ratio is (rho_dense / rho*_dense) / (rho_thin / rho*_thin), 4.98 for
    Sod's states. At least 1: where the shock runs into the dense half (its pressure the lower)
    the ratio would be below 1, and 1 (one spacing) is taken."""
    _check_states(rho_left, p_left, rho_right, p_right, gamma)
    star = references.riemann_star(references.GasState(float(rho_left), 0.0, float(p_left)),
                                   references.GasState(float(rho_right), 0.0, float(p_right)),
                                   float(gamma))
    left, right = rho_left / star.rho_left, rho_right / star.rho_right
    ratio = left / right if rho_left >= rho_right else right / left
    return max(1.0, float(ratio))


def sod_shock_tube(*, dim: int = 1, n: int | None = None, particles: int | None = None,
                   rho_left: float = 1.0, p_left: float = 1.0,
                   rho_right: float = 0.125, p_right: float = 0.1, gamma: float = 1.4,
                   half_length: float = 1.0, spacing_ratio: float | None = None, alpha: float = 2.0,
                   av_alpha: float = 0.5, av_beta: float = 0.5, av_form: str = "monaghan1992",
                   conduction: float = 0.0, t_end: float = 0.2) -> Scene:
    """Sod (1978) shock tube: 1-D ideal gas, energy equation, particles of two masses and radii.

    Left state (rho, p) = (1, 1) for x < 0, right (0.125, 0.1) for x > 0, gamma = 1.4, u = 0.
    Walls are not used with the ideal gas: the tube is a periodic box [-half_length,
    half_length) holding the left state in its left half and the right state in its right half,
    so a mirror-image Riemann problem starts at x = +-half_length; with the default 1.0 its waves
    stay outside [-0.5, 0.5] until t = 0.2. ``n`` particles (default 375) fill the dense half
    and n / ``spacing_ratio`` the thin half (``particles``: the total instead, n = particles /
    (1 + 1 / spacing_ratio); 450 by default), each half a lattice with m = rho dx (eq. (8) in 1-D:
    rad = dx / 2); each radius then follows its density (``radvary``): h = alpha m / (2 rho).
    ``spacing_ratio`` None, the default, is :func:`sod_spacing_ratio`: the ratio at which both
    halves have one spacing once the waves have passed them (4.98 for these states; the masses
    differ by 1.6), so the contact parts two lattices of one spacing. ``spacing_ratio`` =
    rho_dense / rho_thin (8 here) gives every particle one mass where n / 8 is whole (n = 400),
    the classic set-up: its thin half is 8 times coarser, and the shock that runs into it is as
    wide as its spacing. At the default 450 particles, t = 0.2: L1 rho 0.0032, u 0.0086, p 0.0028
    in 357 steps against one mass's 0.0034, 0.0131, 0.0032 in 382
    (docs/validation/sod_u_issue15.md).
    Summation density (eq. (3)), Monaghan (1992) artificial viscosity with its heating in eq. (7).
    Compare with the exact solution :func:`taisph.scenes.reference.sod_exact`.
    ``av_form`` (eq. (27) or (63)) and ``conduction`` (alpha_u of eq. (64), 0: off) select the
    viscosity's form and Price's (2008) artificial conductivity.

    The defaults are the most accurate of the variants measured for issue 15 (``taisph validate
    sod``, docs/validation/README.md): h = dx (``alpha`` = 2.0, h = alpha rad with rad = dx / 2)
    and a weaker viscosity (``av_alpha`` = ``av_beta`` = 0.5) lowered the L1 errors of the former
    h = 1.2 dx with alpha_Pi = 1, beta_Pi = 2 by 37-62 % (rho), 52-74 % (u) and 42-68 % (p) with
    equal masses over n = 200, 400, 800 (rho 0.0034 against 0.0062 at n = 400), converging at
    order ~1. There, at n = 400: ``alpha`` = 1.6 breaks down (rho L1 0.018), 1.9 and 2.1 are
    10-12 % worse in rho than 2.0, 1.8 and 2.2 30-50 %. ``av_form`` = "signal" (eq. (63)) and
    Price's (2008) artificial conductivity (``conduction`` = alpha_u > 0, eq. (64)) are there to
    compare: both measured no better here (the conduction smears the contact: rho L1 0.0047 at
    alpha_u = 1).
    """
    if dim != 1 or isinstance(dim, bool):
        raise bad("dim", dim, "1 (the shock tube is 1-D)")
    _check_states(rho_left, p_left, rho_right, p_right, gamma)
    _check_positive(half_length=half_length, alpha=alpha)
    if spacing_ratio is None:
        spacing_ratio = sod_spacing_ratio(rho_left=rho_left, p_left=p_left, rho_right=rho_right,
                                          p_right=p_right, gamma=gamma)
    if not (is_number(spacing_ratio) and math.isfinite(spacing_ratio) and spacing_ratio >= 1):
        raise bad("spacing_ratio", spacing_ratio, "a number >= 1 (the thin half's spacing over "
                  "the dense half's)")
    if particles is not None:
        if n is not None:
            raise bad("n", n, f"left out when particles={particles!r} is given (n is the dense "
                      "half's count, particles the total; taisph validate sets particles)")
        if isinstance(particles, bool) or not isinstance(particles, int) or particles < 17:
            raise bad("particles", particles, "an integer >= 17 (the tube's particles)")
        n = max(16, int(round(particles / (1 + 1 / float(spacing_ratio)))))
    elif n is None:
        n = 375
    if isinstance(n, bool) or not isinstance(n, int) or n < 16:
        raise bad("n", n, "an integer >= 16 (particles in the dense half)")
    n = int(n)
    if not (is_number(spacing_ratio) and math.isfinite(spacing_ratio) and 1 <= spacing_ratio <= n):
        raise bad("spacing_ratio", spacing_ratio, f"a number from 1 to n (here {n}, the dense "
                  "half's particles): the thin half's spacing over the dense half's")
    spacing_ratio = float(spacing_ratio)
    L = float(half_length)
    dense = max(rho_left, rho_right)
    n_dense, n_thin = n, max(1, int(round(n / spacing_ratio)))
    n_left, n_right = (n_dense, n_thin) if rho_left >= rho_right else (n_thin, n_dense)
    dx_left, dx_right = L / n_left, L / n_right
    x_left = -L + (np.arange(n_left) + 0.5) * dx_left
    x_right = (np.arange(n_right) + 0.5) * dx_right
    s = Scene(dim=1, name="sod_shock_tube", domain=((-L,), (L,)), periodic=(True,),
              rho0=float(dense), c0=1.0, eos="ideal_gas", gamma=float(gamma), energy=True,
              density="summation", radvary=True, alpha=float(alpha), av_alpha=av_alpha,
              av_beta=av_beta, av_form=av_form, conduction=conduction, t_end=t_end,
              description="Sod (1978) shock tube, periodic doubled tube, "
                          f"thin half's spacing {spacing_ratio:.3g} times the dense half's")
    # each half a lattice of its own spacing: m = rho dx, rad = dx / 2 (eq. (8) in 1-D)
    for x, dx, rho, p, label in ((x_left, dx_left, rho_left, p_left, "left state"),
                                 (x_right, dx_right, rho_right, p_right, "right state")):
        s.add_particles(x[:, None], rad=0.5 * dx, m=rho * dx, rho=rho,
                        e=p / ((gamma - 1.0) * rho), block=label)
    return s
