"""Problem 1 of the paper (minmax MPC), written once in CasADi.

:class:`Problem1` states every constraint (1)-(6), (10)-(13) and the cost
(14)-(20) as one CasADi expression graph in the decision vector ``x`` and a
parameter vector ``p`` (measured state, previous FC state, forecast bounds).
Backends receive this one formulation. Bonmin takes the graph itself; SCIP and
Gurobi take :class:`QCQP` data that :meth:`Problem1.qcqp` extracts from the graph
exactly: every constraint is at most quadratic, so its constant, its gradient at
0 and its (constant) Hessian define it. The extraction checks that.

Cases sigma (docs/paper.md): ``high`` pairs w_PV^high with w_L^low (largest
surplus), ``low`` pairs w_PV^low with w_L^high (largest deficit).

The grid-forming units come from a :class:`~microgrid.Topology`
(default: the paper's FC ``F`` and battery ``B``): every FC has its on/off
binary, switching cost and limits, every battery its SoC dynamics and bounds,
and one mu^sigma per case is shared by all connected units. Variables and rows
are named and ordered so that the paper's topology builds exactly the problem
of the paper's two units (tests/test_topology.py compares it coefficient for
coefficient).

The sharing (10)-(13) (formulation ``"shares"``, the default; derived in docs/controller.md,
"Derivations"): the gains chi_F, chi_B, the frequency deviations mu^sigma
and the setpoints u_F, u_B occur nowhere else, so they are projected out exactly.
What remains are linear constraints on the two cases' powers (the battery's
share of the difference between the cases lies in [chi_min, chi_max] /
(chi_min + chi_max), each unit's difference fits in the band): with adaptive
gains, too, Problem 1 is a convex MIQCP, not a bilinear one.
:func:`recover_setpoints` returns the setpoints and gains that realise the
solution (smallest gains, frequency deviations centred in the band). The paper's
literal form (``"paper"``: chi, mu, u as variables, the bilinear chi_B d_B = mu and
(11a-d) with big-Ms) is kept as the reference; the tests show both reach the same
optimum. Measured on benchmarks/mpc_speed.py, the projection makes the adaptive
MPC 8-11x faster per instance with SCIP (docs/benchmarks.md).

In the paper's form the deviations d_i^sigma = p_i^sigma - u_i are variables with
the valid bounds chi_min d_i in [mu_min, mu_max] that (10)-(13) imply, and valid
cuts order the cases: Delta^high <= Delta^low (less load, more PV), hence mu,
d_B and d_F are ordered likewise. Switching cost (15) is l_Fsw = c_Fsw s(k) with
s >= +-(delta_F(k) - delta_F(k-1)), which equals |delta_F(k) - delta_F(k-1)| =
(delta_F(k) - delta_F(k-1))^2 at the optimum.

Softened variant (``soft=True``, the fallback of :mod:`controller.mpc`): the state
bounds (3b) and the frequency bounds (13) get nonnegative slacks and the balance
(6a) a load-shedding slack, all with linear (exact) penalties in the objective.
In the "shares" form the band's slack is one per step (the sum of the two cases'
slacks), and the cases stay ordered (D_B, D_F >= 0), which load shedding could
otherwise break: the one place where the two softened forms may differ (a
shedding plan in which the deficit case ends with less net load than the
surplus case).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from microgrid import Topology, paper
from microgrid.roles import STORAGE, SWITCHED

from . import roles
from .parameters import FORMULATIONS, MicrogridParameters

SIGMAS = ("high", "low")
# smallest |big-M| of the PV law (2), pu: valid (any larger M is) and never zero
BIG_M_FLOOR = 1e-3


@dataclass
class QCQP:
    """Numeric data of one instance: min c0 + c'x  s.t.  lbg <= g0 + A x + q(x) <= ubg,
    lbx <= x <= ubx, x_i integer where ``integer``. ``q`` is given as triples
    (constraint, var j, var k) with coefficient v for the term v x_j x_k."""

    names: list[str]
    lbx: np.ndarray
    ubx: np.ndarray
    integer: np.ndarray
    c0: float
    c: np.ndarray
    g0: np.ndarray
    A: sp.csr_matrix
    q_row: np.ndarray
    q_j: np.ndarray
    q_k: np.ndarray
    q_val: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    convex: bool = True   # False where bilinear terms make the feasible set non-convex
    # the measured SCIP tuning that suits it (backends._ScipModel): "lean" (primal
    # heuristics and the aggregation separator off) or "bilinear" (defaults and the
    # RLT separator, for the paper's form with a bilinear row per unit and case)
    tuning: str = "lean"

    @property
    def n(self) -> int:
        return len(self.names)

    @property
    def m(self) -> int:
        return len(self.lbg)


def sharing_big_m(e_F, mu, delta_F, m_F, M_F) -> tuple:
    """The FC's power sharing (11a-d) as rows ``row <= 0``, with e_F = chi_F (p_F - u_F):

    - (11a) e_F <= M_F delta_F and (11b) e_F >= m_F delta_F;
    - (11c) e_F - mu <= -m_F (1 - delta_F) and (11d) e_F - mu >= -M_F (1 - delta_F).

    With delta_F = 1 they give e_F = mu (eq. (10) for the FC) inside [m_F, M_F];
    with delta_F = 0 they give e_F = 0 and m_F <= mu <= M_F. Works on floats and
    CasADi symbols alike (the tests check validity and tightness on floats)."""
    return (e_F - M_F * delta_F, m_F * delta_F - e_F, e_F - mu + m_F * (1 - delta_F),
            mu - e_F - M_F * (1 - delta_F))


def left_sum(terms: list):
    """Left to right, without a leading zero: the expression the paper's two-unit
    rows had, term for term."""
    total = terms[0]
    for term in terms[1:]:
        total = total + term
    return total


class Builder:
    """Collects named variable blocks and constraints."""

    def __init__(self) -> None:
        self.syms: list[ca.SX] = []
        self.names: list[str] = []
        self.lbx: list[float] = []
        self.ubx: list[float] = []
        self.integer: list[bool] = []
        self.g: list[ca.SX] = []
        self.lbg: list[float] = []
        self.ubg: list[float] = []

    def var(self, name: str, lb: float, ub: float, integer: bool = False) -> ca.SX:
        s = ca.SX.sym(name)
        self.syms.append(s)
        self.names.append(name)
        self.lbx.append(lb)
        self.ubx.append(ub)
        self.integer.append(integer)
        return s

    def le(self, expr: ca.SX, rhs: float = 0.0) -> None:   # expr <= rhs
        self.g.append(expr)
        self.lbg.append(-np.inf)
        self.ubg.append(rhs)

    def ge(self, expr: ca.SX, rhs: float = 0.0) -> None:   # expr >= rhs
        self.g.append(expr)
        self.lbg.append(rhs)
        self.ubg.append(np.inf)

    def eq(self, expr: ca.SX, rhs: float = 0.0) -> None:
        self.g.append(expr)
        self.lbg.append(rhs)
        self.ubg.append(rhs)


@dataclass(frozen=True)
class Bounds:
    """The bounds Problem 1 and the scenario problem state, each said once: the
    gains a configuration may pick, the band's slack when softened, each unit's
    deviation d_i = p_i - u_i and each battery's state of charge."""

    P: MicrogridParameters
    topology: Topology
    gains: str   # "adaptive" or "fixed"
    soft: bool

    @property
    def chi_lo(self) -> float:
        """The smallest gain (12): chi_min, or chi_fixed for fixed gains."""
        return self.P.chi_min if self.gains == "adaptive" else self.P.chi_fixed

    @property
    def chi_hi(self) -> float:
        return self.P.chi_max if self.gains == "adaptive" else self.P.chi_fixed

    @property
    def mu_soft(self) -> float:
        """How far mu may leave its band when softened: mu = chi_B d_B still bounds it
        physically, by the largest gain and the largest battery spread."""
        return self.chi_hi * max(u.spread for u in self.topology.storage)

    @property
    def band(self) -> float:
        """W = (mu_max - mu_min) / chi_lo: the largest difference of one unit's power
        between two cases that the band (13) lets the gains realise."""
        return (self.P.mu_max - self.P.mu_min) / self.chi_lo

    def deviation(self, unit) -> tuple[float, float]:
        """The bounds of d_i = p_i - u_i = mu / chi_i that (10)-(13) imply, chi_lo d_i
        in [mu_min, mu_max], intersected with what the unit's range allows (softened:
        the range alone)."""
        r = unit.spread
        if self.soft:
            return -r, r
        return max(self.P.mu_min / self.chi_lo, -r), min(self.P.mu_max / self.chi_lo, r)

    def soc(self, unit) -> tuple[float, float]:
        """The state of charge's bounds (3b); softened, they are rows with slacks
        (case_rows), and the variable is free."""
        return (-np.inf, np.inf) if self.soft else (unit.x_min, unit.x_max)


def setpoint_rows(b: Builder, U, u: dict, dlt: dict) -> None:
    """(5b): an FC's setpoint is 0 while it is off and in [p_min, p_max] while on."""
    b.le(dlt[U.name] * U.p_min - u[U.name])
    b.le(u[U.name] - U.p_max * dlt[U.name])


def switching_rows(b: Builder, U, sw: dict, dlt: dict, prev: dict) -> None:
    """(15), linear: s >= +-(delta(k) - delta(k-1)), which is the switch at the
    optimum (its cost is positive)."""
    b.ge(sw[U.name] - (dlt[U.name] - prev[U.name]))
    b.ge(sw[U.name] - (prev[U.name] - dlt[U.name]))


def curtailment(b: Builder, P: MicrogridParameters, suffix: str, p_PV, wpv):
    """The curtailed PV w_PV - p_PV (>= 0 by (2)) as a variable ``curt<suffix>``: the
    forecast then enters linear rows only, and the quadratic cost rows are
    constant."""
    curt = b.var(f"curt{suffix}", 0.0, P.p_PV_max)
    b.eq(curt + p_PV - wpv)
    return curt


def deviations(b: Builder, B: Bounds, units, suffix: str, p: dict, u: dict) -> dict:
    """The deviations d_i = p_i - u_i of ``units`` (variables ``d_<unit><suffix>``
    with :meth:`Bounds.deviation`), in that order, then their defining rows."""
    dev = {U.name: b.var(f"d_{U.name}{suffix}", *B.deviation(U)) for U in units}
    for U in units:
        b.eq(dev[U.name] - (p[U.name] - u[U.name]))
    return dev


def pv_law_rows(b: Builder, P: MicrogridParameters, u_PV, p_PV, d_PV, wpv) -> None:
    """(2): p_PV = min(u_PV, w_PV) by big-M. delta_PV = 1 forces p_PV = w_PV, so (2a)
    needs M_PV >= u_PV - w_PV, u_PV <= p_PV_max; delta_PV = 0 forces p_PV = u_PV, so
    (2b) needs m_PV <= u_PV - w_PV, u_PV >= p_PV_min. The tightest constants
    max(0, p_PV_max - w_PV), min(0, p_PV_min - w_PV), kept BIG_M_FLOOR away from
    zero: a coefficient that crosses zero (night / day) would force SCIP's
    persistent model to be rebuilt (backends._ScipModel), and the unit's full range
    as a constant big-M lets the integrality tolerance undercut the optimum by 3e-6
    (a test against Gurobi)."""
    M_PV = ca.fmax(BIG_M_FLOOR, P.p_PV_max - wpv)
    m_PV = ca.fmin(-BIG_M_FLOOR, P.p_PV_min - wpv)
    b.le(u_PV - M_PV * d_PV - p_PV)                                          # (2a)
    b.le(p_PV - u_PV)
    b.le(wpv + m_PV * (1 - d_PV) - p_PV)                                     # (2b)
    b.le(p_PV - wpv)


def case_rows(b: Builder, P: MicrogridParameters, T: Topology, case: str, j: int, p: dict,
              p_PV, x_prev: dict, x_next: dict, dlt: dict, wl, soft: bool,
              soft_penalty: float, shed_penalty: float):
    """The SoC dynamics (3a), the FCs' power bounds (5a) and the balance (6a) of one
    case (Problem 1) or scenario (the scenario MPC), ``case`` naming its variables,
    at step j. Softened: load shedding in (6a) and slacks on the SoC bounds (3b).
    Returns (their exact L1 penalty term, the shed load), both None when not
    softened."""
    fcs, bats = T.switched, T.storage
    for U in bats:
        b.eq(x_next[U.name] - x_prev[U.name] + P.dT * p[U.name])            # (3a)
    for U in fcs:
        b.le(dlt[U.name] * U.p_min - p[U.name])                              # (5a)
        b.le(p[U.name] - U.p_max * dlt[U.name])
    supply = left_sum([p[U.name] for U in T.units] + [p_PV])
    if not soft:
        b.eq(supply - wl)                                                    # (6a)
        return None, None
    shed = b.var(f"shed_{case}[{j}]", 0.0, np.inf)
    b.eq(supply + shed - wl)                                                 # (6a) softened
    slack_x = []
    for U in bats:
        sx = b.var(f"slack_x_{U.name}_{case}[{j + 1}]", 0.0, np.inf)
        b.ge(x_next[U.name] + sx, U.x_min)
        b.le(x_next[U.name] - sx, U.x_max)
        slack_x.append(sx)
    return soft_penalty * left_sum(slack_x) + shed_penalty * shed, shed


def droop_rows(b: Builder, P: MicrogridParameters, T: Topology, case: str, j: int,
               dev: dict, chi: dict, dlt: dict, soft: bool, mu_soft: float,
               soft_penalty: float):
    """The paper's statement of the sharing (10), (11a-d), (13) for the deviations
    ``dev`` of one case or scenario at step j: mu as a variable in the band
    (softened: in +-mu_soft with a slack on the band), chi_B d_B = mu for every
    battery and (11a-d) for every FC with the tightest big-Ms M_F = mu_max, m_F =
    mu_min (MicrogridParameters.M_F): with delta_F = 0, p_F = u_F = 0 and (11c,d)
    reduce to m_F <= mu <= M_F, i.e. (13). Returns (mu, the band slack's penalty
    term or None)."""
    mu = b.var(f"mu_{case}[{j}]", *((-mu_soft, mu_soft) if soft else
                                    (P.mu_min, P.mu_max)))                   # (13)
    penalty = None
    if soft:
        smu = b.var(f"slack_mu_{case}[{j}]", 0.0, np.inf)
        b.ge(mu + smu, P.mu_min)
        b.le(mu - smu, P.mu_max)
        penalty = soft_penalty * smu
    for U in T.storage:
        b.eq(chi[U.name] * dev[U.name] - mu)                                 # (10)
    mF, MF = (-mu_soft, mu_soft) if soft else (P.m_F, P.M_F)
    for U in T.switched:
        for row in sharing_big_m(chi[U.name] * dev[U.name], mu, dlt[U.name], mF, MF):
            b.le(row)                                                        # (11a-d)
    return mu, penalty


def stage_cost(P: MicrogridParameters, T: Topology, p: dict, dlt: dict, sw: dict, curt):
    """The stage cost (14)-(18) of one case or scenario: every unit's cost and the
    curtailment's."""
    return left_sum([U.cost(p[U.name], dlt.get(U.name), sw.get(U.name)) for U in T.units]
                    + [P.c_PV * curt**2])


class Program:
    """What every optimisation problem of the controller shares, whatever it states:
    a CasADi graph (``x``, ``p``, ``f``, ``g`` with bounds ``lbx``, ``ubx``, ``lbg``,
    ``ubg`` and the ``integer`` flags) and everything the backends and the MPC read
    off it: the exact QCQP data of an instance (:meth:`qcqp`), the check of a point
    (:meth:`violation`), its objective and a polished copy. A subclass builds the
    graph and calls :meth:`store_graph`; :class:`Problem1` is one, the scenario MPC's
    problem (:mod:`controller.scenario`) another."""

    soft = False
    # the FC commitment fixed by the parameters' tail (bounds()): Problem1's tie-break
    fixed_commitment = False
    convex = True
    tuning = "lean"  # QCQP.tuning
    # whether SCIP's model may be changed in place between instances (backends._ScipModel):
    # only for a convex problem. Changed in place, SCIP's spatial branch and bound on a
    # non-convex one returned other points of the same optimum than a fresh model (15
    # of 40 instances of the paper's adaptive form, 4 of 40 of the adaptive scenario
    # problem), so a resumed run, which starts with fresh models, could differ from an
    # uninterrupted one; on the convex forms every point was the same
    # (tests/test_mpc.py, tests/test_controllers.py)
    persistent = True

    def store_graph(self, b: Builder, f: ca.SX) -> None:
        """Store the graph of the builder ``b`` with objective ``f`` (``self.p`` set)."""
        self.x = ca.vertcat(*b.syms)
        self.f = f
        self.g = ca.vertcat(*b.g)
        self.names = b.names
        self.index = {n: i for i, n in enumerate(b.names)}
        self.lbx = np.array(b.lbx, dtype=float)
        self.ubx = np.array(b.ubx, dtype=float)
        self.integer = np.array(b.integer, dtype=bool)
        self.lbg = np.array(b.lbg, dtype=float)
        self.ubg = np.array(b.ubg, dtype=float)
        self._make_extractor()

    # -- reading a solution ------------------------------------------------------------
    def polish(self, x: np.ndarray) -> np.ndarray:
        """A solver's point clipped to the variable bounds, integers rounded. Solvers
        may return values a feasibility tolerance (1e-7) outside their bounds, which
        the large penalties of the softened problem would turn into a lower cost."""
        x = np.clip(x, self.lbx, self.ubx)
        x[self.integer] = np.round(x[self.integer])
        return x

    def violation(self, x: np.ndarray, pvec: np.ndarray) -> tuple[float, str]:
        """Largest violation at x of the constraints (relative to max(1, |bound|)), the
        variable bounds and integrality, with what is violated: how a backend's point is
        checked before it is applied."""
        if not hasattr(self, "_g_fun"):
            self._g_fun = ca.Function("g", [self.x, self.p], [self.g])
        g = np.asarray(self._g_fun(x, pvec), dtype=float).ravel()
        with np.errstate(invalid="ignore"):
            scale = np.maximum(1.0, np.where(np.isfinite(self.lbg), np.abs(self.lbg),
                                             np.abs(np.nan_to_num(self.ubg, posinf=0.0))))
            vg = np.nan_to_num(np.maximum(self.lbg - g, g - self.ubg) / scale, nan=np.inf)
        lbx, ubx = self.bounds(pvec)
        vb = np.maximum(lbx - x, x - ubx)
        vi = np.where(self.integer, np.abs(x - np.round(x)), 0.0)
        worst = [(float(vg.max(initial=0.0)), f"constraint {int(np.argmax(vg))}"),
                 (float(vb.max(initial=0.0)), f"bounds of {self.names[int(np.argmax(vb))]}"),
                 (float(vi.max(initial=0.0)), f"integrality of {self.names[int(np.argmax(vi))]}")]
        return max(worst)

    def objective(self, x: np.ndarray, pvec: np.ndarray) -> float:
        """The objective (20) (plus penalties when softened) at x, from the graph."""
        if not hasattr(self, "_f_fun"):
            self._f_fun = ca.Function("f", [self.x, self.p], [self.f])
        return float(self._f_fun(x, pvec))

    # -- exact quadratic extraction --------------------------------------------------
    def _make_extractor(self) -> None:
        x, p = self.x, self.p
        Jg = ca.jacobian(self.g, x)
        jg_nz = Jg.nonzeros()
        dJ = ca.jacobian(ca.vertcat(*jg_nz), x) if jg_nz else ca.SX(0, x.numel())
        grad_f = ca.gradient(self.f, x)
        if ca.depends_on(ca.vertcat(*dJ.nonzeros()), x) if dJ.nnz() else False:
            raise AssertionError("Problem 1 has a constraint beyond quadratic order")
        if ca.depends_on(grad_f, x):
            raise AssertionError("the objective of Problem 1 must be linear (epigraph form)")
        zero = ca.DM.zeros(x.numel())
        self._fun = ca.Function(
            "qcqp", [p], [ca.substitute(self.g, x, zero), ca.substitute(Jg, x, zero),
                          ca.substitute(dJ, x, zero), ca.substitute(self.f, x, zero),
                          ca.substitute(grad_f, x, zero)])
        rows, cols = Jg.sparsity().get_triplet()
        self._jg_rows = np.array(rows)
        self._jg_cols = np.array(cols)
        drow, dcol = dJ.sparsity().get_triplet()
        # entry (r, k) of dJ: d/dx_k of nonzero r of Jg = (constraint i, var j)
        self._dj_nz = np.array(drow)
        self._dj_k = np.array(dcol)

    def bounds(self, pvec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds of the instance: the problem's, except in the tie-break
        stage (and with ``fixed_commitment``), where the FC commitment is fixed to the
        values at the end of ``pvec``."""
        if not self.fixed_commitment:
            return self.lbx, self.ubx
        n = int(self.commitment.sum())
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        lbx[self.commitment] = ubx[self.commitment] = np.asarray(pvec, dtype=float)[-n:]
        return lbx, ubx

    def qcqp(self, pvec: np.ndarray) -> QCQP:
        """Numeric QCQP data of the instance with parameter vector ``pvec``."""
        g0, jg, dj, f0, gf = self._fun(pvec)
        jg = sp.csc_matrix(jg.sparse() if hasattr(jg, "sparse") else np.array(jg))
        A = sp.csr_matrix(jg)
        dj_vals = np.array(ca.DM(dj).nonzeros()) if dj.nnz() else np.zeros(0)
        # the k-th entry of dJ belongs to Jg nonzero r = (i, j): q_i += 1/2 Q_jk x_j x_k
        qi = self._jg_rows[self._dj_nz]
        qj = self._jg_cols[self._dj_nz]
        qk = self._dj_k
        keep = qj <= qk  # each unordered pair once: off-diagonal Q_jk + Q_kj = 2 Q_jk
        val = np.where(qj == qk, 0.5, 1.0) * dj_vals
        lbx, ubx = self.bounds(pvec)
        return QCQP(names=self.names, lbx=lbx, ubx=ubx, integer=self.integer,
                    c0=float(f0), c=np.array(gf).ravel(), g0=np.array(g0).ravel(), A=A,
                    q_row=qi[keep], q_j=qj[keep], q_k=qk[keep], q_val=val[keep],
                    lbg=self.lbg, ubg=self.ubg, convex=self.convex, tuning=self.tuning)


class Problem1(Program):
    """The minmax MPC problem for one configuration.

    Parameters
    ----------
    params:
        Limits, costs and horizon (Table II).
    gains:
        ``"adaptive"``: chi_F, chi_B are decision variables of (10)-(12);
        ``"fixed"``: chi_F = chi_B = ``params.chi_fixed``.
    formulation:
        How the sharing (10)-(13) is encoded. ``"shares"`` (default): projected
        exactly onto the powers of the two cases (docs/controller.md), where it is
        linear for either configuration: Problem 1 is then a convex MIQCP, and the
        setpoints and gains are recovered from the solution
        (:func:`recover_setpoints`). ``"paper"``: literally, with chi_F, chi_B, mu
        and the setpoints as variables, chi_B d_B = mu and (11a-d) with big-Ms
        (bilinear for adaptive gains). Both have the same optimal value; the tests
        check it on every backend.
    soft:
        Build the softened fallback variant (see module docstring).
    cuts:
        Add the valid ordering of the cases sigma (module docstring; "paper" only,
        the "shares" form contains it).
    """

    def __init__(self, params: MicrogridParameters, gains: str = "adaptive",
                 soft: bool = False, soft_penalty: float = 1e3, shed_penalty: float = 1e4,
                 cuts: bool = True, formulation: str = "shares", tie_break: bool = False,
                 topology: Topology | None = None, fixed_commitment: bool = False):
        if gains not in ("adaptive", "fixed"):
            raise ValueError(f"gains = {gains!r} must be 'adaptive' or 'fixed'")
        if formulation not in FORMULATIONS:
            raise ValueError(f"formulation = {formulation!r} must be one of "
                             f"{', '.join(FORMULATIONS)}")
        if (tie_break or fixed_commitment) and soft:
            raise ValueError("the tie-break stage is defined for the nominal problem")
        self.params, self.gains, self.soft, self.cuts = params, gains, soft, cuts
        self.formulation, self.tie_break = formulation, tie_break
        # Problem 1 with the FC commitment fixed by the parameters (the tie-break
        # stage's, or on its own: mpc.MinmaxMPC._tie_break)
        self.fixed_commitment = fixed_commitment or tie_break
        self.topology = T = topology if topology is not None else paper()
        shares = formulation == "shares"
        # the only non-convex terms: chi_i d_i of the paper's adaptive form
        self.convex = shares or gains == "fixed"
        self.tuning = "lean" if self.convex else "bilinear"
        self.persistent = self.convex  # Program.persistent says why
        P, J = params, params.J
        fcs, bats = T.switched, T.storage
        sharing_order = T.sharing_order
        b = Builder()

        # parameters: every role's state (x(k) of every battery, delta(k-1) of every
        # switched unit, ...: controller.roles), then the forecast bounds
        par = roles.parameters(T, P)
        x0, dprev = par[STORAGE.name], par[SWITCHED.name]
        w = {n: ca.SX.sym(n, J) for n in ("w_PV_low", "w_PV_high", "w_L_low", "w_L_high")}
        self.p = ca.vertcat(*(v for r in par.values() for v in r.values()), w["w_PV_low"],
                            w["w_PV_high"], w["w_L_low"], w["w_L_high"])
        w_pv = {"high": w["w_PV_high"], "low": w["w_PV_low"]}
        w_l = {"high": w["w_L_low"], "low": w["w_L_high"]}

        B = Bounds(P, T, gains, soft)
        chi_lo, chi_hi, mu_soft = B.chi_lo, B.chi_hi, B.mu_soft

        cost_terms, stage_costs = [], []
        x_prev = {s: dict(x0) for s in SIGMAS}
        delta_prev = dict(dprev)
        bits: list[dict] = []   # the on/off bits of every step so far
        for j in range(J):
            u, chi, dlt, sw = {}, {}, {}, {}
            if not shares:  # "shares": the setpoints are recovered after the solve
                for U in T.units:
                    u[U.name] = b.var(f"u_{U.name}[{j}]", U.p_lo, U.p_max)   # (4b)
            u_PV = b.var(f"u_PV[{j}]", P.p_PV_min, P.p_PV_max)              # (1b)
            for U in fcs:
                dlt[U.name] = b.var(f"delta_{U.name}[{j}]", 0.0, 1.0, integer=True)
            if not shares:  # "shares": the gains are recovered after the solve
                for U in T.units:
                    chi[U.name] = (P.chi_fixed if gains == "fixed" else
                                   b.var(f"chi_{U.name}[{j}]", P.chi_min, P.chi_max))  # (12)
            for U in fcs:
                sw[U.name] = b.var(f"switch_{U.name}[{j}]", 0.0, 1.0)
            t = b.var(f"t[{j}]", 0.0, np.inf)
            for U in fcs:
                if not shares:
                    setpoint_rows(b, U, u, dlt)                              # (5b)
                switching_rows(b, U, sw, dlt, delta_prev)                    # (15)
            bits.append(dlt)
            roles.commitment_rows(b, T, P, j, bits, dprev, par)              # e.g. up time
            ordered = {}
            for s in SIGMAS:
                p = {U.name: b.var(f"p_{U.name}_{s}[{j}]", U.p_lo, U.p_max)  # (4a), (5a)
                     for U in T.units}
                p_PV = b.var(f"p_PV_{s}[{j}]", P.p_PV_min, P.p_PV_max)      # (1a)
                d_PV = b.var(f"delta_PV_{s}[{j}]", 0.0, 1.0, integer=True)
                x_next = {U.name: b.var(f"x_{U.name}_{s}[{j + 1}]", *B.soc(U))  # (3b)
                          for U in bats}
                wpv, wl = w_pv[s][j], w_l[s][j]
                pv_law_rows(b, P, u_PV, p_PV, d_PV, wpv)                     # (2)
                curt = curtailment(b, P, f"_{s}[{j}]", p_PV, wpv)
                penalty, _ = case_rows(b, P, T, s, j, p, p_PV, x_prev[s], x_next, dlt, wl, soft,
                                    soft_penalty, shed_penalty)              # (3a), (5a), (6a)
                if penalty is not None:
                    cost_terms.append(penalty)
                if shares:
                    ordered[s] = p
                else:
                    dev = deviations(b, B, sharing_order, f"_{s}[{j}]", p, u)
                    mu, penalty = droop_rows(b, P, T, s, j, dev, chi, dlt, soft, mu_soft,
                                             soft_penalty)                   # (10)-(13)
                    if penalty is not None:
                        cost_terms.append(penalty)
                    ordered[s] = (mu, *dev.values())
                # stage cost (14)-(18); t >= l^sigma (19)
                l_s = stage_cost(P, T, p, dlt, sw, curt)
                b.ge(t - l_s)
                stage_costs.append((j, s, l_s))
                x_prev[s] = x_next
            if shares:
                # (10)-(13), (4b), (5b) projected onto the case powers (docs/controller.md):
                # each unit's difference between the cases D_i is >= 0, at most W (the
                # band (13); softened: W + the slack), and D_i / D_k lies in
                # [chi_lo / chi_hi, chi_hi / chi_lo] for every pair of connected units
                # (relaxed by a big-M where unit i is an FC that is off, D_i = 0 then)
                D = {U.name: ordered["low"][U.name] - ordered["high"][U.name]
                     for U in sharing_order}
                W = B.band
                r = chi_lo / chi_hi
                for U in sharing_order:
                    b.ge(D[U.name])
                for U in sharing_order:
                    for V in sharing_order:
                        if V is U:
                            continue
                        row = D[U.name] - r * D[V.name]
                        if U.switched:
                            row = row + r * V.spread * (1 - dlt[U.name])
                        b.ge(row)
                if soft:
                    # the two cases' slacks of (13) add up to the excess of the largest
                    # share over the band: s = max(0, chi_lo max_i D_i - (mu_max -
                    # mu_min)), split evenly by recover_setpoints
                    smu = b.var(f"slack_mu[{j}]", 0.0, np.inf)
                    for U in sharing_order:
                        b.le(chi_lo * D[U.name] - smu, P.mu_max - P.mu_min)
                    cost_terms.append(soft_penalty * smu)
                else:
                    for U in sharing_order:
                        b.le(D[U.name], W)
            elif cuts and not soft:
                # valid ordering of the cases (module docstring): Delta^high <= Delta^low
                # and every unit takes a positive share, so mu and every d_i are ordered
                for hi_v, lo_v in zip(ordered["high"], ordered["low"], strict=True):
                    b.le(hi_v - lo_v)
            cost_terms.append(P.gamma ** (j + 1) * t)                        # (20)
            delta_prev = dlt

        f = ca.sum1(ca.vertcat(*cost_terms))
        # each case's cost over the horizon, sum_j gamma^(j+1) l^sigma(j): what the
        # tie-break stage minimises and what a plan is Pareto-compared by
        self._case_cost_terms = {s: [P.gamma ** (j + 1) * l for j, c, l in stage_costs if c == s]
                                 for s in SIGMAS}
        # the FCs' on/off bits: the commitment the tie-break stage keeps (the PV
        # law's bits stay free there, docs/controller.md)
        commitment = {f"delta_{U.name}[{j}]" for U in fcs for j in range(J)}
        if tie_break:
            # the tie-break (docs/controller.md): keep the cost within z and the FC
            # commitment fixed, and minimise the cost of both cases (a Pareto robustly
            # optimal plan)
            z = ca.SX.sym("z")
            self.p = ca.vertcat(self.p, z)
            b.le(f - z)
            e_terms = []
            for n, (j, _, l_s) in enumerate(stage_costs):
                e = b.var(f"e[{n}]", 0.0, np.inf)
                b.ge(e - l_s)
                e_terms.append(P.gamma ** (j + 1) * e)
            f = ca.sum1(ca.vertcat(*e_terms))
        if self.fixed_commitment:
            # the commitment's values are parameters that fix its bounds (bounds())
            self.p = ca.vertcat(self.p, ca.SX.sym("commitment", len(commitment)))
        self.commitment = np.array([n in commitment for n in b.names], dtype=bool)
        self.store_graph(b, f)

    def trajectories(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Named trajectories of a solution vector, setpoints, gains and mu included:
        ``u_<unit>``, ``chi_<unit>`` (0 while an FC is off), ``delta_<fc>``,
        ``p_<unit>_<sigma>``, ``x_<battery>_<sigma>`` (entry 0 is NaN: the state of
        step j + 1 at index j + 1), ``d_<unit>_<sigma>``, ``mu_<sigma>``."""
        P, J, ix, T = self.params, self.params.J, self.index, self.topology

        def series(base: str, start: int = 0) -> np.ndarray:
            return np.array([x[ix[f"{base}[{j}]"]] for j in range(start, start + J)])

        tr: dict[str, np.ndarray] = {n: series(n) for n in ("u_PV", "t")}
        on = {}
        for U in T.switched:
            on[U.name] = np.round(series(f"delta_{U.name}")) > 0.5
            tr[f"delta_{U.name}"] = on[U.name].astype(float)
            tr[f"switch_{U.name}"] = series(f"switch_{U.name}")
        for s in SIGMAS:
            for U in T.units:
                tr[f"p_{U.name}_{s}"] = series(f"p_{U.name}_{s}")
            for n in ("p_PV", "delta_PV"):
                tr[f"{n}_{s}"] = series(f"{n}_{s}")
            for U in T.storage:
                tr[f"x_{U.name}_{s}"] = np.concatenate([[np.nan], series(f"x_{U.name}_{s}", 1)])
        if self.formulation == "shares":
            tr.update(recover_setpoints(P, T, tr, self.gains))
            return tr
        for U in T.units:
            tr[f"u_{U.name}"] = series(f"u_{U.name}")
            for s in SIGMAS:
                tr[f"d_{U.name}_{s}"] = series(f"d_{U.name}_{s}")
            chi = (np.full(J, P.chi_fixed) if self.gains == "fixed" else
                   series(f"chi_{U.name}"))
            tr[f"chi_{U.name}"] = np.where(on[U.name], chi, 0.0) if U.switched else chi
        for s in SIGMAS:
            tr[f"mu_{s}"] = series(f"mu_{s}")
        return tr

    def tie_break_vector(self, pvec: np.ndarray, x: np.ndarray, z: float) -> np.ndarray:
        """Parameters of the tie-break stage: the instance's, the cost bound z and
        the FC commitment of ``x`` (a point of the nominal problem, same variable
        order)."""
        return np.concatenate([pvec, [z], self._commitment_of(x)])

    def commitment_vector(self, pvec: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Parameters of Problem 1 with ``fixed_commitment``: the instance's and the FC
        commitment of ``x`` (a point of the nominal problem, same variable order)."""
        return np.concatenate([pvec, self._commitment_of(x)])

    def _commitment_of(self, x: np.ndarray) -> np.ndarray:
        """The FC on/off bits of a point of the nominal problem, rounded."""
        return np.round(x[self.commitment[: len(x)]])

    def case_costs(self, x: np.ndarray, pvec: np.ndarray) -> dict[str, float]:
        """Each case's cost over the horizon at x, sum_j gamma^(j+1) l^sigma(j),
        by case: the two costs a plan is Pareto-compared by."""
        if not hasattr(self, "_case_fun"):
            self._case_fun = ca.Function("cases", [self.x, self.p], [
                ca.sum1(ca.vertcat(*self._case_cost_terms[s])) for s in SIGMAS])
        return {s: float(v) for s, v in zip(SIGMAS, self._case_fun(x, pvec), strict=True)}

    def parameter_vector(self, x0, delta_prev, w_PV_low, w_PV_high, w_L_low,
                         w_L_high, **state) -> np.ndarray:
        """The parameters of an instance: every role's state (the batteries' states
        of charge ``x0``, the switched units' previous on/off bits ``delta_prev``,
        a diesel set's ``on_time``: a number each where the microgrid has one such
        unit, else mappings by unit name), then the forecast bounds."""
        state = roles.checked_state(self.topology, dict(x0=x0, delta_prev=delta_prev,
                                                        **state))
        return np.concatenate([roles.parameter_values(self.topology, self.params, state),
                               w_PV_low, w_PV_high, w_L_low, w_L_high]).astype(float)



# why the gains and the frequency can be projected out: docs/controller.md, Derivations


# below this spread D (pu) between the cases the share alpha is not determined
SPREAD_TOL = 1e-7


def recover_gains(P: MicrogridParameters, beta: np.ndarray, connected: np.ndarray
                  ) -> np.ndarray:
    """Smallest droop gains that realise the shares ``beta`` of the deviation (one
    row per unit, one column per step; d_i = beta_i Delta, the shares of the
    connected units summing to 1): chi_i beta_i is common, so chi_i = chi_min
    max_k beta_k / beta_i and the unit carrying the largest share runs at chi_min.

    Derived in docs/controller.md (Derivations). Shares a solver's tolerance beyond
    what the gain range realises (beta_i >= chi_min / chi_max max_k beta_k) are brought back:
    each share but the last connected unit's is clipped to what one of n units can
    carry, [chi_min / (chi_min + (n - 1) chi_max), chi_max / (chi_max + (n - 1)
    chi_min)], and the last takes the rest. For two units that is exact (the
    battery's share clipped to its interval, the FC's 1 minus it); for more, where
    the rest still breaks the ratio, the shares below chi_min / chi_max of the
    largest are raised to it and all are rescaled to sum to 1. Units that are not
    connected (an FC off) get 0."""
    beta = np.asarray(beta, dtype=float)
    r = P.chi_min / P.chi_max
    n = connected.sum(axis=0)
    lo = P.chi_min / (P.chi_min + (n - 1) * P.chi_max)
    hi = P.chi_max / (P.chi_max + (n - 1) * P.chi_min)
    last = connected & (np.cumsum(connected[::-1], axis=0)[::-1] == 1)
    others = np.where(connected & ~last, np.clip(beta, lo, hi), 0.0)
    clipped = np.where(last, 1.0 - others.sum(axis=0), others)
    b_max = np.where(connected, clipped, 0.0).max(axis=0)
    broken = np.any(connected & (clipped < r * b_max * (1 - 1e-12)), axis=0)
    if np.any(broken):
        raw = np.where(connected, np.maximum(beta, 0.0), 0.0)
        raised = np.where(connected, np.maximum(raw, r * raw.max(axis=0)), 0.0)
        clipped = np.where(broken, raised / raised.sum(axis=0), clipped)
    K = 1 / (P.chi_min * np.where(connected, clipped, 0.0).max(axis=0))  # 1/chi_F + 1/chi_B
    with np.errstate(divide="ignore"):
        chi = np.where(n == 1, P.chi_min, 1 / (clipped * K))   # one unit alone: chi_min
    return np.where(connected, chi, 0.0)


# the sharing projected onto the case powers, derived: docs/controller.md, Derivations


# the tie-break and what it guarantees: docs/controller.md, Derivations


def recover_setpoints(P: MicrogridParameters, T: Topology, tr: dict[str, np.ndarray],
                      gains: str) -> dict[str, np.ndarray]:
    """Setpoints u_i, gains chi_i, deviations d_i^s and mu^s that realise the case
    powers of a "shares" solution (docs/controller.md, Derivations), for every
    unit i."""
    order = T.sharing_order
    J = P.J
    connected = np.array([tr[f"delta_{U.name}"] > 0.5 if U.switched else
                          np.ones(J, dtype=bool) for U in order])
    p_hi = np.where(connected, [tr[f"p_{U.name}_high"] for U in order], 0.0)
    p_lo = np.where(connected, [tr[f"p_{U.name}_low"] for U in order], 0.0)
    Di = np.maximum(p_lo - p_hi, 0.0)
    D = Di.sum(axis=0)
    spread = D > SPREAD_TOL
    n_on = connected.sum(axis=0)
    even = np.where(connected, 1.0 / n_on, 0.0)
    if gains == "fixed":
        beta = even
        chi = np.where(connected, P.chi_fixed, 0.0)
    else:
        # the shares D_i / D; the last connected unit takes the rest (1 - the others),
        # so that they sum to 1 exactly
        last = connected & (np.cumsum(connected[::-1], axis=0)[::-1] == 1)
        frac = np.where(connected & ~last, Di / np.where(spread, D, 1.0), 0.0)
        beta = np.where(last, 1.0 - frac.sum(axis=0), frac)
        beta = np.where(spread, beta, even)
        chi = recover_gains(P, beta, connected)
    # mu^s = chi_i beta_i Delta^s = Delta^s / K (common to the connected units;
    # read off the first battery, which is always connected)
    K = 1.0 / (chi[0] * beta[0])
    t = np.clip(0.5 * K * (P.mu_min + P.mu_max) - 0.5 * D, -D, 0.0)
    out: dict[str, np.ndarray] = {}
    for n, U in enumerate(order):
        out[f"u_{U.name}"] = np.where(connected[n], p_hi[n] - beta[n] * t, 0.0)
        out[f"chi_{U.name}"] = chi[n]
        for s, delta in (("high", t), ("low", t + D)):
            out[f"d_{U.name}_{s}"] = beta[n] * delta
    for s, delta in (("high", t), ("low", t + D)):
        out[f"mu_{s}"] = delta / K
    return out
