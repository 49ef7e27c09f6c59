"""A scene: the physical parameters of a run and its particles, built from geometry helpers.

A :class:`Scene` is plain Python. Its parameters are dataclass fields (so TOML files and
``--set key=value`` map onto them); particles are added with :meth:`Scene.add_block`,
:meth:`Scene.add_sphere`, :meth:`Scene.add_wall_box` and :meth:`Scene.add_particles`.
Nothing here touches Taichi: :meth:`Scene.validate` checks everything before any kernel runs.

Particle radius and mass (eqs. (1), (8)): a lattice particle of spacing dx gets the
volume-equivalent radius of its cell, ``c_d rad^d = dx^d`` with c_3 = 4 pi/3, c_2 = pi, c_1 = 2,
and the mass ``m = rho dx^d = rho c_d rad^d`` so that eq. (8) holds at rest.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import TaisphError, bad
from .kernels import max_support
from .values import AV_FORMS, DENSITY_NAMES, EOS_NAMES, KERNEL_NAMES  # noqa: F401 (re-exported)

FLUID, WALL = 0, 1
MAX_CFL = 0.6
KIND_NAMES = {"fluid": FLUID, "wall": WALL}


def volume_coefficient(dim: int) -> float:
    """c_d in V = c_d rad^d: 2, pi, 4 pi / 3 (eq. (8) and its 1-D/2-D forms)."""
    return {1: 2.0, 2: math.pi, 3: 4.0 * math.pi / 3.0}[dim]


def radius_for_spacing(dx: float, dim: int) -> float:
    """Volume-equivalent radius of a lattice cell of spacing dx: c_d rad^d = dx^d."""
    return (dx ** dim / volume_coefficient(dim)) ** (1.0 / dim)


@dataclass
class Scene:
    """Parameters and particles of one run. Every field can be overridden by keyword.

    Physical parameters
    -------------------
    dim: 1, 2 or 3.  domain: ((lo...), (hi...)) or None (bounding box of the particles, padded).
    periodic: one bool per axis.  gravity: body acceleration g of eq. (5) (default zero).
    rho0, c0: reference density and artificial speed of sound of the EOS (eq. (6)).
    eos: 'tait' (gamma = 7, Batchelor 1967 / Monaghan 1994), 'linear' (eq. (6)) or 'ideal_gas'
    (p = (gamma - 1) rho e, needs ``energy``).  gamma: EOS exponent.
    background_pressure: added to p (Morris 1997 / Adami 2013); 0 for free-surface flows.
    density: 'summation' (eq. (3)) or 'continuity' (eq. (4)).  shepard_every: re-initialise a
    continuity density by a Shepard filter every N steps (0: never).  delta: coefficient of the
    delta-SPH density diffusion of a continuity density (Molteni & Colagrossi 2009, with the
    hydrostatic correction of Fourtakas et al. 2019); 0.1 is usual, 0 turns it off.
    shifting: coefficient beta of the particle shifting of Lind et al. (2012) / Sun et al. (2017),
    dr_i = -beta h_i^2 grad C_i after each step (0: off); for flows without a free surface
    (periodic boxes, channels), where it keeps the particles from clumping (taylor_green: 0.5).
    energy: integrate the internal energy, eq. (7).  radvary: radii follow the density by eq. (8).
    alpha: h = alpha rad (eq. (1)).  kernel: 'cubic' (eq. (2)) or 'wendland'.
    h_pairing: how a pair of two smoothing lengths is formed (mixed radii only; one radius gives
    the same bits for each): 'mean' (h_ij = (h_i + h_j) / 2, eq. (1)), 'max' (h_ij =
    max(h_i, h_j), eq. (60)), 'kernel_average' (W_ij = (W(h_i) + W(h_j)) / 2, eq. (61)),
    'geometric' (sqrt(h_i h_j)) or 'harmonic' (2 h_i h_j / (h_i + h_j)), eq. (59).
    pressure_form: 'symmetric' (eq. (5), conserves momentum pair by pair), 'difference'
    (eq. (62): zero force from a uniform pressure at a resolution jump; momentum not conserved)
    or 'grad_h' (eq. (71): each particle's pressure through its own kernel,
    -(P_i grad W(h_i) + P_j grad W(h_j)); conserves momentum; needs h_pairing='kernel_average').
    gradient_correction: the kernel-gradient correction of Bonet & Lok (1999) in the symmetric
    pressure term, eqs. (77)-(79): each pair's grad_i W_ij times (L_i + L_j) / 2, L_i the
    inverse of the first-moment matrix M_i of eq. (65) (blended to the identity where M_i is
    near singular: a free surface); a linear pressure's gradient is then exact on a lattice
    (kappa grad p without it, eq. (57)). Conserves linear momentum, not angular, nor total
    energy pair by pair (eqs. (4), (7) keep the plain gradient); needs
    pressure_form='symmetric'; one process only (refused on MPI ranks).
    kernel_sum_correction: sweeps (0: off; 1-16) of the zeroth-order correction of the symmetric
    pressure term, eq. (81): each pair's grad_i W_ij plus (psi_i - psi_j) W_ij, psi chosen by that
    many Jacobi sweeps so that sum_j V_j (grad_i W_ij + (psi_i - psi_j) W_ij) -> 0 where the kernel
    is full: the force a uniform pressure leaves at a 1:2 jump falls to 0.43 of it after one
    sweep, 0.20 after four, and the pair force stays antisymmetric (linear momentum conserved;
    not angular, the force leaves x_ij).
    One more pass over the neighbours per sweep; needs pressure_form='symmetric' and no
    gradient_correction; one process only (refused on MPI ranks).
    av_alpha, av_beta: Monaghan (1992) artificial viscosity.  av_form: its form, 'monaghan1992'
    (mu_ij = h v.x / (r^2 + 0.01 h^2), eq. (27)) or 'signal' (the approach speed w_ij = v.x / r
    of Monaghan 1997, eq. (63)).  av_walls: what the artificial viscosity sees against a wall
    particle: 'full' (v_ij with the wall at rest, eq. (27)), 'normal' (only the part of v_ij
    along the wall's normal, eq. (69): no drag on fluid sliding along a wall; wall particles
    outside every add_wall_box have no normal and get the full form, which the pre-flight check
    warns of) or 'none' (fluid
    pairs only, eq. (70): walls act through their pressure, and the laminar viscosity where
    nu > 0).  conduction: coefficient alpha_u of Price's (2008) artificial
    thermal conductivity, eq. (64) (0: off; needs ``energy``).  nu: kinematic (laminar) viscosity of
    Morris (1997), 0 for none.  cfl: Courant number of the acoustic limit.  dt: fixed time step
    or None (adaptive).  t_end: default end time.
    """

    dim: int = 2
    name: str = "scene"
    domain: tuple | None = None
    periodic: tuple | None = None
    gravity: tuple | None = None
    rho0: float = 1000.0
    c0: float = 20.0
    eos: str = "tait"
    gamma: float = 7.0
    background_pressure: float = 0.0
    density: str = "continuity"
    shepard_every: int = 0
    delta: float = 0.0
    shifting: float = 0.0
    energy: bool = False
    radvary: bool = False
    alpha: float = 2.0
    kernel: str = "cubic"
    h_pairing: str = "mean"
    pressure_form: str = "symmetric"
    gradient_correction: bool = False
    kernel_sum_correction: int = 0
    av_alpha: float = 0.1
    av_beta: float = 0.0
    av_form: str = "monaghan1992"
    av_walls: str = "full"
    conduction: float = 0.0
    nu: float = 0.0
    cfl: float = 0.25
    dt: float | None = None
    t_end: float = 1.0
    description: str = ""
    # particles, filled by the helpers (not parameters)
    _parts: list = field(default_factory=list, repr=False)
    _wall_regions: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        self._check_fields()

    def _check_fields(self) -> None:
        """Every parameter by the typed rules of :mod:`taisph.values` (the same for Python
        keywords, TOML, ``--set`` and checkpoints): ``periodic="false"`` is refused, not true."""
        from . import values

        self.dim = values.scene_field("dim", self.dim, 3)
        for name in self.parameter_names():
            if name != "dim":
                setattr(self, name, values.scene_field(name, getattr(self, name), self.dim))

    # ------------------------------------------------------------------ parameters
    @classmethod
    def parameter_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls) if not f.name.startswith("_")]

    def parameters(self) -> dict:
        """The scene's parameters as a plain dict (JSON-able)."""
        out = {}
        for name in self.parameter_names():
            val = getattr(self, name)
            if isinstance(val, tuple):
                val = [list(v) if isinstance(v, tuple) else v for v in val]
            out[name] = val
        return out

    # ------------------------------------------------------------------ helpers
    def _vec(self, name, value, length=None) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
        n = self.dim if length is None else length
        if arr.size != n:
            raise bad(name, value, f"a sequence of {n} numbers (dim={self.dim})")
        if not np.all(np.isfinite(arr)):
            raise bad(name, value, "finite numbers")
        return arr

    @staticmethod
    def _positive(name, value):
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise bad(name, value, "a positive number") from None
        if not (math.isfinite(v) and v > 0):
            raise bad(name, value, "a positive, finite number")
        return v

    def _per_particle(self, name, value, x, width=1, default=None):
        """Evaluate a scalar/vector, an array or a callable f(x) into an (n, width) array."""
        n = len(x)
        if value is None:
            value = default
        if callable(value):
            value = value(x.copy())
        arr = np.asarray(value, dtype=np.float64)
        try:
            if arr.ndim == 0 or (width > 1 and arr.shape == (width,)):
                arr = np.broadcast_to(arr, (n, width) if width > 1 else (n,)).copy()
            arr = arr.reshape((n, width) if width > 1 else (n,))
        except ValueError:
            raise bad(name, f"array of shape {np.shape(value)}",
                      f"a number, a {width}-vector, an array of {n} rows, or f(x) returning one")
        return arr

    def _lattice(self, lo, hi, dx, label="a block", device=True):
        from .resources import check_lattice

        counts_f = np.rint((hi - lo) / dx)
        check_lattice(np.maximum(counts_f, 1), self.dim, label, dx,  # before numpy allocates
                      self.n_particles, device)
        counts = counts_f.astype(int)
        if np.any(counts < 1):
            raise bad("hi - lo", (hi - lo).tolist(), f"at least one spacing dx={dx} on every axis")
        axes = [lo[k] + (np.arange(counts[k]) + 0.5) * dx for k in range(self.dim)]
        grid = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grid], axis=1)

    def add_particles(self, x, *, dx=None, rad=None, m=None, v=None, rho=None, e=None, p=None,
                      kind="fluid", block=None):
        """Add particles at positions ``x`` (n, dim).

        Give ``dx`` (lattice spacing: rad and m follow from it) or ``rad`` (and optionally ``m``).
        ``v``, ``rho``, ``e`` may be numbers, arrays or callables f(x). With an ideal-gas EOS, ``p``
        may be given instead of ``e`` (e = p / ((gamma - 1) rho)).
        """
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise bad("x", f"array of shape {x.shape}", f"an (n, {self.dim}) array of positions")
        if kind not in KIND_NAMES:
            raise bad("kind", kind, f"one of {sorted(KIND_NAMES)}")
        n = len(x)
        if n == 0:
            raise bad("x", "no particles", "at least one particle per block")
        label = block or f"block {len(self._parts)}"
        rho_arr = self._per_particle(f"{label}.rho", rho, x, default=self.rho0)
        if dx is not None:
            dx = self._positive(f"{label}.dx", dx)
            rad_arr = np.full(n, radius_for_spacing(dx, self.dim))
        elif rad is not None:
            rad_arr = self._per_particle(f"{label}.rad", rad, x)
        else:
            raise TaisphError(f"{label}: give dx (lattice spacing) or rad (particle radius)")
        if m is None:
            # nominal density: rho0 for a stratified (callable) or default density, so that a
            # hydrostatic block keeps the one mass rho0 dx^d of its walls
            rho_nom = self.rho0 if (rho is None or callable(rho)) else rho_arr
            m_arr = rho_nom * volume_coefficient(self.dim) * rad_arr ** self.dim
            m_arr = np.broadcast_to(m_arr, (n,)).astype(np.float64).copy()
        else:
            m_arr = self._per_particle(f"{label}.m", m, x)
        v_arr = self._per_particle(f"{label}.v", v, x, width=self.dim, default=0.0) if self.dim > 1 \
            else self._per_particle(f"{label}.v", v, x, default=0.0).reshape(n, 1)
        if p is not None:
            if e is not None:
                raise TaisphError(f"{label}: give e or p, not both")
            p_arr = self._per_particle(f"{label}.p", p, x)
            e_arr = p_arr / ((self.gamma - 1.0) * rho_arr)
        else:
            e_arr = self._per_particle(f"{label}.e", e, x, default=0.0)
        self._parts.append(dict(x=x.copy(), v=v_arr, rho=rho_arr, m=m_arr, rad=rad_arr, e=e_arr,
                                kind=np.full(n, KIND_NAMES[kind], np.int32), label=label))
        return self

    def add_particles_from_file(self, path, *, dx=None, kind=None, block=None):
        """Add the particles of a file (``.npz``, ``.csv`` or ParaView ``.vtp``; see
        :mod:`taisph.io.particles` for the columns). Columns ``x, y[, z]`` and ``rad`` are
        required (``rad`` may be replaced by ``dx=``, the lattice spacing); ``v*``, ``rho``,
        ``m``, ``e``, ``p`` and ``kind`` are optional. A file with both fluid and wall
        particles becomes two blocks. A LAMMPS data file is refused with an explicit error."""
        from .io.particles import read_particles

        cols = read_particles(path, self.dim, need_rad=dx is None)
        label = block or str(path)
        kinds = cols.pop("kind", None)
        if kinds is not None and kind is not None:
            raise bad("kind", kind, f"None: the file {str(path)!r} has its own 'kind' column")
        if kinds is None:
            kinds = np.full(len(cols["x"]), KIND_NAMES[kind or "fluid"] if (kind or "fluid")
                            in KIND_NAMES else -1)
            if kind is not None and kind not in KIND_NAMES:
                raise bad("kind", kind, f"one of {sorted(KIND_NAMES)}")
        for name, code in KIND_NAMES.items():
            sel = kinds == code
            if not sel.any():
                continue
            kw = {k: cols[k][sel] for k in ("v", "rho", "m", "e", "p") if k in cols}
            if dx is None:
                kw["rad"] = cols["rad"][sel]
            else:
                kw["dx"] = dx
            sub = label if sel.all() else f"{label} ({name})"
            self.add_particles(cols["x"][sel], kind=name, block=sub, **kw)
        return self

    def add_block(self, lo, hi, dx, *, v=None, rho=None, e=None, p=None, m=None, kind="fluid",
                  where: Callable | None = None, block=None):
        """Fill the box [lo, hi] with a square lattice of spacing ``dx`` (cell-centred points).

        ``where(x) -> bool array`` keeps a subset (e.g. a disc). ``m``: masses (a number, an
        array or f(x); default eq. (47)).
        """
        dx = self._positive("dx", dx)
        lo, hi = self._vec("lo", lo), self._vec("hi", hi)
        x = self._lattice(lo, hi, dx, block or f"block {len(self._parts)}")
        if where is not None:
            keep = np.asarray(where(x), dtype=bool)
            x = x[keep]
        return self.add_particles(x, dx=dx, v=v, rho=rho, e=e, p=p, m=m, kind=kind, block=block)

    def add_sphere(self, center, radius, dx, **kw):
        """A disc (2-D), ball (3-D) or segment (1-D) of lattice particles."""
        c = self._vec("center", center)
        radius = self._positive("radius", radius)
        dx = self._positive("dx", dx)
        n = math.ceil(radius / dx)
        lo, hi = c - n * dx, c + n * dx
        return self.add_block(lo, hi, dx, where=lambda x: np.sum((x - c) ** 2, axis=1) < radius ** 2,
                              **kw)

    def add_wall_box(self, lo, hi, dx, *, layers=3, open_top=True, block="walls", m=None):
        """Walls of ``layers`` particle rows around the box [lo, hi] (its inside stays free).

        The wall lattice is aligned with a fluid lattice of spacing dx starting at ``lo``. With
        ``open_top`` the side at the top of the last axis has no wall. ``m``: the wall particles'
        masses (a number, an array or f(x); default rho0 dx^d, eq. (47)).
        """
        dx = self._positive("dx", dx)
        if int(layers) != layers or layers < 1:
            raise bad("layers", layers, "a positive integer (3 or more for cubic/Wendland support)")
        lo, hi = self._vec("lo", lo), self._vec("hi", hi)
        if np.any(hi <= lo):
            raise bad("hi", hi.tolist(), f"greater than lo={lo.tolist()} on every axis")
        t = layers * dx
        olo = lo - t
        ohi = hi + t
        if open_top:
            ohi[-1] = hi[-1]
        x = self._lattice(olo, ohi, dx, block, device=False)
        inside = np.all((x > lo) & (x < hi), axis=1)
        if open_top:
            inside = np.all((x[:, :-1] > lo[:-1]) & (x[:, :-1] < hi[:-1]), axis=1) & (x[:, -1] > lo[-1])
        x = x[~inside]
        self._wall_regions.append((olo, ohi, lo, hi, bool(open_top)))
        return self.add_particles(x, dx=dx, rho=self.rho0, m=m, kind="wall", block=block)

    # ------------------------------------------------------------------ assembled arrays
    @property
    def n_particles(self) -> int:
        return int(sum(len(p["x"]) for p in self._parts))

    def arrays(self) -> dict:
        """All particles as numpy arrays (in the order they were added; that order is ``id``)."""
        if not self._parts:
            raise TaisphError(f"scene {self.name!r} has no particles: add a block first")
        keys = ("x", "v", "rho", "m", "rad", "e", "kind")
        out = {k: np.concatenate([p[k] for p in self._parts]) for k in keys}
        out["id"] = np.arange(len(out["x"]), dtype=np.int32)
        return out

    def resolved_periodic(self) -> tuple:
        """``periodic`` as one bool per axis (all False when not given)."""
        if self.periodic is None:
            return (False,) * self.dim
        per = tuple(bool(b) for b in np.atleast_1d(self.periodic))
        if len(per) == 1 and self.dim > 1:
            per = per * self.dim
        return per

    def resolved_gravity(self) -> np.ndarray:
        """``gravity`` as a vector of ``dim`` components (zero when not given)."""
        if self.gravity is None:
            return np.zeros(self.dim)
        return self._vec("gravity", self.gravity)

    def resolved_domain(self, arrays=None, support=None) -> tuple[np.ndarray, np.ndarray]:
        """Domain box: the given one, or the particles' bounding box padded by 4 supports."""
        if self.domain is not None:
            try:
                lo, hi = self.domain
            except (TypeError, ValueError):
                raise bad("domain", self.domain, "a pair (lo, hi) of dim-vectors") from None
            lo, hi = self._vec("domain lo", lo), self._vec("domain hi", hi)
            if np.any(hi <= lo):
                raise bad("domain", self.domain, "hi > lo on every axis")
            return lo, hi
        a = arrays if arrays is not None else self.arrays()
        pad = 4.0 * (support if support is not None else max_support(self.alpha, a["rad"]))
        return a["x"].min(axis=0) - pad, a["x"].max(axis=0) + pad

    # ------------------------------------------------------------------ validation
    def validate(self) -> dict:
        """Check parameters and particles; return the assembled arrays. Raises TaisphError."""
        self._check_fields()  # fields may have been set after construction
        for name in ("rho0", "c0", "alpha", "cfl", "t_end", "gamma"):
            self._positive(name, getattr(self, name))
        if self.cfl > MAX_CFL:
            # measured on the 2-D dam break (tests/test_hard_cases.py): density within 1.2 % at
            # cfl 0.6, 3.6 % off at 0.7 and 29 % at 0.8, with no NaN to stop the run
            raise bad("cfl", self.cfl, f"a Courant number in (0, {MAX_CFL}] (0.25 is the default; "
                      "above 0.6 the leap-frog runs on with large density errors)")
        for name in ("av_alpha", "av_beta", "nu", "delta", "shifting", "conduction"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise bad(name, v, "a number >= 0")
        if not (isinstance(self.background_pressure, (int, float))
                and math.isfinite(self.background_pressure)):
            raise bad("background_pressure", self.background_pressure, "a finite number")
        if self.dt is not None:
            self._positive("dt", self.dt)
        if self.eos not in EOS_NAMES:
            raise bad("eos", self.eos, f"one of {list(EOS_NAMES)}")
        if self.density not in DENSITY_NAMES:
            raise bad("density", self.density, f"one of {list(DENSITY_NAMES)}")
        if self.kernel not in KERNEL_NAMES:
            raise bad("kernel", self.kernel, f"one of {list(KERNEL_NAMES)}")
        if int(self.shepard_every) != self.shepard_every or self.shepard_every < 0:
            raise bad("shepard_every", self.shepard_every, "an integer >= 0 (0: off)")
        if self.shepard_every and self.density != "continuity":
            raise bad("shepard_every", self.shepard_every, "0 unless density='continuity'")
        if self.delta and self.density != "continuity":
            raise bad("delta", self.delta, "0 unless density='continuity' (it diffuses drho/dt)")
        if self.shifting > 1.0:
            raise bad("shifting", self.shifting, "a coefficient in [0, 1] (0.1-0.5 is usual)")
        if self.av_form not in AV_FORMS:
            raise bad("av_form", self.av_form, f"one of {list(AV_FORMS)}")
        if self.pressure_form == "grad_h" and self.h_pairing != "kernel_average":
            raise bad("pressure_form", self.pressure_form, "'grad_h' only with "
                      "h_pairing='kernel_average' (it is written on the averaged kernel "
                      f"gradient; h_pairing is {self.h_pairing!r})")
        if self.pressure_form == "grad_h" and self.radvary:
            raise bad("pressure_form", self.pressure_form, "'grad_h' only with radvary=False "
                      "(eq. (71) is the fixed-h form, Omega = 1: radii that follow the density "
                      "need the Omega terms, which are not implemented)")
        if self.gradient_correction and self.pressure_form != "symmetric":
            raise bad("gradient_correction", self.gradient_correction, "False unless "
                      "pressure_form='symmetric' (eq. (78) corrects the symmetric pressure "
                      f"term; pressure_form is {self.pressure_form!r})")
        if self.kernel_sum_correction:
            k = self.kernel_sum_correction
            if self.pressure_form != "symmetric" or self.gradient_correction:
                raise bad("kernel_sum_correction", k, "0 unless pressure_form='symmetric' and "
                          "gradient_correction=False (eq. (81) corrects the plain symmetric "
                          f"term; pressure_form is {self.pressure_form!r}, gradient_correction "
                          f"{self.gradient_correction}; mixed_radius_rest turns it on by "
                          "default: --set kernel_sum_correction=0)")
        if self.conduction and not self.energy:
            raise bad("conduction", self.conduction, "0 unless energy=True (it conducts e)")
        if self.eos == "ideal_gas" and not self.energy:
            raise bad("energy", self.energy, "True with eos='ideal_gas' (p = (gamma-1) rho e)")
        if self.eos == "ideal_gas" and self.gamma <= 1.0:
            raise bad("gamma", self.gamma, "> 1 for an ideal gas")
        per = self.resolved_periodic()
        if len(per) != self.dim:
            raise bad("periodic", self.periodic, f"{self.dim} booleans, one per axis")
        if any(per) and self.domain is None:
            raise bad("domain", None, "a box (lo, hi) when an axis is periodic")
        self.resolved_gravity()
        a = self.arrays()
        n = len(a["x"])
        for key in ("x", "v", "rho", "m", "rad", "e"):
            bad_rows = ~np.all(np.isfinite(a[key].reshape(n, -1)), axis=1)
            if bad_rows.any():
                i = int(np.argmax(bad_rows))
                raise bad(key, f"{a[key][i]} (particle {i}, {self._label_of(i)})", "finite values")
        for key in ("rad", "rho", "m"):
            if np.any(a[key] <= 0):
                i = int(np.argmin(a[key]))
                raise bad(key, f"{a[key][i]} (particle {i}, {self._label_of(i)})", "> 0")
        if self.energy and np.any(a["e"][a["kind"] == FLUID] < 0):
            i = int(np.argmin(np.where(a["kind"] == FLUID, a["e"], np.inf)))
            raise bad("e", f"{a['e'][i]} (particle {i})", ">= 0 (internal energy)")
        if self.eos == "ideal_gas" and np.any(a["kind"] == WALL):
            raise TaisphError("walls with eos='ideal_gas' are not supported: use periodic axes or "
                              "a wider domain for gas scenes")
        if not np.any(a["kind"] == FLUID):
            raise TaisphError(f"scene {self.name!r} has no fluid particles")
        lo, hi = self.resolved_domain(a)
        outside = np.any((a["x"] < lo) | (a["x"] > hi), axis=1)
        if outside.any():
            i = int(np.argmax(outside))
            raise bad("x", f"{a['x'][i].tolist()} (particle {i}, {self._label_of(i)})",
                      f"inside the domain {lo.tolist()} .. {hi.tolist()}")
        fluid_x = a["x"][a["kind"] == FLUID]
        for olo, ohi, ilo, ihi, open_top in self._wall_regions:
            in_outer = np.all((fluid_x > olo) & (fluid_x < ohi), axis=1)
            in_inner = np.all((fluid_x >= ilo) & (fluid_x <= ihi), axis=1)
            if open_top:
                in_inner = np.all((fluid_x[:, :-1] >= ilo[:-1]) & (fluid_x[:, :-1] <= ihi[:-1]),
                                  axis=1) & (fluid_x[:, -1] >= ilo[-1])
            inside_wall = in_outer & ~in_inner
            if inside_wall.any():
                j = int(np.argmax(inside_wall))
                raise bad("x", f"{fluid_x[j].tolist()} (a fluid particle)",
                          f"outside the walls: the free inside is {ilo.tolist()} .. {ihi.tolist()}")
        return a

    def _label_of(self, i: int) -> str:
        k = 0
        for p in self._parts:
            if i < k + len(p["x"]):
                return p["label"]
            k += len(p["x"])
        return "?"

    def replace(self, **overrides) -> "Scene":
        """A copy with some parameters changed (particles kept)."""
        unknown = set(overrides) - set(self.parameter_names())
        if unknown:
            raise bad("parameter", sorted(unknown)[0], f"one of {self.parameter_names()}")
        new = dataclasses.replace(self, **overrides)
        new._parts = list(self._parts)
        new._wall_regions = list(self._wall_regions)
        return new


def hydrostatic_density(scene: Scene, surface: float, axis: int = -1) -> Callable:
    """rho(x) with the hydrostatic pressure p_b + rho0 |g| (surface - x_axis) through the inverse
    of the scene's EOS (eq. (48); the solver's own :meth:`density`, eq. (22), run in numpy)."""
    from .physics.eos import make_eos

    if scene.eos not in ("tait", "linear"):
        raise bad("eos", scene.eos, "'tait' or 'linear' for a hydrostatic density (a liquid)")
    eos = make_eos(scene.eos, scene.rho0, scene.c0, scene.gamma, scene.background_pressure)
    g = float(np.linalg.norm(scene.resolved_gravity()))

    def rho(x: np.ndarray) -> np.ndarray:
        return eos.numpy("density", scene.background_pressure
                         + scene.rho0 * g * (surface - x[:, axis]))

    return rho
