"""The scheme's scalar constants that need no new code, read at run time (issue 16, cheap reruns).

They live in one small field (:attr:`taisph.scheme.WCSPH.rt`) that the kernels read, so a rerun
with another av_alpha, av_beta, nu, delta, c0, rho0, gravity, background pressure, shifting
or conduction coefficient reuses the compiled kernels (:meth:`taisph.Simulation.reset`).
Which terms are compiled in stays a compile-time choice (nu > 0 or 0, artificial viscosity on
or off and its form, delta-SPH on or off, shifting on or off, conduction on or off), and so do
the Tait exponent gamma and the smoothing ratio alpha.

Each *derived* constant is computed here in Python (f64) exactly as the compile-time code
computed it (e.g. c0 * c0, then cast once to the run's precision), and the kernels keep the
old arithmetic order, so the results are the same bit for bit as with the constants compiled
in.
"""

import sys

import taichi as ti

NAMES = ("rho0", "c0", "c02", "pb", "tait_b", "rho_floor", "gm1", "ggm1", "neg_av_alpha",
         "av_beta", "nu", "two_delta", "rho0_over_c02", "neg_shifting", "g0", "g1", "g2",
         "conduction")
INDEX = {name: k for k, name in enumerate(NAMES)}
GRAVITY = ("g0", "g1", "g2")  # the components of g by axis
GRAVITY_INDEX = tuple(INDEX[g] for g in GRAVITY)


def values(rho0, c0, gamma, pb, av_alpha=0.0, av_beta=0.0, nu=0.0, delta=0.0, shifting=0.0,
           gravity=(), conduction=0.0) -> dict:
    """name -> Python float of every runtime constant (the order of operations of the former
    compile-time expressions: c0 * c0; rho0 c0**2 / gamma (Tait's B); gamma (gamma - 1))."""
    rho0, c0, gamma, pb = float(rho0), float(c0), float(gamma), float(pb)
    g = [float(v) for v in gravity] + [0.0] * (3 - len(gravity))
    return {
        "rho0": rho0, "c0": c0, "c02": c0 * c0, "pb": pb,
        "tait_b": rho0 * c0 ** 2 / gamma if gamma != 0 else 0.0,
        "rho_floor": 1e-3 * rho0, "gm1": gamma - 1.0, "ggm1": gamma * (gamma - 1.0),
        "neg_av_alpha": -float(av_alpha), "av_beta": float(av_beta), "nu": float(nu),
        "two_delta": 2.0 * float(delta),
        "rho0_over_c02": rho0 / (c0 * c0) if c0 != 0 else 0.0,
        "neg_shifting": -float(shifting), "g0": g[0], "g1": g[1], "g2": g[2],
        "conduction": float(conduction)}


def from_params(prm) -> dict:
    """The runtime constants of :class:`taisph.params.SolverParams` (delta only with a
    continuity density, as the scheme uses it)."""
    return values(prm.rho0, prm.c0, prm.gamma, prm.background_pressure, prm.av_alpha,
                  prm.av_beta, prm.nu, prm.delta if prm.continuity else 0.0, prm.shifting,
                  prm.gravity, prm.conduction if prm.energy else 0.0)


# While a kernel is compiled: the local vector that :meth:`RuntimeConstants.load_constants`
# read for a field, which ``const`` then returns entries of (a compile-time note).
_LOADED: dict = {}


def _compiling():
    """The front end's context of the kernel being compiled: a new Python object each
    compilation, held by its note, so never reused while noted (the C++ kernel's wrapper is
    not such a key: after a compilation that raised, pybind hands the next kernel at the freed
    address the same wrapper). None outside Taichi's front end, or where it was not found: then
    nothing is noted and ``const`` reads the field."""
    f = sys._getframe(1)
    while f is not None:
        if f.f_code.co_name == "taichi_ast_generator":  # Taichi's own name, which its warnings use
            return f.f_locals.get("ctx")
        f = f.f_back
    return None


def _has_loaded(field) -> bool:
    got = _LOADED.get(id(field))
    return got is not None and got[0] is _compiling()  # (a note's owner is never None)


def _loaded(field) -> tuple:
    return (_LOADED[id(field)][1],)  # a tuple: what ti.static lets through


def _note(field, values) -> None:
    now = _compiling()
    for key in [key for key, (owner, _) in _LOADED.items() if owner is not now]:
        del _LOADED[key]  # left by a compilation that raised between load and forget
    if values is None or now is None:
        _LOADED.pop(id(field), None)
    else:
        _LOADED[id(field)] = (now, values)


def forget_all() -> None:
    """Drop every note (called where no kernel is being compiled: a new Simulation's start)."""
    _LOADED.clear()


class RuntimeConstants:
    """Mixin: :meth:`const` gives a constant by name inside a ``ti.func``: the bound field's
    entry (``rt``, read at run time) or, unbound, the Python float (compiled in).

    A loop body that evaluates pairs reads the field once per particle (or block of lanes),
    not once per pair: ``s.load_constants()`` at its top and ``s.forget_constants()`` at its
    end, and every ``const`` between them (of any object bound to the same field: the scheme,
    its EOS) returns an entry of the loaded vector. The values are the same, so are the
    results. (LLVM cannot hoist a field's read out of a loop that also stores into fields:
    they share one buffer. docs/performance.md measures what the per-pair reads cost.)"""

    rt = None  # the field of the NAMES, once bound
    rt_host: dict = {}

    def rt_bound(self) -> bool:
        return self.rt is not None

    @ti.func
    def const(self, name: ti.template()):
        if ti.static(self.rt_bound()):
            if ti.static(_has_loaded(self.rt)):
                return ti.static(_loaded(self.rt))[0][INDEX[name]]
            else:
                return self.rt[INDEX[name]]
        else:
            return ti.cast(self.rt_host[name], float)

    @ti.func
    def load_constants(self):
        """Read every runtime constant once into a local vector of the calling block, which
        ``const`` (of this field) returns entries of until :meth:`forget_constants`, called in
        the same block; nothing while the constants are compiled in."""
        if ti.static(self.rt_bound()):
            k = ti.Vector.zero(float, ti.static(len(NAMES)))
            for q in ti.static(range(len(NAMES))):
                k[q] = self.rt[q]
            ti.static(_note(self.rt, k))

    @ti.func
    def forget_constants(self):
        if ti.static(self.rt_bound()):
            ti.static(_note(self.rt, None))
