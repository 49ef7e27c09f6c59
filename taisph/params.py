"""Frozen solver parameters, derived once from a validated :class:`taisph.Scene`."""
from __future__ import annotations

from dataclasses import dataclass

from .scene import Scene, volume_coefficient


@dataclass(frozen=True)
class SolverParams:
    dim: int
    alpha: float  # h = alpha rad, eq. (1)
    kernel: str
    eos: str
    rho0: float
    c0: float
    gamma: float
    background_pressure: float
    density: str  # 'summation' (eq. 3) or 'continuity' (eq. 4)
    shepard_every: int
    delta: float  # delta-SPH coefficient (continuity only)
    shifting: float  # particle-shifting coefficient (Lind et al. 2012), 0: off
    energy: bool  # eq. (7)
    radvary: bool  # eq. (8) each step
    av_alpha: float
    av_beta: float
    av_form: str  # 'monaghan1992' (eq. 27) or 'signal' (eq. 63)
    conduction: float  # alpha_u of the artificial conductivity, eq. (64); 0: off
    nu: float
    gravity: tuple
    periodic: tuple
    cfl: float
    dt: float | None
    has_walls: bool
    volume_coefficient: float
    # the wall regions of Scene.add_wall_box / add_plate, (outer lo, outer hi, inner lo, inner
    # hi), dim components each: they give each wall particle its normal (eq. (33))
    wall_boxes: tuple = ()
    h_pairing: str = "mean"  # eqs. (1), (59)-(61)
    pressure_form: str = "symmetric"  # eq. (5), (62) or (71)
    gradient_correction: bool = False  # eqs. (77)-(79), the symmetric pressure only
    kernel_sum_correction: int = 0  # sweeps of eq. (81), the symmetric pressure only
    av_walls: str = "full"  # Pi_ij against a wall particle: eq. (27), (69) or (70)

    @property
    def continuity(self) -> bool:
        return self.density == "continuity"

    @property
    def artificial_viscosity(self) -> bool:
        return self.av_alpha > 0 or self.av_beta > 0

    @classmethod
    def from_scene(cls, scene: Scene, has_walls: bool) -> "SolverParams":
        return cls(
            dim=scene.dim, alpha=float(scene.alpha), kernel=scene.kernel, eos=scene.eos,
            rho0=float(scene.rho0), c0=float(scene.c0), gamma=float(scene.gamma),
            background_pressure=float(scene.background_pressure), density=scene.density,
            shepard_every=int(scene.shepard_every), delta=float(scene.delta),
            shifting=float(scene.shifting), energy=bool(scene.energy),
            radvary=bool(scene.radvary), av_alpha=float(scene.av_alpha),
            av_beta=float(scene.av_beta), av_form=scene.av_form,
            conduction=float(scene.conduction), nu=float(scene.nu),
            gravity=tuple(float(g) for g in scene.resolved_gravity()),
            periodic=scene.resolved_periodic(), cfl=float(scene.cfl),
            dt=None if scene.dt is None else float(scene.dt), has_walls=has_walls,
            volume_coefficient=volume_coefficient(scene.dim),
            wall_boxes=_wall_boxes(scene) if has_walls else (),
            h_pairing=scene.h_pairing, pressure_form=scene.pressure_form,
            av_walls=scene.av_walls, gradient_correction=bool(scene.gradient_correction),
            kernel_sum_correction=int(scene.kernel_sum_correction))


def _wall_boxes(scene) -> tuple:
    """The scene's wall regions as tuples of floats (compile-time constants of the wall pass)."""
    return tuple(tuple(tuple(float(c) for c in v) for v in (olo, ohi, ilo, ihi))
                 for olo, ohi, ilo, ihi, _open_top in scene._wall_regions)
