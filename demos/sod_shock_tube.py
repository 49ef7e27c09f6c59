"""Sod shock tube: a 1-D ideal-gas Riemann problem with the energy equation and variable radius.

Shows: density, velocity, pressure and internal energy at t = 0.2 beside the exact solution
(sod_rho.png, sod_u.png, sod_p.png, sod_e.png), and the particle radii growing into the
rarefied gas; prints the density L1 error on [-0.5, 0.5]. A periodic doubled tube, each half a
lattice, the right 4.98 times coarser (one spacing once the waves have passed, so the masses
differ by 1.6; see taisph.scenes.sod_shock_tube).
Reference: Sod (1978), J. Comput. Phys. 27, 1-31; exact solution after Toro (2009), ch. 4.
Runtime (2 shared, loaded CPU cores, f64): full ~6 s (450 particles, 357 steps); --smoke ~5 s.
"""
import numpy as np

import taisph
from taisph.scenes.reference import sod_exact
from _common import build, Timer, check_finite, line_plot, parse_args, report


def main(argv=None):
    args = parse_args("sod_shock_tube", __doc__, argv)
    scene = build("sod_shock_tube", args, dict(n=100, t_end=0.05))
    with Timer() as tm:
        sim = taisph.Simulation(scene, arch=args.arch, precision=args.precision)
        sim.run()
    check_finite(sim)
    snap = sim.snapshot()
    x = snap["x"][:, 0]
    c = np.abs(x) <= 0.5
    xx = np.linspace(-0.5, 0.5, 1001)
    ex = sod_exact(xx, sim.t)
    values = {"rho": snap["rho"], "u": snap["v"][:, 0], "p": snap["p"], "e": snap["e"]}
    for key, val in values.items():
        line_plot(args.out / f"sod_{key}.png", [("SPH", x[c], val[c], "dots"),
                                                ("exact", xx, ex[key], "line")],
                  title=f"Sod shock tube, t = {sim.t:.3g}", xlabel="x", ylabel=key)
    line_plot(args.out / "sod_rad.png", [("particle radius", x[c], snap["rad"][c], "dots")],
              title="radius follows density (eq. 8)", xlabel="x", ylabel="rad")
    ex_p = sod_exact(x[c], sim.t)
    dxi = snap["m"][c] / snap["rho"][c]
    figures = {f"{k}_L1": float(np.sum(np.abs(values[k][c] - ex_p[k]) * dxi)) for k in values}
    report(args, "sod_shock_tube", sim, tm.seconds, figures)


if __name__ == "__main__":
    main()
