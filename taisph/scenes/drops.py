"""Free-surface water: Monaghan's elliptical drop, a drop falling into a pool, and a tank at rest
holding particles of two radii."""
from __future__ import annotations

import math

import numpy as np

from ..errors import bad
from ..kernels import max_support
from ..scene import Scene, hydrostatic_density, radius_for_spacing
from .reference import elliptical_drop_axes


def _positive(name, value):
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)
                                       and value > 0):
        raise bad(name, value, "a positive, finite number")
    return float(value)


def _dim(dim, allowed):
    if dim not in allowed:
        raise bad("dim", dim, " or ".join(map(str, allowed)))
    return dim


def tait_density(rho0: float, c0: float, p, gamma: float = 7.0):
    """rho of the Tait EOS at pressure p (its inverse, eq. (22): the solver's own, in numpy)."""
    from ..physics.eos import TaitEOS

    return TaitEOS(rho0, c0, gamma).numpy("density", p)


# h = alpha rad of the elliptical drop (eq. (1)): h = 3.0 / sqrt(pi) dx = 1.693 dx. On the lattice
# stretched to (0.514, 1.945) dx at t = 0.0076 s the gradient-consistency matrix of eq. (65) is
# diag(1.003, 0.949) (alpha = 2: diag(1.187, 0.159)); measured a_err (coarse/medium/fine) 0.0078 /
# 0.0055 / 0.0036 (alpha = 2: 0.153 / 0.139 / 0.113), docs/validation/elliptical_drop_issue15.md
DROP_ALPHA = 3.0


def elliptical_drop(*, dim: int = 2, dx: float = 0.025, radius: float = 1.0, omega: float = 100.0,
                    rho0: float = 1000.0, c0: float = 1400.0, av_alpha: float = 0.1,
                    delta: float = 0.1, t_end: float = 0.0076, alpha: float = DROP_ALPHA) -> Scene:
    """Monaghan's (1994) elliptical drop: a 2-D circle of water with v = (-omega x, omega y) and no walls.

    A circle of ``radius`` 1 m, rho0 = 1000, Tait EOS with c0 = 1400 m/s, omega = 100 1/s, no
    gravity; it stretches into an ellipse whose semi-axes follow the ODE of Monaghan (1994)
    (:func:`taisph.scenes.reference.elliptical_drop_axes`; b = 1.94 m at t = 0.0076 s). The
    particles start with the pressure of the incompressible solution,
    p = rho omega^2 R^2 / 2 (1 - r^2 / R^2). Continuity density with delta-SPH, Monaghan (1992)
    artificial viscosity. ``alpha`` (h = alpha rad) defaults to ``DROP_ALPHA`` = 3.0, h = 1.693
    dx: the kernel then spans the lattice as it stretches (eq. (65)); at the Scene's 2 (h =
    1.128 dx) the minor axis was 11-15 % off at every resolution.
    """
    _dim(dim, (2,))
    dx, radius, rho0, c0 = (_positive(k, v) for k, v in (("dx", dx), ("radius", radius),
                                                          ("rho0", rho0), ("c0", c0)))
    if not (isinstance(omega, (int, float)) and math.isfinite(omega)):
        raise bad("omega", omega, "a finite number (1/s)")
    if dx > radius / 4:
        raise bad("dx", dx, f"at most radius/4 = {radius / 4:g} (a few particles across the drop)")
    t_end = _positive("t_end", t_end)
    a_end, b_end = elliptical_drop_axes(t_end, a0=radius, omega0=omega, steps=2000)
    big = 1.2 * max(a_end, b_end, radius) + 4 * dx
    s = Scene(dim=2, name="elliptical_drop", domain=((-big, -big), (big, big)), rho0=rho0, c0=c0,
              eos="tait", density="continuity", delta=delta, av_alpha=av_alpha, t_end=t_end,
              alpha=alpha, description="Monaghan (1994) elliptical drop")
    p0 = 0.5 * rho0 * omega ** 2 * radius ** 2

    def density(x):
        r2 = np.sum(x * x, axis=1) / radius ** 2
        return tait_density(rho0, c0, p0 * np.maximum(1.0 - r2, 0.0))

    def velocity(x):
        return np.stack([-omega * x[:, 0], omega * x[:, 1]], axis=1)

    s.add_sphere((0.0, 0.0), radius, dx, v=velocity, rho=density, block="drop")
    return s


def drop_impact(*, dim: int = 2, dx: float | None = None, width: float | None = None,
                depth: float | None = None,
                drop_radius: float = 0.1, gap: float = 0.1, v0: float = 2.0, g: float = 9.81,
                rho0: float = 1000.0, c0: float | None = None, layers: int = 3,
                av_alpha: float = 0.1, delta: float = 0.1, t_end: float = 0.5) -> Scene:
    """A water drop falls into a pool in an open tank: impact, crater, splash and jet (a hard case).

    A drop of ``drop_radius`` starts ``gap`` above the pool surface, moving down at ``v0``, over
    a pool ``depth`` deep (default 0.4 m in 2-D, 0.25 m in 3-D) in a tank ``width`` wide (1 m in
    2-D; a 0.5 m square in 3-D), under gravity g. dx defaults to drop_radius/10 (2-D) or
    drop_radius/5 (3-D). c0 defaults to 15 times the larger of the
    impact speed sqrt(v0^2 + 2 g gap) and sqrt(2 g depth). The pool starts hydrostatic.
    Continuity density with delta-SPH (Molteni & Colagrossi 2009), Monaghan artificial viscosity,
    Adami et al. (2012) walls.
    """
    _dim(dim, (2, 3))
    width = (1.0 if dim == 2 else 0.5) if width is None else width
    depth = (0.4 if dim == 2 else 0.25) if depth is None else depth
    width, depth, drop_radius, g, rho0 = (_positive(k, v) for k, v in (
        ("width", width), ("depth", depth), ("drop_radius", drop_radius), ("g", g), ("rho0", rho0)))
    if dx is None:
        dx = drop_radius / (10 if dim == 2 else 5)
    dx = _positive("dx", dx)
    if dx > drop_radius / 3:
        raise bad("dx", dx, f"at most drop_radius/3 = {drop_radius / 3:g}")
    if not (isinstance(gap, (int, float)) and math.isfinite(gap) and gap >= dx):
        raise bad("gap", gap, f"a distance >= dx={dx:g} between drop and pool")
    if not (isinstance(v0, (int, float)) and math.isfinite(v0)):
        raise bad("v0", v0, "a finite speed (downwards positive)")
    if 2 * drop_radius >= width:
        raise bad("drop_radius", drop_radius, f"less than width/2 = {width / 2:g}")
    if isinstance(layers, bool) or not isinstance(layers, int) or layers < 1:
        raise bad("layers", layers, "a positive integer (3 or more for the kernel support)")
    v_impact = math.sqrt(v0 * v0 + 2.0 * g * gap)
    c0 = 15.0 * max(v_impact, math.sqrt(2.0 * g * depth)) if c0 is None else _positive("c0", c0)
    top = depth + gap + 2.0 * drop_radius + 0.5 * depth  # wall height
    lo = (0.0,) * dim
    tank_hi = (width,) * (dim - 1) + (top,)
    pool_hi = (width,) * (dim - 1) + (depth,)
    gravity = (0.0,) * (dim - 1) + (-g,)
    pad = (layers + 1) * dx
    s = Scene(dim=dim, name="drop_impact", rho0=rho0, c0=c0, gravity=gravity, eos="tait",
              density="continuity", delta=delta, av_alpha=av_alpha, t_end=t_end,
              domain=(tuple(-pad for _ in lo), tuple(v + pad for v in tank_hi[:-1]) + (2.0 * top,)),
              description=f"drop impact, impact speed {v_impact:.3g} m/s")
    s.add_block(lo, pool_hi, dx, rho=hydrostatic_density(s, depth), block="pool")
    centre = (0.5 * width,) * (dim - 1) + (depth + gap + drop_radius,)
    vel = (0.0,) * (dim - 1) + (-float(v0),)
    s.add_sphere(centre, drop_radius, dx, v=vel, rho=rho0, block="drop")
    s.add_wall_box(lo, tank_hi, dx, layers=layers, open_top=True)
    return s


def _keep_part(part, keep):
    """Keep the rows ``keep`` of a scene's particle block (its per-particle arrays)."""
    for k, v in part.items():
        if isinstance(v, np.ndarray) and len(v) == len(keep):
            part[k] = v[keep].copy()


def _grade_radii(scene, interface: float, band: float) -> None:
    """The fine particles (the scene's smallest radius, fluid and walls) within ``band`` before
    the plane x = ``interface`` get radii rising linearly to the largest radius at it,
    rad = r_f + (r_c - r_f) (1 - d / band) at the distance d; their masses are kept (h = alpha
    rad follows the radius, eq. (1))."""
    r_f = min(float(p["rad"].min()) for p in scene._parts)
    r_c = max(float(p["rad"].max()) for p in scene._parts)
    for p in scene._parts:
        d = interface - p["x"][:, 0]
        sel = (d > 0) & (d < band) & (p["rad"] < r_f * 1.0001)
        rad = np.array(p["rad"], dtype=np.float64)
        rad[sel] = r_f + (r_c - r_f) * (1.0 - d[sel] / band)
        p["rad"] = rad


def mixed_radius_rest(*, dim: int = 2, dx: float = 0.025, ratio: int = 2, width: float = 1.0,
                      depth: float = 1.0, rho0: float = 1000.0, g: float = 9.81,
                      c0: float | None = None, av_alpha: float = 0.1, delta: float = 0.1,
                      t_end: float = 2.0, h_pairing: str = "mean",
                      pressure_form: str = "symmetric",
                      background_pressure: float = 0.0, relax: int = 30,
                      relax_beta: float = 0.1, alpha: float | None = None,
                      cell_masses: bool = True, coarse_walls: bool = True,
                      kernel: str = "cubic", grade: float = 3.0,
                      kernel_sum_correction: int | None = None) -> Scene:
    """Water at rest in a tank, its left half fine particles and its right half particles 2x larger.

    The variable-radius path: per-particle radius and mass (a mass ratio ratio^dim), pair
    smoothing length h_ij = (h_i + h_j)/2, Adami et al. (2012) walls thick enough for the coarse
    support. Nothing may move: the pressure must settle to
    rho0 g (H - y) on both sides of the interface. The fine lattice has spacing dx, the coarse one
    ratio dx; width/2 and depth must hold whole coarse cells. c0 defaults to 10 sqrt(2 g H).
    At dx = 0.05, ratio 2, the defaults drift p95 0.35 / max 0.57 fine spacings by t = 1 s, v_max
    4.7e-4 c0 (issue 15's targets, 0.25 / 0.5 / 1e-3: the speed is met, the drift not;
    docs/validation/mixed_radius_issue15.md; without grade and kernel_sum_correction 0.69 / 1.51
    / 1.8e-3).
    The variants of issue 15: ``h_pairing`` (eqs. (1), (59)-(61)), ``pressure_form`` (eq. (5),
    (62) or (71)), ``background_pressure``, and ``relax`` sweeps of the initial relaxation of
    :func:`taisph.scenes.relax.relax_packing` (shifting rule of Lind et al. 2012 with
    ``relax_beta``, the walls and the top two coarse rows fixed; 0: the plain lattices; the
    default 30 sweeps cut the largest |S_i| h_i below the top rows from 0.096 to 0.011 at
    dx = 0.05, ratio 2; more sweeps raise it again: 0.021 after 100, 0.031 after 300);
    ``alpha`` (h = alpha rad, eq. (1)) defaults in 2-D to h = 1.215 times each particle's own
    spacing (the hydrostatic tank's ``TANK_H_DX_2D``, eq. (57): the square lattices of both
    radii are then stable under pressure; 2.0, h = 1.128 dx, drifted), in 3-D to 2.0.
    ``cell_masses``: each particle, fluid and wall, gets the mass of its own lattice cell at the
    hydrostatic density (eq. (58), as the tank); False: eq. (47)'s rho0 dx^d.
    ``coarse_walls``: the walls below and right of the coarse half on the coarse lattice
    (False: fine walls all round, as before).
    ``grade``: the fine particles (fluid and walls) within ``grade`` coarse spacings of the
    interface get radii graded linearly up to the coarse radius at it (their masses kept), so
    that h rises to the coarse h across a band instead of jumping (0: a sharp jump).
    ``kernel_sum_correction``: the sweeps of eq. (81) (``Scene.kernel_sum_correction``; 0: off),
    the zeroth-order correction of the pressure term at the jump; None: 2 with the symmetric
    form, 0 with another ``pressure_form`` (which it does not correct). A step costs 1.93 times
    as much with 2 sweeps, 3.11 with 4 (dx = 0.025, one thread: benchmarks/mixed_cost.py).
    """
    _dim(dim, (2, 3))
    if isinstance(ratio, bool) or not isinstance(ratio, int) or ratio < 1:
        raise bad("ratio", ratio, "an integer >= 1 (coarse spacing / fine spacing)")
    ratio = int(ratio)
    dx, width, depth, g, rho0 = (_positive(k, v) for k, v in (
        ("dx", dx), ("width", width), ("depth", depth), ("g", g), ("rho0", rho0)))
    coarse = ratio * dx
    for name, length in (("width/2", width / 2), ("depth", depth)):
        cells = length / coarse
        if abs(cells - round(cells)) > 1e-6 or round(cells) < 2:
            raise bad("dx", dx, f"a spacing whose coarse lattice ({ratio} dx = {coarse:g}) fits "
                      f"{name} = {length:g} a whole number (>= 2) of times")
    c0 = 10.0 * math.sqrt(2.0 * g * depth) if c0 is None else _positive("c0", c0)
    if alpha is None:
        from .water import stable_lattice_alpha

        alpha = stable_lattice_alpha(dim)
    alpha = float(_positive("alpha", alpha))
    for name, flag in (("cell_masses", cell_masses), ("coarse_walls", coarse_walls)):
        if not isinstance(flag, bool):
            raise bad(name, flag, "True or False")
    support = max_support(alpha, radius_for_spacing(coarse, dim))
    layers = max(3, math.ceil(support / dx))
    lo = (0.0,) * dim
    top = (width,) * (dim - 1) + (1.5 * depth,)
    gravity = (0.0,) * (dim - 1) + (-g,)
    c_layers = max(3, math.ceil(support / coarse))  # of the coarse walls
    pad = max(layers * dx, c_layers * coarse if coarse_walls else 0.0) + dx
    s = Scene(dim=dim, name="mixed_radius_rest", rho0=rho0, c0=c0, gravity=gravity, eos="tait",
              density="continuity", delta=delta, av_alpha=av_alpha, alpha=alpha, t_end=t_end,
              kernel=kernel, h_pairing=h_pairing, pressure_form=pressure_form,
              background_pressure=background_pressure,
              kernel_sum_correction=(2 if pressure_form == "symmetric" else 0)
              if kernel_sum_correction is None else kernel_sum_correction,
              domain=(tuple(-pad for _ in lo), tuple(v + pad for v in top)),
              description=f"water at rest, particles of radius ratio {ratio}")
    rho = hydrostatic_density(s, depth)
    fine_hi = (width / 2,) + (width,) * (dim - 2) + (depth,)
    coarse_lo = (width / 2,) + (0.0,) * (dim - 1)
    coarse_hi = (width,) * (dim - 1) + (depth,)
    from .water import lattice_masses

    def cell_mass(spacing):  # eq. (58), as the tank's
        return lattice_masses(rho, rho0, spacing, dim)[0] if cell_masses else None

    s.add_block(lo, fine_hi, dx, rho=rho, m=cell_mass(dx), block="fine half")
    s.add_block(coarse_lo, coarse_hi, coarse, rho=rho, m=cell_mass(coarse), block="coarse half")
    def wall_mass(spacing):
        return lattice_masses(rho, rho0, spacing, dim)[1] if cell_masses else None

    s.add_wall_box(lo, top, dx, layers=layers, open_top=True, m=wall_mass(dx))
    if coarse_walls:
        # the walls that face the coarse half (x > width/2) on its lattice: a coarse fluid
        # particle against fine walls is another resolution jump (|a| up to 1.5 g at t = 0 at
        # dx = 0.05, benchmarks/mixed_balance.py); the fine walls keep x < width/2
        _keep_part(s._parts[-1], s._parts[-1]["x"][:, 0] < width / 2)
        s.add_wall_box(lo, top, coarse, layers=c_layers, open_top=True, m=wall_mass(coarse),
                       block="coarse walls")
        _keep_part(s._parts[-1], s._parts[-1]["x"][:, 0] > width / 2)
    from ..values import is_number

    if not is_number(grade) or not math.isfinite(grade) or grade < 0:
        raise bad("grade", grade, "a number of coarse spacings >= 0 (0: a sharp jump)")
    if grade > 0 and ratio > 1:
        _grade_radii(s, width / 2, grade * coarse)
    if isinstance(relax, bool) or not isinstance(relax, int) or relax < 0:
        raise bad("relax", relax, "a number of relaxation sweeps >= 0 (0: the plain lattices)")
    if relax:
        from .relax import relax_packing

        relax_packing(s, relax, beta=_positive("relax_beta", relax_beta), surface=depth,
                      surface_layer=2.0 * coarse, rho=rho)
    return s
