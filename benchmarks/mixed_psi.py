"""A candidate for issue 15's mixed-radius drift, in numpy, at t = 0 only (not in the scheme):
the antisymmetric pair gradient g~_ij = grad_i W_ij + (psi_i - psi_j) W_ij (still antisymmetric in
i, j, so eq. (5)'s pair forces would keep momentum), with psi_i chosen so that the kernel sum
S~_i = sum_j V_j g~_ij vanishes: Jacobi sweeps psi <- psi - b_i S~_i / sum_j V_j W_ij, b_i = 1 where
the kernel is full (sum_j V_j W_ij >= 0.95), 0 at the free surface (below 0.9), a ramp between;
wall particles keep psi = 0 (third argument 1: they take it too). Prints the largest |S~_i| h_i by
region of the mixed_radius_rest tank (pair h as the run's mean) after each sweep.

python benchmarks/mixed_psi.py DX RELAX_SWEEPS [WALLS]   e.g. 0.025 0
"""
import numpy as np, sys
import taisph
from taisph.kernels import SUPPORT, make_kernel
from taisph.scenes.relax import _pairs
from taisph.scheme import pair_h_numpy
dx = float(sys.argv[1]) if len(sys.argv) > 1 else 0.025
relax = int(sys.argv[2]) if len(sys.argv) > 2 else 0
sc = taisph.scenes.mixed_radius_rest(dx=dx, relax=relax, grade=0.0)  # the sharp jump
arr = sc.validate()
x, rad, m, rho, kind = arr["x"], arr["rad"], arr["m"], arr["rho"], arr["kind"]
K = make_kernel(sc.kernel, 2)
h = sc.alpha * rad
i, j = _pairs(x, SUPPORT * h.max() * 1.01)
hij = pair_h_numpy("mean", h[i], h[j])
d = x[i] - x[j]; r = np.linalg.norm(d, axis=1)
keep = r < SUPPORT * hij
i, j, d, hij = i[keep], j[keep], d[keep], hij[keep]
gw = K.grad_w_numpy(d, hij)
w = K.w_numpy(np.linalg.norm(d, axis=1), hij)
V = m / rho
f = kind == 0
def S_of(psi):
    g = gw + (psi[i] - psi[j]) * w[:, None]
    s = np.zeros_like(x); np.add.at(s, i, V[j][:, None] * g); return s
ksum = np.zeros(len(x)); np.add.at(ksum, i, V[j] * w); ksum += V * K.w_numpy(np.zeros(len(x)), h)
print("kernel sum fluid: min", ksum[f].min(), "median", np.median(ksum[f]))
interface = f & (np.abs(x[:, 0] - 0.5) < 4 * dx) & (x[:, 1] < 1 - 6 * dx) & (x[:, 1] > 6 * dx)
interior = f & (np.abs(x[:, 0] - 0.5) > 8 * dx) & (x[:, 1] < 1 - 8 * dx) & (x[:, 1] > 8 * dx) & (x[:, 0] > 8*dx) & (x[:, 0] < 1 - 8*dx)
surf = f & (x[:, 1] > 1 - 3 * dx)
psi = np.zeros_like(x)
blend = np.clip((ksum - 0.9) / 0.05, 0, 1) * 1.0
blend[~f] = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0  # walls: 0 = psi stays 0 on walls
def largest(sel, S):
    return f"{(np.linalg.norm(S[sel], axis=1) * h[sel]).max():.4f}" if sel.any() else "-"


for it in range(8):
    S = S_of(psi)
    print(f"sweep {it}: |S|h max interface {largest(interface, S)} | interior {largest(interior, S)} "
          f"| surface {largest(surf, S)} | walls {largest(~f, S)}")
    psi = psi - blend[:, None] * S / ksum[:, None]
