"""The pair terms of the right-hand side, each written once (docs/equations.md).

A pair term is a small object whose ``pair(s, P)`` is a ``ti.func`` of the pair's quantities
``P`` (a :class:`Pair`) and the scheme ``s`` (its compile-time parameters, and
``s.const(name)``: the runtime constants of :mod:`taisph.physics.constants`). The same source
serves

* the row-by-row pass (``P``'s values are scalars),
* the pass that evaluates each fluid pair once, ``L`` pairs at a time (``P``'s values are
  vectors of ``L`` lanes, which LLVM packs into SIMD instructions),
* the watchdog's diagnosis, which asks each term for its share of particle i's acceleration.

So a term is written with arithmetic, :func:`dot` over component lists and ``ti.select`` for its
branches (never ``if`` on a value). Vectors (x_ij, v_ij, grad W_ij) are Python lists of their
components.

``pair`` returns a dict whose keys are

* ``"grad"``: a coefficient G_ij (symmetric in i, j) of the pair force G_ij grad_i W_ij;
* ``"force"``: a vector (a list of components) added to the pair force, antisymmetric in i, j;
* any other name: a scalar the term stores for its :meth:`gather`; its parity (+1 symmetric, -1
  antisymmetric under (i, j) -> (j, i)) is declared in ``parity``.

The pair force is F_ij = (sum of the terms' G_ij) grad_i W_ij + (sum of their vectors), and the
row sums a_i += m_j F_ij (eq. 5). ``gather(s, acc, j, T)`` adds a term's stored scalars ``T``
(read back with the sign of their parity when the pair was stored from j's side) to the row's
accumulators ``acc`` (``acc.drho``, ``acc.de``, ...). ``stores``: the names :meth:`gather` reads
(they are the slots kept per pair when each pair is evaluated once).

A term of one's own (a lab exercise, :func:`taisph.Simulation`'s ``terms=``) follows the same
protocol; see ``demos/own_pair_term.py``.
"""

import taichi as ti

from .constants import GRAVITY


class Pair:
    """The quantities of one pair (i, j), or of a lane of pairs: ``x`` (x_ij = x_i - x_j, a
    list), ``r``, ``h`` (h_ij, eq. 1 and the pair mean), ``gw`` (grad_i W_ij, a list), ``v``
    (v_ij, a list), ``vv`` (the velocity difference the laminar viscosity sees: v_i - v_w for a
    no-slip wall, Adami et al. 2012, else v_ij), ``va`` (the one the artificial viscosity sees:
    v_ij, or against a wall its normal part or zero, ``Scene.av_walls``, eqs. (69), (70)),
    ``gd`` (the half difference of the own-kernel gradients, eq. (71), a list; None unless
    the grad-h form asks for it), ``rho_i``, ``rho_j``, ``P_i``, ``P_j`` (p / rho^2),
    ``c_i``, ``c_j`` (sound speeds, where the EOS's are local), ``inv_d`` = 1 / (r^2 + 0.01
    h_ij^2), ``vdotg`` = v_ij . grad_i W_ij, ``xdotg`` = x_ij . grad_i W_ij, ``vdotgd`` = v_ij .
    gd_ij (None unless the grad-h form gives ``gd``), ``m_i``, ``m_j``,
    ``e_i``, ``e_j`` (specific internal energies; 0 without the energy equation), ``L_i``,
    ``L_j`` (the gradient correction's matrices of eq. (79) as lists of rows; empty lists
    without ``Scene.gradient_correction``; a wall j has the fluid's), ``psi_i``, ``psi_j`` and
    ``w`` (eq. (81)'s vectors as lists, and [W_ij]; empty lists without
    ``Scene.kernel_sum_correction``; a wall j's psi is 0).
    Built at compile time; its attributes are Taichi values."""

    _data_oriented = True  # passed through ti.func returns as it is
    _is_taichi_function = False  # built inside ti.func s (the AST transformer calls it as is)

    def __init__(self, **values):
        self.__dict__.update(values)


def dot(a, b):
    """a . b for vectors given as lists of components (scalars or lane vectors), summed in the
    order of ``ti.Vector.dot``."""
    s = a[0] * b[0]
    for k in range(1, len(a)):
        s = s + a[k] * b[k]
    return s


dot._is_taichi_function = False


def _named(names, values, out):
    """``out`` with names[k] -> values[k] added (a pair term's stored components)."""
    out = dict(out)
    out.update(zip(names, values))
    return out


_named._is_taichi_function = False


class PairTerm:
    """Base of the pair terms: no force, nothing stored."""

    name = "term"
    parity = {}  # stored scalar -> +1 (symmetric) or -1 (antisymmetric)
    stores = ()  # the names gather() reads
    adds_force = True  # pair() gives "grad" or "force" (a share of eq. 5 for the diagnosis)

    def enabled(self, s) -> bool:
        return True

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        return {}

    @ti.func
    def gather(self, s: ti.template(), acc: ti.template(), j, T: ti.template()):
        pass


@ti.data_oriented
class SymmetricPressure(PairTerm):
    """The pressure gradient of eqs. (5), (23): G_ij = -(p_i / rho_i^2 + p_j / rho_j^2) (Monaghan 1992,
    the symmetric form, which conserves momentum pair by pair)."""

    name = "pressure"

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        return {"grad": -(P.P_i + P.P_j)}


@ti.data_oriented
class CorrectedPressure(PairTerm):
    """The symmetric pressure gradient with the kernel-gradient correction of Bonet & Lok (1999),
    eq. (78): F_ij = -(P_i + P_j) Lbar_ij grad_i W_ij, Lbar_ij = (L_i + L_j) / 2, L_i = M_i^-1
    of eq. (77) (guarded, eq. (79)). Lbar_ij is symmetric in i, j and grad_i W_ij antisymmetric,
    so the pair force is antisymmetric: linear momentum is conserved pair by pair; the force no
    longer lies along x_ij, so angular momentum is not. ``Scene.gradient_correction``."""

    name = "pressure"

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        g = -(P.P_i + P.P_j)
        return {"force": [g * lbar_grad(P, a) for a in ti.static(range(s.dim))]}


@ti.data_oriented
class KernelSumPressure(PairTerm):
    """The symmetric pressure gradient with the zeroth-order correction of eq. (81):
    F_ij = -(P_i + P_j) (grad_i W_ij + (psi_i - psi_j) W_ij), psi from the sweeps that drive
    sum_j V_j (grad_i W_ij + (psi_i - psi_j) W_ij) towards 0 where the kernel is full. The added
    vector is antisymmetric in i, j (W_ij symmetric), so linear momentum is conserved pair by
    pair; it does not lie along x_ij, so angular momentum is not. ``Scene.kernel_sum_correction``."""

    name = "pressure"

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        g = -(P.P_i + P.P_j)
        return {"grad": g, "force": [g * (P.psi_i[a] - P.psi_j[a]) * P.w[0]
                                     for a in ti.static(range(s.dim))]}


def lbar_grad(P, a):
    """Component a of Lbar_ij grad_i W_ij, Lbar_ij = (L_i + L_j) / 2 (eq. (78)), summed over b
    in order (the same arithmetic on scalars and on lanes)."""
    out = 0.5 * (P.L_i[a][0] + P.L_j[a][0]) * P.gw[0]
    for b in range(1, len(P.gw)):
        out = out + 0.5 * (P.L_i[a][b] + P.L_j[a][b]) * P.gw[b]
    return out


lbar_grad._is_taichi_function = False


@ti.data_oriented
class DifferencePressure(PairTerm):
    """The difference form of the pressure gradient, eq. (62) (Monaghan 1992; Price 2012,
    eq. (3.29) family): a_i = -(1 / rho_i) sum_j V_j (p_j - p_i) grad_i W_ij, V_j = m_j / rho_j.
    A uniform pressure gives no force even where sum_j V_j grad_i W_ij != 0 (a resolution jump,
    a free surface). Written as the symmetric G_ij = -(p_i + p_j) / (rho_i rho_j) and the
    one-sided remainder 2 p_i / rho_i V_j grad_i W_ij, kept per pair as the components of
    grad_i W_ij (antisymmetric) and added in :meth:`gather`. The remainder is not antisymmetric:
    total momentum is NOT conserved (tests/test_conservation.py measures it)."""

    name = "pressure"

    def __init__(self, s):
        self.gw_names = tuple(f"gw{k}" for k in range(s.dim))
        self.parity = {n: -1 for n in self.gw_names}
        self.stores = self.gw_names

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        # p / rho^2 times rho_i / rho_j: p_i / (rho_i rho_j)
        g = -(P.P_i * P.rho_i / P.rho_j + P.P_j * P.rho_j / P.rho_i)
        return _named(self.gw_names, P.gw, {"grad": g})

    @ti.func
    def gather(self, s: ti.template(), acc: ti.template(), j, T: ti.template()):
        c = 2.0 * acc.P_i * acc.rho_i * s.m_of(j) / s.rho[j]
        for k in ti.static(range(s.dim)):
            acc.a[k] += c * T[self.gw_names[k]]


@ti.data_oriented
class GradHPressure(PairTerm):
    """The pressure gradient in its grad-h form with fixed smoothing lengths, eq. (71)
    (Springel & Hernquist 2002; Price 2012, eq. (3.41) family with Omega = 1: h_i = alpha rad_i
    does not follow the density): F_ij = -(P_i grad W(x_ij, h_i) + P_j grad W(x_ij, h_j)),
    P = p / rho^2. Each particle's pressure acts through its own kernel. Written on the
    kernel-averaged gradient (eq. (61), P.gw) and its half difference P.gd (symmetric in i, j):
    G_ij = -(P_i + P_j) and the vector -(P_i - P_j) gd_ij (antisymmetric), so total linear and
    angular momentum are conserved pair by pair (the force lies along x_ij)."""

    name = "pressure"

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        dP = P.P_i - P.P_j
        return {"grad": -(P.P_i + P.P_j), "force": [-dP * P.gd[k] for k in ti.static(range(s.dim))]}


@ti.data_oriented
class MonaghanViscosity(PairTerm):
    """Artificial viscosity of eq. (5) (Monaghan 1992; eqs. (25)-(27) of docs/equations.md):
    G_ij = -Pi_ij, Pi_ij = (-alpha c_ij mu_ij + beta mu_ij^2) / rho_ij for approaching pairs
    (v_ij . x_ij < 0), else 0; mu_ij = h_ij v_ij . x_ij / (r^2 + 0.01 h_ij^2), c_ij: c0 for a
    liquid, the pair mean of the local sound speeds for a gas; rho_ij the pair mean. v_ij is the
    pair's ``va``: against a wall particle its normal part (eq. (69)) or zero (eq. (70)) when the
    scene asks (``Scene.av_walls``). Stores Pi_ij (symmetric) for the heating of eq. (7)."""

    name = "artificial_viscosity"
    parity = {"pi": 1}

    def enabled(self, s):
        return s.av and s.av_form == "monaghan1992"

    @ti.func
    def approach(self, P: ti.template(), vx):
        """The approach measure q_ij of Pi_ij: mu_ij = h_ij v_ij . x_ij / (r^2 + 0.01 h_ij^2)."""
        return P.h * vx * P.inv_d

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        c_ij = (0.5 * (P.c_i + P.c_j) if ti.static(s.eos.av_sound_speed == "local")
                else ti.cast(s.const("c0"), float))
        vx = dot(P.va, P.x)
        q = self.approach(P, vx)
        rho_m = 0.5 * (P.rho_i + P.rho_j)
        pi_ij = ti.select(vx < 0.0, (s.const("neg_av_alpha") * c_ij * q
                                     + s.const("av_beta") * q * q) / rho_m,
                          0.0 * vx)
        return {"grad": -pi_ij, "pi": pi_ij}


@ti.data_oriented
class SignalViscosity(MonaghanViscosity):
    """Artificial viscosity in its signal-velocity form (Monaghan 1997; Price 2012, section 4),
    eq. (63) of docs/equations.md: G_ij = -Pi_ij, Pi_ij = (-alpha c_ij w_ij + beta w_ij^2) /
    rho_ij for approaching pairs (w_ij < 0), else 0, with w_ij = v_ij . x_ij / r_ij (the
    approach speed along the line of centres, where eq. (25)'s mu_ij has h_ij v_ij . x_ij /
    (r^2 + 0.01 h_ij^2)); c_ij and rho_ij as in eq. (26). Pi_ij = -(v_sig / 2) w_ij / rho_ij with
    the signal speed v_sig = 2 alpha c_ij - 2 beta w_ij. Stores Pi_ij (symmetric) for the
    heating of eq. (7). Selected by ``Scene.av_form = "signal"``."""

    def enabled(self, s):
        return s.av and s.av_form == "signal"

    @ti.func
    def approach(self, P: ti.template(), vx):
        """q_ij = w_ij = v_ij . x_ij / r_ij (Pi_ij otherwise as eq. (27))."""
        return vx * ti.select(P.r > 0.0, 1.0 / P.r, 0.0 * P.r)


@ti.data_oriented
class PriceConduction(PairTerm):
    """Artificial thermal conductivity (Price 2008; eq. (64) of
    docs/equations.md): de_i/dt += sum_j m_j C_ij,
    C_ij = alpha_u v_u (e_i - e_j) / rho_ij (x_ij . grad_i W_ij) / r_ij,
    v_u = sqrt(|p_i - p_j| / rho_ij) (Price's signal speed: it acts where the pressure jumps, the
    "blip" at a contact discontinuity, and vanishes where p is smooth), rho_ij the pair mean,
    alpha_u = ``Scene.conduction``. x_ij . grad_i W_ij <= 0, so heat flows from the hotter
    particle to the colder one; C_ij is antisymmetric in (i, j), so sum_i m_i de_i gains
    nothing from it (total energy is conserved pair by pair)."""

    name = "artificial_conduction"
    adds_force = False
    parity = {"cond": -1}
    stores = ("cond",)

    def enabled(self, s):
        return s.conduction

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        rho_m = 0.5 * (P.rho_i + P.rho_j)
        dp = P.P_i * P.rho_i * P.rho_i - P.P_j * P.rho_j * P.rho_j  # p_i - p_j
        v_u = ti.sqrt(ti.abs(dp) / rho_m)
        inv_r = ti.select(P.r > 0.0, 1.0 / P.r, 0.0 * P.r)
        return {"cond": s.const("conduction") * v_u * (P.e_i - P.e_j) / rho_m * P.xdotg * inv_r}

    @ti.func
    def gather(self, s: ti.template(), acc: ti.template(), j, T: ti.template()):
        acc.de += s.m_of(j) * T["cond"]


@ti.data_oriented
class MorrisViscosity(PairTerm):
    """Laminar viscosity (Morris, Fox & Zhu 1997; eq. (29) of docs/equations.md):
    F_ij += K_ij vv_ij, K_ij = nu (rho_i + rho_j) / (rho_i rho_j) x_ij . grad W_ij / (r^2 +
    0.01 h_ij^2) (mu = rho nu; K_ij <= 0 damps relative motion). Stores K_ij |vv_ij|^2
    (symmetric) for the heating of eq. (7)."""

    name = "laminar_viscosity"
    parity = {"kvv": 1}

    def enabled(self, s):
        return s.viscous

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        k_ij = s.const("nu") * (P.rho_i + P.rho_j) / (P.rho_i * P.rho_j) * P.xdotg * P.inv_d
        return {"force": [k_ij * P.vv[k] for k in ti.static(range(s.dim))],
                "kvv": k_ij * dot(P.vv, P.vv)}


@ti.data_oriented
class Continuity(PairTerm):
    """The continuity density rate, eq. (4): drho_i/dt = sum_j m_j v_ij . grad_i W_ij."""

    name = "continuity"
    adds_force = False

    def __init__(self, s=None):
        # with the grad-h pressure form (eq. (71)) the rate of particle i's own-kernel density,
        # eq. (72): v_ij . grad W(x_ij, h_i) = vdotg + v_ij . gd_ij (antisymmetric)
        self.own_kernel = s is not None and getattr(s, "pressure_form", "") == "grad_h"
        self.parity = {"vdotg": 1, "vdotgd": -1} if self.own_kernel else {"vdotg": 1}
        self.stores = ("vdotg", "vdotgd") if self.own_kernel else ("vdotg",)

    def enabled(self, s):
        return s.continuity

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        return _named(self.stores[1:], [P.vdotgd for _ in ti.static(self.stores[1:])],
                      {"vdotg": P.vdotg})

    @ti.func
    def gather(self, s: ti.template(), acc: ti.template(), j, T: ti.template()):
        if ti.static(self.own_kernel):
            acc.drho += s.m_of(j) * (T["vdotg"] + T["vdotgd"])
        else:
            acc.drho += s.m_of(j) * T["vdotg"]


@ti.data_oriented
class DeltaSPH(PairTerm):
    """delta-SPH density diffusion (Molteni & Colagrossi 2009) with the hydrostatic correction
    of Fourtakas et al. (2019), eqs. (17)-(18) of docs/equations.md: drho_i/dt += sum_j V_j C_ij,
    C_ij = 2 delta h_ij c0 rho^T_ij (x_ij . grad W_ij) / (r^2 + 0.01 h_ij^2),
    rho^T_ij = (rho_i - rho_j) - rho0 g . x_ij / c0^2 (antisymmetric); fluid pairs only (a
    wall's V = 0)."""

    name = "delta_sph"
    adds_force = False
    parity = {"delta": -1}
    stores = ("delta",)

    def enabled(self, s):
        return s.delta > 0

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        g_x = dot([s.const(GRAVITY[k]) for k in ti.static(range(s.dim))], P.x)
        drho_t = (P.rho_i - P.rho_j) - s.const("rho0_over_c02") * g_x
        return {"delta": s.const("two_delta") * P.h * s.const("c0") * drho_t * P.xdotg * P.inv_d}

    @ti.func
    def gather(self, s: ti.template(), acc: ti.template(), j, T: ti.template()):
        acc.drho += s.vol[j] * T["delta"]


@ti.data_oriented
class Energy(PairTerm):
    """The energy equation, eqs. (7), (31), with the heating of the artificial viscosity (Monaghan
    1992) and of the laminar one: de_i/dt = sum_j m_j ((p_i/rho_i^2 + Pi_ij / 2) v_ij . grad_i
    W_ij - K_ij |v_ij|^2 / 2)."""

    name = "energy"
    adds_force = False

    def enabled(self, s):
        return s.energy

    def __init__(self, s):
        # with the grad-h pressure form (eq. (71)) the pressure work is P_i v_ij . grad W(h_i)
        # (eq. (72)): vdotg + vdotgd; the viscous heating keeps the averaged gradient its force uses
        own = ("vdotgd",) if getattr(s, "pressure_form", "") == "grad_h" else ()
        self.own = own
        self.parity = {"vdotg": 1, "vdotgd": -1} if own else {"vdotg": 1}
        self.stores = (("vdotg",) + own + (("pi",) if s.av else ())
                       + (("kvv",) if s.viscous else ()))

    @ti.func
    def pair(self, s: ti.template(), P: ti.template()):
        return _named(self.own, [P.vdotgd for _ in ti.static(self.own)], {"vdotg": P.vdotg})

    @ti.func
    def gather(self, s: ti.template(), acc: ti.template(), j, T: ti.template()):
        w = acc.P_i
        if ti.static("pi" in self.stores):
            w = acc.P_i + 0.5 * T["pi"]
        de = w * T["vdotg"]
        if ti.static(self.own):
            de += acc.P_i * T["vdotgd"]
        if ti.static("kvv" in self.stores):
            de -= 0.5 * T["kvv"]
        acc.de += s.m_of(j) * de


STANDARD_NAMES = ("pressure", "artificial_viscosity", "laminar_viscosity", "continuity",
                  "delta_sph", "energy", "artificial_conduction")


def user_terms(terms) -> tuple:
    """Checks the user's pair terms (``Simulation(..., terms=[...])``): PairTerm instances with
    distinct names that are not the standard ones; every stored name given a parity."""
    from ..errors import TaisphError, bad

    if terms is None:
        return ()
    if isinstance(terms, PairTerm):
        terms = [terms]
    try:
        terms = tuple(terms)
    except TypeError:
        raise bad("terms", terms, "a list of taisph.physics.terms.PairTerm objects") from None
    names = set()
    for t in terms:
        if not isinstance(t, PairTerm):
            raise bad("terms", t, "a list of taisph.physics.terms.PairTerm objects (a subclass "
                      "decorated with @ti.data_oriented, see demos/own_pair_term.py)")
        if not isinstance(t.name, str) or not t.name or t.name in STANDARD_NAMES or t.name in names:
            raise bad("terms", t.name, f"a name of its own for each term (not one of "
                      f"{list(STANDARD_NAMES)} nor another term's)")
        names.add(t.name)
    try:
        channels(terms)
    except ValueError as exc:
        raise TaisphError(f"terms: {exc}") from None
    return terms


def check_recorded(recorded, terms, where: str) -> None:
    """A checkpoint restarts only with the pair terms it was written with (their code is not in
    the file: the caller passes them again, ``from_checkpoint(path, terms=[...])``)."""
    from ..errors import TaisphError

    given = [t.name for t in terms]
    if list(recorded) != given:
        raise TaisphError(f"checkpoint {where!r} was written with the pair terms {list(recorded)} "
                          f"of one's own; from_checkpoint got {given}: pass the same terms "
                          "(terms=[...])")


def code_key() -> list:
    """Identifies the code of the standard terms (a compiled scheme may serve another run only
    with the same code; a lab that swaps in an edited ``pair`` gets new kernels)."""
    return [f"{cls.__name__}:{id(cls.pair)}:{id(cls.gather)}:{id(getattr(cls, 'approach', None))}"
            for cls in (SymmetricPressure, CorrectedPressure, DifferencePressure, GradHPressure,
                        KernelSumPressure,
                        MonaghanViscosity, MorrisViscosity, Continuity, DeltaSPH, Energy,
                        SignalViscosity, PriceConduction)]


def standard_terms(s) -> list:
    """The terms of eq. (5), (4) and (7) that the scheme ``s`` needs, in their summation order
    (the artificial conductivity, eq. (64), last: the others' sums stay as they were)."""
    form = getattr(s, "pressure_form", "symmetric")
    pressure = (DifferencePressure(s) if form == "difference"
                else GradHPressure() if form == "grad_h"
                else CorrectedPressure() if getattr(s, "gradient_correction", False)
                else KernelSumPressure() if getattr(s, "kernel_sum_correction", 0)
                else SymmetricPressure())
    terms = [pressure, MonaghanViscosity(), SignalViscosity(), MorrisViscosity(),
             Continuity(s), DeltaSPH()]
    if s.energy:
        terms.append(Energy(s))
        terms.append(PriceConduction())
    return [t for t in terms if t.enabled(s)]


# ---------------------------------------------------------------------- composition
def channels(terms) -> list:
    """The scalars kept per pair besides the force: (name, parity), in the terms' order."""
    out, seen = [], set()
    for t in terms:
        for name in t.stores:
            if name in seen:
                continue
            parity = None
            for u in terms:
                parity = u.parity.get(name, parity)
            if parity not in (1, -1):
                raise ValueError(f"pair term {t.name!r} stores {name!r} that no term gives a "
                                 "parity (+1 or -1)")
            seen.add(name)
            out.append((name, parity))
    return out


def evaluate(s, terms, P, dim: int):
    """The pair's record: the force F_ij (``dim`` components, antisymmetric) then the stored
    scalars of :func:`channels`, as a list of Taichi values (scalars or lane vectors). Called
    at compile time from a ``ti.func``: each term's ``pair`` is inlined here."""
    grad = None
    vecs = []
    values = {}
    for t in terms:
        d = t.pair(s, P)
        if "grad" in d:
            grad = d["grad"] if grad is None else grad + d["grad"]
        if "force" in d:
            vecs.append(d["force"])
        for k, v in d.items():
            if k not in ("grad", "force"):
                values[k] = v
    force = []
    for k in range(dim):
        f = grad * P.gw[k] if grad is not None else 0.0 * P.gw[k]
        for vec in vecs:
            f = f + vec[k]
        force.append(f)
    return force + [values[name] for name, _ in channels(terms)]


evaluate._is_taichi_function = False


def shares(s, terms, P, dim: int):
    """Each term's share of the pair force (name -> list of components): the watchdog's
    diagnosis of eq. (5) term by term."""
    out = {}
    for t in terms:
        d = t.pair(s, P)
        if "grad" in d or "force" in d:
            f = []
            for k in range(dim):
                c = d["grad"] * P.gw[k] if "grad" in d else 0.0 * P.gw[k]
                if "force" in d:
                    c = c + d["force"][k]
                f.append(c)
            out[t.name] = f
    return out


shares._is_taichi_function = False


def signed_channels(terms, record, sgn, dim: int) -> dict:
    """The stored scalars of a record by name, antisymmetric ones times ``sgn``."""
    return {name: record[dim + n] if parity > 0 else sgn * record[dim + n]
            for n, (name, parity) in enumerate(channels(terms))}


signed_channels._is_taichi_function = False


@ti.func
def gather(s: ti.template(), terms: ti.template(), acc: ti.template(), j, record: ti.template(),
           sgn, dim: ti.template()):
    """Adds a pair's record (``sgn`` = -1: stored from j's side) to row i's accumulators:
    a_i += m_j F_ij (eq. 5), then each term's :meth:`PairTerm.gather`."""
    m_j = s.m_of(j)
    for k in ti.static(range(dim)):
        acc.a[k] += m_j * (sgn * record[k])
    rec = [record[k] for k in ti.static(range(dim + len(channels(terms))))]
    T = signed_channels(terms, rec, sgn, dim)
    for t in ti.static(terms):
        t.gather(s, acc, j, T)
