"""Problem 1 of the paper (minmax MPC), written once in CasADi.

:class:`Problem1` states every constraint (1)-(6), (10)-(13) and the cost
(14)-(20) as one CasADi expression graph in the decision vector ``x`` and a
parameter vector ``p`` (measured state, previous FC state, forecast bounds).
Backends receive this one formulation. Bonmin takes the graph itself; SCIP and
Gurobi take :class:`QCQP` data that :meth:`Problem1.qcqp` extracts from the graph
exactly: every constraint is at most quadratic, so its constant, its gradient at
0 and its (constant) Hessian define it. The extraction checks that.

Cases sigma (README, "Our readings of the paper"): ``high`` pairs w_PV^high with w_L^low (largest
surplus), ``low`` pairs w_PV^low with w_L^high (largest deficit).

The sharing (10)-(13) (formulation ``"shares"``, the default, see
:data:`SHARES_NOTE`): the gains chi_F, chi_B, the frequency deviations mu^sigma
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
MPC 8-11x faster per instance with SCIP (README, "Speed").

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

from .parameters import MicrogridParameters

SIGMAS = ("high", "low")
FORMULATIONS = ("shares", "paper")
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


class _Builder:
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


class Problem1:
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
        exactly onto the powers of the two cases (:data:`SHARES_NOTE`), where it is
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
                 cuts: bool = True, formulation: str = "shares", tie_break: bool = False):
        if gains not in ("adaptive", "fixed"):
            raise ValueError(f"gains = {gains!r} must be 'adaptive' or 'fixed'")
        if formulation not in FORMULATIONS:
            raise ValueError(f"formulation = {formulation!r} must be one of "
                             f"{', '.join(FORMULATIONS)}")
        if tie_break and (soft or formulation != "shares"):
            raise ValueError("the tie-break stage is defined for the nominal shares form")
        self.params, self.gains, self.soft, self.cuts = params, gains, soft, cuts
        self.formulation, self.tie_break = formulation, tie_break
        shares = formulation == "shares"
        # the only non-convex terms: chi_B d_B and chi_F d_F of the paper's adaptive form
        self.convex = shares or gains == "fixed"
        P, J = params, params.J
        b = _Builder()

        # parameters: x(k), delta_F(k-1), forecast bounds
        x0 = ca.SX.sym("x0")
        dprev = ca.SX.sym("delta_F_prev")
        w = {n: ca.SX.sym(n, J) for n in ("w_PV_low", "w_PV_high", "w_L_low", "w_L_high")}
        self.p = ca.vertcat(x0, dprev, w["w_PV_low"], w["w_PV_high"], w["w_L_low"],
                            w["w_L_high"])
        w_pv = {"high": w["w_PV_high"], "low": w["w_PV_low"]}
        w_l = {"high": w["w_L_low"], "low": w["w_L_high"]}

        chi_lo = P.chi_min if gains == "adaptive" else P.chi_fixed
        chi_hi = P.chi_max if gains == "adaptive" else P.chi_fixed
        # softened, mu may leave its band; mu = chi_B d_B still bounds it physically
        mu_soft = chi_hi * (P.p_B_max - P.p_B_min)
        # d_i = p_i - u_i = mu / chi_i, (10)-(13): d_i in [mu_min, mu_max] / chi_lo,
        # intersected with what the unit's range allows
        d_rng = {"B": P.p_B_max - P.p_B_min, "F": P.p_F_max}
        d_lo = {i: max(P.mu_min / chi_lo, -r) for i, r in d_rng.items()}
        d_hi = {i: min(P.mu_max / chi_lo, r) for i, r in d_rng.items()}
        if soft:
            d_lo = {i: -r for i, r in d_rng.items()}
            d_hi = dict(d_rng)

        cost_terms, stage_costs = [], []
        x_prev = {s: x0 for s in SIGMAS}
        delta_prev = dprev
        for j in range(J):
            if not shares:  # "shares": u_F, u_B are recovered after the solve
                u_F = b.var(f"u_F[{j}]", 0.0, P.p_F_max)
                u_B = b.var(f"u_B[{j}]", P.p_B_min, P.p_B_max)              # (4b)
            u_PV = b.var(f"u_PV[{j}]", P.p_PV_min, P.p_PV_max)              # (1b)
            d_F = b.var(f"delta_F[{j}]", 0.0, 1.0, integer=True)
            if not shares:  # "shares": the gains are recovered after the solve
                if gains == "fixed":
                    chi_F = chi_B = P.chi_fixed
                else:
                    chi_F = b.var(f"chi_F[{j}]", P.chi_min, P.chi_max)      # (12a)
                    chi_B = b.var(f"chi_B[{j}]", P.chi_min, P.chi_max)      # (12b)
            sw = b.var(f"switch[{j}]", 0.0, 1.0)
            t = b.var(f"t[{j}]", 0.0, np.inf)
            if not shares:
                b.le(d_F * P.p_F_min - u_F)                                  # (5b)
                b.le(u_F - P.p_F_max * d_F)
            b.ge(sw - (d_F - delta_prev))                                    # (15), linear
            b.ge(sw - (delta_prev - d_F))
            ordered = {}
            for s in SIGMAS:
                p_F = b.var(f"p_F_{s}[{j}]", 0.0, P.p_F_max)
                p_B = b.var(f"p_B_{s}[{j}]", P.p_B_min, P.p_B_max)          # (4a)
                p_PV = b.var(f"p_PV_{s}[{j}]", P.p_PV_min, P.p_PV_max)      # (1a)
                d_PV = b.var(f"delta_PV_{s}[{j}]", 0.0, 1.0, integer=True)
                x_next = b.var(f"x_{s}[{j + 1}]", -np.inf if soft else P.x_min,
                               np.inf if soft else P.x_max)                 # (3b)
                wpv, wl = w_pv[s][j], w_l[s][j]
                # (2): p_PV = min(u_PV, w_PV) by big-M. delta_PV = 1 forces p_PV =
                # w_PV, so (2a) needs M_PV >= u_PV - w_PV, u_PV <= p_PV_max;
                # delta_PV = 0 forces p_PV = u_PV, so (2b) needs m_PV <= u_PV - w_PV,
                # u_PV >= p_PV_min. The tightest constants max(0, p_PV_max - w_PV),
                # min(0, p_PV_min - w_PV), kept BIG_M_FLOOR away from zero: a
                # coefficient that crosses zero (night / day) would force SCIP's
                # persistent model to be rebuilt (backends._ScipModel), and the
                # unit's full range as a constant big-M lets the integrality
                # tolerance undercut the optimum by 3e-6 (a test against Gurobi)
                M_PV = ca.fmax(BIG_M_FLOOR, P.p_PV_max - wpv)
                m_PV = ca.fmin(-BIG_M_FLOOR, P.p_PV_min - wpv)
                b.le(u_PV - M_PV * d_PV - p_PV)                              # (2a)
                b.le(p_PV - u_PV)
                b.le(wpv + m_PV * (1 - d_PV) - p_PV)                         # (2b)
                b.le(p_PV - wpv)
                # curtailed PV w_PV - p_PV (>= 0 by (2)) as a variable: the forecast
                # then enters linear rows only, the quadratic cost rows are constant
                curt = b.var(f"curt_{s}[{j}]", 0.0, P.p_PV_max)
                b.eq(curt + p_PV - wpv)
                b.eq(x_next - x_prev[s] + P.dT * p_B)                        # (3a)
                b.le(d_F * P.p_F_min - p_F)                                  # (5a)
                b.le(p_F - P.p_F_max * d_F)
                if soft:
                    shed = b.var(f"shed_{s}[{j}]", 0.0, np.inf)
                    b.eq(p_F + p_B + p_PV + shed - wl)                       # (6a) softened
                    sx = b.var(f"slack_x_{s}[{j + 1}]", 0.0, np.inf)
                    b.ge(x_next + sx, P.x_min)
                    b.le(x_next - sx, P.x_max)
                    cost_terms.append(soft_penalty * sx + shed_penalty * shed)
                else:
                    b.eq(p_F + p_B + p_PV - wl)                              # (6a)
                if shares:
                    ordered[s] = (p_B, p_F)
                else:
                    dev_B = b.var(f"d_B_{s}[{j}]", d_lo["B"], d_hi["B"])
                    dev_F = b.var(f"d_F_{s}[{j}]", d_lo["F"], d_hi["F"])
                    b.eq(dev_B - (p_B - u_B))
                    b.eq(dev_F - (p_F - u_F))
                    mu = b.var(f"mu_{s}[{j}]", *((-mu_soft, mu_soft) if soft else
                                                 (P.mu_min, P.mu_max)))     # (13)
                    if soft:
                        smu = b.var(f"slack_mu_{s}[{j}]", 0.0, np.inf)
                        b.ge(mu + smu, P.mu_min)
                        b.le(mu - smu, P.mu_max)
                        cost_terms.append(soft_penalty * smu)
                    b.eq(chi_B * dev_B - mu)                                 # (10)
                    # (11a-d), tightest big-Ms M_F = mu_max, m_F = mu_min
                    # (MicrogridParameters.M_F): with delta_F = 0, p_F = u_F = 0 and
                    # (11c,d) reduce to m_F <= mu <= M_F, i.e. (13).
                    mF, MF = (-mu_soft, mu_soft) if soft else (P.m_F, P.M_F)
                    for row in sharing_big_m(chi_F * dev_F, mu, d_F, mF, MF):
                        b.le(row)                                            # (11a-d)
                    ordered[s] = (mu, dev_B, dev_F)
                # stage cost (14)-(18); t >= l^sigma (19)
                l_s = (P.c_Fru * d_F + P.c_Fru_lin * p_F + P.c_Fsw * sw
                       + P.c_B * p_B**2 + P.c_PV * curt**2)
                b.ge(t - l_s)
                stage_costs.append((j, l_s))
                x_prev[s] = x_next
            if shares:
                # (10)-(13), (4b), (5b) projected onto the case powers (SHARES_NOTE):
                # each unit's difference between the cases D_i is >= 0, at most W (the
                # band (13); softened: W + the slack) and D_B / D_F lies in
                # [chi_lo / chi_hi, chi_hi / chi_lo] when the FC is on (D_F = 0 when off)
                D_B = ordered["low"][0] - ordered["high"][0]
                D_F = ordered["low"][1] - ordered["high"][1]
                W = (P.mu_max - P.mu_min) / chi_lo
                M_s = P.p_B_max - P.p_B_min
                r = chi_lo / chi_hi
                b.ge(D_B)
                b.ge(D_F)
                b.ge(D_B - r * D_F)
                b.ge(D_F - r * D_B + r * M_s * (1 - d_F))
                if soft:
                    # the two cases' slacks of (13) add up to the excess of the larger
                    # share over the band: s = max(0, chi_lo max(D_B, D_F) - (mu_max -
                    # mu_min)), split evenly by recover_setpoints
                    smu = b.var(f"slack_mu[{j}]", 0.0, np.inf)
                    b.le(chi_lo * D_B - smu, P.mu_max - P.mu_min)
                    b.le(chi_lo * D_F - smu, P.mu_max - P.mu_min)
                    cost_terms.append(soft_penalty * smu)
                else:
                    b.le(D_B, W)
                    b.le(D_F, W)
            elif cuts and not soft:
                # valid ordering of the cases (module docstring): Delta^high <= Delta^low
                # and every unit takes a positive share, so mu, d_B, d_F are ordered too
                for hi_v, lo_v in zip(ordered["high"], ordered["low"], strict=True):
                    b.le(hi_v - lo_v)
            cost_terms.append(P.gamma ** (j + 1) * t)                        # (20)
            delta_prev = d_F

        f = ca.sum1(ca.vertcat(*cost_terms))
        if tie_break:
            # TIE_BREAK_NOTE: keep the cost within z, fix the binaries, and minimise
            # the cost of both cases (a Pareto robustly optimal plan)
            z = ca.SX.sym("z")
            n_int = sum(b.integer)
            # the integers' values are parameters that fix their bounds (bounds())
            self.p = ca.vertcat(self.p, z, ca.SX.sym("integers", n_int))
            b.le(f - z)
            e_terms = []
            for n, (j, l_s) in enumerate(stage_costs):
                e = b.var(f"e[{n}]", 0.0, np.inf)
                b.ge(e - l_s)
                e_terms.append(P.gamma ** (j + 1) * e)
            f = ca.sum1(ca.vertcat(*e_terms))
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

    def trajectories(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Named trajectories of a solution vector, gains and mu included."""
        P, J, ix = self.params, self.params.J, self.index

        def series(base: str, start: int = 0) -> np.ndarray:
            return np.array([x[ix[f"{base}[{j}]"]] for j in range(start, start + J)])

        tr: dict[str, np.ndarray] = {n: series(n) for n in
                                     ("u_PV", "delta_F", "t", "switch")}
        on = np.round(tr["delta_F"]) > 0.5
        tr["delta_F"] = on.astype(float)
        for s in SIGMAS:
            for n in ("p_F", "p_B", "p_PV", "delta_PV"):
                tr[f"{n}_{s}"] = series(f"{n}_{s}")
            tr[f"x_{s}"] = np.concatenate([[np.nan], series(f"x_{s}", 1)])
        if self.formulation == "shares":
            tr.update(recover_setpoints(P, tr, on, self.gains))
            return tr
        tr["u_F"], tr["u_B"] = series("u_F"), series("u_B")
        for s in SIGMAS:
            for n in ("d_B", "d_F", "mu"):
                tr[f"{n}_{s}"] = series(f"{n}_{s}")
        if self.gains == "fixed":
            chi_F = chi_B = np.full(J, P.chi_fixed)
        else:
            chi_F, chi_B = series("chi_F"), series("chi_B")
        tr["chi_F"] = np.where(on, chi_F, 0.0)
        tr["chi_B"] = chi_B
        return tr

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
        stage, where the integers are fixed to the values at the end of ``pvec``."""
        if not self.tie_break:
            return self.lbx, self.ubx
        n_int = int(self.integer.sum())
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        lbx[self.integer] = ubx[self.integer] = np.asarray(pvec, dtype=float)[-n_int:]
        return lbx, ubx

    def tie_break_vector(self, pvec: np.ndarray, x: np.ndarray, z: float) -> np.ndarray:
        """Parameters of the tie-break stage: the instance's, the cost bound z and
        the integers of ``x`` (a point of the nominal problem, same variable order)."""
        return np.concatenate([pvec, [z], np.round(x[self.integer[: len(x)]])])

    def parameter_vector(self, x0: float, delta_F_prev: int, w_PV_low, w_PV_high, w_L_low,
                         w_L_high) -> np.ndarray:
        return np.concatenate([[x0, delta_F_prev], w_PV_low, w_PV_high, w_L_low, w_L_high])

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
                    lbg=self.lbg, ubg=self.ubg, convex=self.convex)


PROJECTION_NOTE = """
chi and mu occur only in (10)-(13). With the FC on, (10)-(11) say
chi_B d_B^s = mu^s = chi_F d_F^s for both cases s; so d_B^s = alpha Delta^s and
d_F^s = (1 - alpha) Delta^s with Delta^s = d_B^s + d_F^s and the common share
alpha = chi_F / (chi_F + chi_B). (12) holds for some gains with this alpha iff
alpha in [chi_min, chi_max] / (chi_min + chi_max). Writing K = 1/chi_F + 1/chi_B,
mu^s = Delta^s / K, and the gains realising alpha are 1/chi_B = alpha K,
1/chi_F = (1 - alpha) K for K in [max(1/(chi_max alpha), 1/(chi_max (1 - alpha))),
min(1/(chi_min alpha), 1/(chi_min (1 - alpha)))]. (13) then holds for some such K
iff chi_min d_i^s in [mu_min, mu_max] for both units. With the FC off, d_F = 0,
d_B = Delta and (13) holds for some chi_B iff chi_min d_B in [mu_min, mu_max].
So (10)-(13) are equivalent to: alpha in its interval, d_B = alpha Delta when on,
chi_min d_i in [mu_min, mu_max]. The cost does not involve chi or mu. Of the gains
that realise a solution, recover_gains picks the smallest (largest K): the smallest
frequency deviation |mu| and the most damping for the same power sharing.
"""


# below this spread D (pu) between the cases the share alpha is not determined
SPREAD_TOL = 1e-7


def recover_gains(P: MicrogridParameters, alpha: np.ndarray, on: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Smallest droop gains (chi_F, chi_B) that realise ``alpha`` = chi_F / (chi_F +
    chi_B), the battery's share of the deviation (d_B = alpha Delta).

    See :data:`PROJECTION_NOTE`: K = min(1/(chi_min alpha), 1/(chi_min (1 - alpha)))
    so the unit carrying the larger share runs at chi_min. FC off: chi_B = chi_min.
    """
    alpha = np.clip(alpha, P.chi_min / (P.chi_min + P.chi_max),
                    P.chi_max / (P.chi_min + P.chi_max))
    K = np.minimum(1 / (P.chi_min * alpha), 1 / (P.chi_min * (1 - alpha)))
    chi_B = np.where(on, 1 / (alpha * K), P.chi_min)
    chi_F = np.where(on, 1 / ((1 - alpha) * K), 0.0)
    return chi_F, chi_B


SHARES_NOTE = """
The sharing (10)-(13) projected onto the powers of the two cases (formulation
"shares", the default). Write D_i = p_i^low - p_i^high for unit i (B, F) and
D = D_B + D_F: by the balance (6a), D = (w_L^high - w_L^low) - (p_PV^low - p_PV^high)
>= 0, a difference of inputs. With the FC on, PROJECTION_NOTE gives
d_i^s = beta_i Delta^s with beta_B = alpha, beta_F = 1 - alpha and
Delta^low - Delta^high = D, so D_B = alpha D and D_F = (1 - alpha) D: alpha exists
in its interval iff D_B, D_F >= 0 and (chi_min / chi_max) D_F <= D_B <=
(chi_max / chi_min) D_F: linear. The setpoints add one free number per step, the
slide t = Delta^high (u_i = p_i^high - beta_i t). (13) holds for some gains iff
chi_min d_i^s in [mu_min, mu_max], i.e. t and t + D in beta_i^-1 [mu_min, mu_max] /
chi_min for both units. Moving t into [-D, 0] only relaxes these, and for t in
[-D, 0] each u_i is a convex combination of p_i^high and p_i^low, so (4b) and (5b)
hold whenever (4a) and (5a) do. A t in [-D, 0] meeting the band exists iff
beta_i D <= W = (mu_max - mu_min) / chi_min for both units, i.e. D_B <= W and
D_F <= W (the condition across the units is implied). With the FC off, d_F = 0,
D_B = D and the same argument gives D_B <= W. Fixed gains: alpha = 1/2 and chi_min
becomes chi_fixed. So (10)-(13), (4b), (5b) are equivalent to linear constraints on
the case powers: Problem 1 with adaptive gains is a convex MIQCP, no harder than the
fixed one. Nothing in the cost depends on u_F, u_B or the gains.

recover_setpoints picks, among the setpoints and gains that realise a solution, the
smallest gains (recover_gains) and the slide that centres the two cases' frequency
deviations in the band: mu^high + mu^low = mu_min + mu_max (for the symmetric band
u_i = (p_i^high + p_i^low) / 2, the powers at the centre of the forecast interval).
Where D = 0 (no spread), alpha is not determined by the powers; alpha = 1/2 is used.
"""


TIE_BREAK_NOTE = """
The optimum of Problem 1 is rarely unique: the minmax cost (19)-(20) sees only
the worse case of each step, so the other case's powers (usually sigma = high)
may vary at the same cost, and with them the share alpha of the case difference
and the gains. A solver returns a vertex of that face, often one where a unit
takes 91 % of the difference at chi_max, which in the plant gives the largest
update transients. The tie-break stage (MinmaxMPC, both configurations, the same
rule for both) picks a Pareto robustly optimal plan: with the binaries of the
optimum fixed and the minmax cost kept within the gap (sum gamma^(j+1) t_j <= z =
the optimal value (1 + 1e-7)), it minimises sum_j gamma^(j+1) (l^high(j) +
l^low(j)), the cost of both cases: no other optimal plan is cheaper in one case
without being dearer in the other. A convex QCQP without branching; the cost
the MPC reports is that of Problem 1.
"""


def recover_setpoints(P: MicrogridParameters, tr: dict[str, np.ndarray], on: np.ndarray,
                      gains: str) -> dict[str, np.ndarray]:
    """Setpoints u_F, u_B, gains chi_F, chi_B, deviations d_i^s and mu^s that realise
    the case powers of a "shares" solution (:data:`SHARES_NOTE`)."""
    pBh, pBl, pFh, pFl = tr["p_B_high"], tr["p_B_low"], tr["p_F_high"], tr["p_F_low"]
    pFh, pFl = np.where(on, pFh, 0.0), np.where(on, pFl, 0.0)
    DB, DF = np.maximum(pBl - pBh, 0.0), np.maximum(pFl - pFh, 0.0)
    D = DB + DF
    spread = D > SPREAD_TOL
    if gains == "fixed":
        alpha = np.full(len(D), 0.5)
        chi_F = np.where(on, P.chi_fixed, 0.0)
        chi_B = np.full(len(D), P.chi_fixed)
    else:
        alpha = np.where(spread, DB / np.where(spread, D, 1.0), 0.5)
        chi_F, chi_B = recover_gains(P, alpha, on)
    beta_B = np.where(on, alpha, 1.0)
    beta_F = 1.0 - beta_B
    K = 1.0 / (chi_B * beta_B)                   # mu^s = Delta^s / K
    t = np.clip(0.5 * K * (P.mu_min + P.mu_max) - 0.5 * D, -D, 0.0)
    out = {"u_B": pBh - beta_B * t, "u_F": np.where(on, pFh - beta_F * t, 0.0),
           "chi_F": np.where(on, chi_F, 0.0), "chi_B": chi_B}
    for s, delta in (("high", t), ("low", t + D)):
        out[f"d_B_{s}"] = beta_B * delta
        out[f"d_F_{s}"] = beta_F * delta
        out[f"mu_{s}"] = delta / K
    return out
