"""Mixed-radius tank at rest (issue 15), t = 0 in numpy: the first-moment matrix M_i (eq. (65),
(77)) and the kernel sum S_i (eq. (81)) of the fluid at mid depth (0.3 < y < 0.7), column by
column across the jump, for the scene as built (graded radii), the sharp jump and the graded
lattice of benchmarks/mixed_graded_lattice.py.

python benchmarks/mixed_moments.py --dx 0.025

A column whose M_yy exceeds its neighbours' holds its weight with a weaker pressure gradient
(the symmetric form (5) at rest: -(1/rho) M_yy dp/dy = g), so the water columns cannot all be
at rest with one surface.
"""
import argparse

import numpy as np

import taisph
from taisph.kernels import grad_w
from taisph.scene import FLUID


def moments(scene):
    a = scene.validate()
    x, kind = a["x"], a["kind"]
    h = scene.alpha * a["rad"]
    vol = a["m"] / a["rho"]
    rows = []
    for i in np.nonzero(kind == FLUID)[0]:
        d = x[i] - x
        hij = 0.5 * (h[i] + h)
        r = np.linalg.norm(d, axis=1)
        sel = (r > 0) & (r < 2.0 * hij)
        g = grad_w(d[sel], hij[sel], scene.dim, scene.kernel)
        m = np.einsum("j,ja,jb->ab", vol[sel], -d[sel], g)
        s = (vol[sel, None] * g).sum(0) * h[i]
        rows.append((x[i, 0], x[i, -1], m[0, 0], m[-1, -1], s[0]))
    return np.array(rows)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.025)
    a = ap.parse_args()
    from mixed_graded_lattice import build

    scenes = {"graded radii (the scene's default)": taisph.scenes.mixed_radius_rest(dx=a.dx),
              "sharp jump (grade=0)": taisph.scenes.mixed_radius_rest(dx=a.dx, grade=0.0),
              "graded lattice": build(a.dx)}
    for name, scene in scenes.items():
        o = moments(scene)
        mid = (o[:, 1] > 0.3) & (o[:, 1] < 0.7)
        print(name)
        edges = np.arange(0.25, 0.7501, 2 * a.dx)
        for lo, hi in zip(edges[:-1], edges[1:]):
            c = mid & (o[:, 0] >= lo) & (o[:, 0] < hi)
            if c.any():
                print(f"  x {lo:.3f}-{hi:.3f}  M_xx {o[c, 2].mean():.4f}  M_yy {o[c, 3].mean():.4f}"
                      f"  S_x h {o[c, 4].mean():+.4f}")


if __name__ == "__main__":
    main()
