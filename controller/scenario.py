"""A multi-scenario MPC: the expected cost over K of the forecaster's scenarios.

Problem 1 plans for the two corners of the forecast intervals and minimises the
worse of them. The scenario MPC (as in multi-stage or tree-based stochastic MPC:
do-mpc's multi-stage MPC; Velarde et al., "On the comparison of stochastic model
predictive control strategies applied to a hydrogen-based microgrid") keeps K
scenarios s of (PV availability, load) over the horizon, each a row of the
forecaster's draws, and minimises the mean of their costs (14)-(20):

    min (1/K) sum_s sum_j gamma^(j+1) l^s(j)

subject to Problem 1's limits in every scenario: the PV law (2), the SoC (3),
the units' bounds (4)-(5), the balance (6a) and the sharing (10)-(13), each
scenario with its own deviations d_i^s = p_i^s - u_i and its own mu^s, so
chi_i d_i^s = mu^s for every connected unit i in every scenario.

**Robust horizon.** The inputs (setpoints u_i, gains chi_i, the PV limit u_PV,
the FCs' on/off bits) are common to all scenarios for the first R steps; from
step R on each scenario has its own (non-anticipativity only where the future
is not yet known). R = J shares them over the whole horizon, as Problem 1 does;
R = 1 is do-mpc's default robust horizon. With its own inputs a scenario knows
its PV and load, so its setpoints can equal its powers: the sharing (10)-(13)
then holds with mu = 0 and the PV law with u_PV = p_PV <= w_PV, and neither is
stated beyond step R (an exact projection, not an approximation).

**The sharing.** Problem 1's convex projection (docs/controller.md) rests on
two cases: two points (Delta^sigma, d_i^sigma) always lie on a line through
the origin, so only the slope range (the gains) and the band remain, both
linear. It does not extend to K >= 3 scenarios: the K points must lie on one
line whose slope is a decision, a bilinear condition. The products can still
be made few. With beta_i = (1/chi_i) / sum_k (1/chi_k) the share of a connected
unit (0 for an FC that is off; the shares sum to 1 and their ratios lie in
[chi_min / chi_max, chi_max / chi_min]), synchronized motion (8)-(9) gives

    d_i^s = beta_i (w_L^s - p_PV^s - U),   U = sum_k u_k,

and p_PV^s = w_PV^s where the PV law's bit delta_PV^s is 1, u_PV where it is 0.
So beta_i p_PV^s = w_PV^s v_i^s + q_i - y_i^s with v_i^s = delta_PV^s beta_i and
y_i^s = delta_PV^s q_i (a binary times a bounded variable: three exact linear
rows each), q_i = beta_i u_PV and g_i = beta_i U: two bilinear rows per unit and
common step, however many scenarios, and every other row linear. The smallest
gains that realise the shares (:func:`controller.problem.recover_gains`) give
mu^s = chi_min max_i d_i^s, so the band (13) is chi_min d_i^s in [mu_min,
mu_max], the bounds of d. With adaptive gains the problem is a non-convex MIQCP
that SCIP solves globally (spatial branching on the 2 n R products) to the same
gap as Problem 1; with fixed gains every row is linear (d_i^s = mu^s / chi) and it
is a convex MIQCP. The powers fix the setpoints only up to a move along the
droop lines (u_i + beta_i c), which :meth:`ScenarioProblem.trajectories` uses to
centre the scenarios' mu in the band.

**Worst case in place of the mean** (``risk = "worst"``): t_j >= l^s(j) for every
s and the cost sum_j gamma^(j+1) t_j. Given Problem 1's two corners as its
scenarios and R = J this is Problem 1 (tests/test_scenario.py checks the optima
agree).

Softened variant: the same slacks as Problem 1's (the state bounds, the band,
load shedding), in every scenario, each with the exact L1 penalty (summed over
the scenarios, not averaged, so a penalty outweighs what one scenario's
violation could save in the mean). The load served is w_L^s - shed^s, so with
adaptive gains the sharing gains z_i^s = beta_i shed^s, one product per unit,
scenario and common step, beside the same q_i, g_i; z_i^s <= shed^s holds in
the relaxation, so where nothing is shed they cost the search nothing. The same
deviations stated as d_i^s = beta_i Delta^s, Delta^s their sum
(``soft_sharing = "delta"``), have as many products and a far weaker
relaxation (``benchmarks/controller_speed.py --soft``).

No tie-break stage: Problem 1's exists because the worst case leaves the better
case's cost free among the optima; the mean weighs every scenario's cost.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from microgrid import Topology, check_number, paper
from microgrid.roles import STORAGE, SWITCHED

from . import roles
from .decision import Decision
from .mpc import PATHS, MinmaxMPC
from .parameters import MicrogridParameters, ParameterError, SolverSettings
from .problem import (
    Bounds,
    Builder,
    Program,
    case_rows,
    curtailment,
    deviations,
    droop_rows,
    left_sum,
    pv_law_rows,
    recover_gains,
    setpoint_rows,
    stage_cost,
    switching_rows,
)
from .registry import Configuration, ControllerType, Section

RISKS = ("expected", "worst")
# the softened sharing with adaptive gains: z_i = beta_i shed (the form used) or
# d_i = beta_i Delta (as many products, a far weaker relaxation: a benchmark lever)
SOFT_SHARINGS = ("shed", "delta")


@dataclass(frozen=True)
class ScenarioSettings:
    """The scenario MPC's ``[scenario]``: ``K`` scenarios (the first K of the
    forecaster's draws) and the robust horizon (steps whose inputs all scenarios
    share: 1 .. J)."""

    # both measured on 2011 (scripts/controller_tuning.py scenario, docs/results/
    # controllers.md): K = 5 is within its bootstrap interval of K = 100, and the
    # robust horizon J moves no energy beyond its interval at six times the median
    # solve time (benchmarks/controller_speed.py --levers)
    K: int = 5
    robust_horizon: int = 1

    def __post_init__(self) -> None:
        check_number("K", self.K, 1, 1000, integer=True)
        check_number("robust_horizon", self.robust_horizon, 1, 48, integer=True)


def soft_band(b: Builder, P: MicrogridParameters, dev: dict, tag: str,
              soft_penalty: float):
    """The band (13) of one scenario's step with adaptive gains, softened: with the
    smallest gains it is chi_min d_i in [mu_min, mu_max] for every unit (module
    docstring), here with one slack for the scenario; returns its penalty term."""
    smu = b.var(f"slack_mu{tag}", 0.0, np.inf)
    for d in dev.values():
        b.ge(P.chi_min * d + smu, P.mu_min)
        b.le(P.chi_min * d - smu, P.mu_max)
    return soft_penalty * smu


class ScenarioProblem(Program):
    """The scenario MPC's problem for one configuration (module docstring).

    Parameters: the batteries' x0, the FCs' previous bits, then the K x J PV
    availabilities and the K x J loads, scenario by scenario
    (:meth:`parameter_vector`)."""

    def __init__(self, params: MicrogridParameters, gains: str = "adaptive", K: int = 10,
                 robust_horizon: int = 1, risk: str = "expected", soft: bool = False,
                 soft_penalty: float = 1e3, shed_penalty: float = 1e4,
                 topology: Topology | None = None, soft_sharing: str = "shed"):
        if soft_sharing not in SOFT_SHARINGS:
            raise ValueError(f"soft_sharing = {soft_sharing!r} must be one of "
                             f"{', '.join(SOFT_SHARINGS)}")
        if gains not in ("adaptive", "fixed"):
            raise ValueError(f"gains = {gains!r} must be 'adaptive' or 'fixed'")
        if risk not in RISKS:
            raise ValueError(f"risk = {risk!r} must be one of {', '.join(RISKS)}")
        P, J = params, params.J
        if not 1 <= robust_horizon <= J:
            raise ValueError(f"robust_horizon = {robust_horizon} must lie in [1, J = {J}]")
        self.params, self.gains, self.soft, self.risk = params, gains, soft, risk
        self.K, self.R = K, R = int(K), int(robust_horizon)
        self.topology = T = topology if topology is not None else paper()
        self.convex = gains == "fixed"
        # SCIP's model changed in place only where convex (Program.persistent):
        # benchmarks/controller_speed.py --levers times the rebuild
        self.persistent = self.convex
        fcs, bats = T.switched, T.storage
        order = T.sharing_order     # the sharing rows' order, as in Problem1
        delta_form = soft and soft_sharing == "delta"
        b = Builder()
        par = roles.parameters(T, P)   # every role's state, as in Problem1
        x0, dprev = par[STORAGE.name], par[SWITCHED.name]
        w_pv, w_l = ca.SX.sym("w_PV", K * J), ca.SX.sym("w_L", K * J)
        self.p = ca.vertcat(*(v for r in par.values() for v in r.values()), w_pv, w_l)
        B = Bounds(P, T, gains, soft)

        # the inputs common to all scenarios over the robust horizon
        common = []
        products: dict[tuple[str, int], tuple] = {}
        before = dict(dprev)
        for j in range(R):
            u = {U.name: b.var(f"u_{U.name}[{j}]", U.p_lo, U.p_max) for U in order}  # (4b)
            u_PV = b.var(f"u_PV[{j}]", P.p_PV_min, P.p_PV_max)                      # (1b)
            dlt = {U.name: b.var(f"delta_{U.name}[{j}]", 0.0, 1.0, integer=True) for U in fcs}
            if gains == "fixed":
                chi = dict.fromkeys((U.name for U in order), P.chi_fixed)
            else:
                # the gains as shares beta_i = (1/chi_i) / sum_k (1/chi_k) of the
                # connected units (module docstring): they sum to 1, an FC that is
                # off has none, and their ratios are those the gain range (12) allows
                chi = {U.name: b.var(f"beta_{U.name}[{j}]", 0.0, 1.0) for U in order}
                b.eq(left_sum(list(chi.values())), 1.0)
                r = P.chi_min / P.chi_max
                for U in fcs:
                    b.le(chi[U.name] - dlt[U.name])
                # the common products: q_i = beta_i u_PV and g_i = beta_i U, U the
                # sum of the setpoints (module docstring, "The sharing")
                U_lo = sum(V.p_lo for V in order)
                U_hi = sum(V.p_max for V in order)
                total_u = left_sum([u[V.name] for V in order])
                for U in order if not delta_form else ():
                    q = b.var(f"q_{U.name}[{j}]", 0.0, P.p_PV_max)
                    g = b.var(f"g_{U.name}[{j}]", min(0.0, U_lo), max(0.0, U_hi))
                    b.eq(q - chi[U.name] * u_PV)
                    b.eq(g - chi[U.name] * total_u)
                    products[(U.name, j)] = (q, g)
                for U in order:
                    for V in order:
                        if V is not U:
                            row = chi[U.name] - r * chi[V.name]
                            if U.switched:
                                row = row + r * (1 - dlt[U.name])
                            b.ge(row)
            sw = {U.name: b.var(f"switch_{U.name}[{j}]", 0.0, 1.0) for U in fcs}
            for U in fcs:
                setpoint_rows(b, U, u, dlt)                                       # (5b)
                switching_rows(b, U, sw, dlt, before)                             # (15)
            roles.commitment_rows(b, T, P, j, [c[2] for c in common] + [dlt], dprev, par)
            common.append((u, u_PV, dlt, chi, sw))
            before = dlt

        cost_terms, worst_t = [], []
        if risk == "worst":
            worst_t = [b.var(f"t[{j}]", 0.0, np.inf) for j in range(J)]
            cost_terms += [P.gamma ** (j + 1) * worst_t[j] for j in range(J)]
        for s in range(K):
            x_prev = dict(x0)
            delta_prev: dict = {}
            bits = [c[2] for c in common]  # the scenario's on/off bits, common ones first
            for j in range(J):
                wpv, wl = w_pv[s * J + j], w_l[s * J + j]
                tag = f"_s{s}[{j}]"
                if j < R:
                    u, u_PV, dlt, chi, sw = common[j]
                else:
                    # the scenario's own commitment from step R on
                    prev = common[R - 1][2] if j == R else delta_prev
                    dlt = {U.name: b.var(f"delta_{U.name}{tag}", 0.0, 1.0, integer=True)
                           for U in fcs}
                    sw = {U.name: b.var(f"switch_{U.name}{tag}", 0.0, 1.0) for U in fcs}
                    for U in fcs:
                        switching_rows(b, U, sw, dlt, prev)                       # (15)
                    bits.append(dlt)
                    roles.commitment_rows(b, T, P, j, bits, dprev, par)
                p = {U.name: b.var(f"p_{U.name}{tag}", U.p_lo, U.p_max) for U in order}
                p_PV = b.var(f"p_PV{tag}", P.p_PV_min, P.p_PV_max)                # (1a)
                if j < R:
                    d_PV = b.var(f"delta_PV{tag}", 0.0, 1.0, integer=True)
                    pv_law_rows(b, P, u_PV, p_PV, d_PV, wpv)                      # (2)
                else:
                    # the scenario's own u_PV: any p_PV <= w_PV (module docstring)
                    b.le(p_PV - wpv)
                curt = curtailment(b, P, tag, p_PV, wpv)
                x_next = {U.name: b.var(f"x_{U.name}_s{s}[{j + 1}]", *B.soc(U))  # (3b)
                          for U in bats}
                penalty, shed = case_rows(b, P, T, f"s{s}", j, p, p_PV, x_prev, x_next, dlt,
                                          wl, soft, soft_penalty, shed_penalty)  # (3a), (5a), (6a)
                if penalty is not None:
                    cost_terms.append(penalty)
                if j < R:
                    # the scenario's own sharing of the common inputs, (10)-(13)
                    dev = deviations(b, B, order, tag, p, u)
                    if gains == "adaptive" and not delta_form:
                        # d_i^s = beta_i (w_L^s - shed^s - p_PV^s - U), p_PV^s = w_PV^s
                        # where delta_PV^s = 1 and u_PV where 0: with v_i^s = delta_PV^s
                        # beta_i and y_i^s = delta_PV^s q_i (exact big-M rows of a
                        # binary times a bounded variable) every row is linear but
                        # the common q_i, g_i (module docstring, "The sharing") and,
                        # softened, z_i^s = beta_i shed^s
                        if soft:
                            z = {U.name: b.var(f"z_{U.name}{tag}", 0.0, np.inf)
                                 for U in order}
                            for U in order:
                                b.eq(z[U.name] - chi[U.name] * shed)
                            # implied by sum_i beta_i = 1; stated for the relaxation
                            b.eq(left_sum(list(z.values())) - shed)
                        for U in order:
                            n = U.name
                            q, g = products[(n, j)]
                            v = b.var(f"v_{n}{tag}", 0.0, 1.0)
                            y = b.var(f"y_{n}{tag}", 0.0, P.p_PV_max)
                            b.le(v - chi[n])
                            b.le(v - d_PV)
                            b.ge(v - chi[n] - d_PV, -1.0)
                            b.le(y - q)
                            b.le(y - P.p_PV_max * d_PV)
                            b.ge(y - q - P.p_PV_max * d_PV, -P.p_PV_max)
                            served = chi[n] * wl - z[n] if soft else chi[n] * wl
                            b.eq(dev[n] - (served - wpv * v - q + y - g))         # (10)-(12)
                        if soft:
                            cost_terms.append(soft_band(b, P, dev, tag, soft_penalty))
                    elif gains == "adaptive":
                        # the lever: d_i^s = beta_i Delta^s, Delta^s the sum of the
                        # deviations, the band as above
                        total = b.var(f"Delta{tag}", -sum(U.spread for U in order),
                                      sum(U.spread for U in order))
                        b.eq(left_sum(list(dev.values())) - total)
                        for U in order:
                            b.eq(dev[U.name] - chi[U.name] * total)               # (10)-(12)
                        cost_terms.append(soft_band(b, P, dev, tag, soft_penalty))
                    else:
                        _, penalty = droop_rows(b, P, T, f"s{s}", j, dev, chi, dlt, soft,
                                                B.mu_soft, soft_penalty)          # (10)-(13)
                        if penalty is not None:
                            cost_terms.append(penalty)
                l_s = stage_cost(P, T, p, dlt, sw, curt)
                if risk == "worst":
                    b.ge(worst_t[j] - l_s)                                        # (19)
                else:
                    t = b.var(f"t{tag}", 0.0, np.inf)
                    b.ge(t - l_s)
                    cost_terms.append(P.gamma ** (j + 1) / K * t)                 # the mean
                x_prev, delta_prev = x_next, dlt
        self.store_graph(b, ca.sum1(ca.vertcat(*cost_terms)))

    def parameter_vector(self, x0, delta_prev, w_PV: np.ndarray, w_L: np.ndarray,
                         **state) -> np.ndarray:
        """The parameters of an instance: every role's state by unit name (as
        :meth:`Problem1.parameter_vector <controller.problem.Problem1.parameter_vector>`),
        then the K x J scenarios of PV availability and of load, row by row."""
        state = roles.checked_state(self.topology, dict(x0=x0, delta_prev=delta_prev,
                                                        **state))
        return np.concatenate([roles.parameter_values(self.topology, self.params, state),
                               np.asarray(w_PV, dtype=float).ravel(),
                               np.asarray(w_L, dtype=float).ravel()]).astype(float)

    def scenario_series(self, x: np.ndarray, base: str, start: int = 0) -> np.ndarray:
        """A variable of every scenario over the horizon, (K, J), e.g. ``p_B``
        (``start = 1`` for the states x_<battery>, whose entry j is step j + 1)."""
        ix, J = self.index, self.params.J
        return np.array([[x[ix[f"{base}_s{s}[{j}]"]] for j in range(start, start + J)]
                         for s in range(self.K)])

    def trajectories(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The common inputs (``u_<unit>``, ``chi_<unit>``, 0 while an FC is off,
        ``delta_<fc>``, ``u_PV``) over the robust horizon, the last of them repeated
        beyond it (where each scenario has its own: the shifted fallback then keeps
        the last common inputs), and the envelope of the scenarios in Problem 1's
        case names: ``high`` the surplus side (least unit power, most PV, fullest
        battery, lowest mu), ``low`` the deficit side."""
        P, J, R, ix, T = self.params, self.params.J, self.R, self.index, self.topology

        def common(base: str) -> np.ndarray:
            v = np.array([x[ix[f"{base}[{j}]"]] for j in range(R)])
            return np.concatenate([v, np.repeat(v[-1:], J - R)])

        tr: dict[str, np.ndarray] = {"u_PV": common("u_PV")}
        on = {U.name: np.round(common(f"delta_{U.name}")) > 0.5 for U in T.switched}
        for U in T.switched:
            tr[f"delta_{U.name}"] = on[U.name].astype(float)
        order = T.sharing_order
        connected = np.array([on[U.name] if U.switched else np.ones(J, dtype=bool)
                              for U in order])
        if self.gains == "fixed":
            beta = np.where(connected, 1.0 / connected.sum(axis=0), 0.0)
            chi = np.where(connected, P.chi_fixed, 0.0)
        else:
            beta = np.array([common(f"beta_{U.name}") for U in order])
            chi = recover_gains(P, beta, connected)
        u = np.array([common(f"u_{U.name}") for U in order])
        # mu^s = chi_i d_i^s, read off the first battery (always connected); beyond R
        # each scenario has its own setpoints and mu = 0
        mu = np.zeros((self.K, J))
        B = T.storage[0].name
        mu[:, :R] = chi[0][:R] * np.array([[x[ix[f"d_{B}_s{s}[{j}]"]] for j in range(R)]
                                           for s in range(self.K)])
        # the powers fix the setpoints only up to a move along the droop lines, u_i +
        # beta_i c (the cost does not see it): the move that centres the scenarios'
        # mu in the band (13), as far as the setpoints' bounds (4b), (5b) and the
        # band allow (c = 0, the solver's point, always does)
        for j in range(R):
            kappa = chi[0][j] * beta[0][j]
            lo, hi = -np.inf, np.inf
            for n, U in enumerate(order):
                if beta[n][j] > 1e-12 and connected[n][j]:
                    low = U.p_min if U.switched else U.p_lo
                    lo = max(lo, (low - u[n][j]) / beta[n][j])
                    hi = min(hi, (U.p_max - u[n][j]) / beta[n][j])
            if not self.soft:
                lo = max(lo, (mu[:, j].max() - P.mu_max) / kappa)
                hi = min(hi, (mu[:, j].min() - P.mu_min) / kappa)
            mid = 0.5 * (mu[:, j].max() + mu[:, j].min()) - 0.5 * (P.mu_min + P.mu_max)
            c = float(np.clip(mid / kappa, min(lo, 0.0), max(hi, 0.0)))
            u[:, j] = np.where(connected[:, j], u[:, j] + beta[:, j] * c, u[:, j])
            mu[:, j] -= kappa * c
        u[:, R:] = u[:, R - 1:R]
        for n, U in enumerate(order):
            tr[f"u_{U.name}"] = u[n]
            tr[f"chi_{U.name}"] = chi[n]
        for U in T.units:
            p = self.scenario_series(x, f"p_{U.name}")
            tr[f"p_{U.name}_high"], tr[f"p_{U.name}_low"] = p.min(axis=0), p.max(axis=0)
        pv = self.scenario_series(x, "p_PV")
        tr["p_PV_high"], tr["p_PV_low"] = pv.max(axis=0), pv.min(axis=0)
        for U in T.storage:
            xs = self.scenario_series(x, f"x_{U.name}", 1)
            for s, v in (("high", xs.max(axis=0)), ("low", xs.min(axis=0))):
                tr[f"x_{U.name}_{s}"] = np.concatenate([[np.nan], v])
        tr["mu_high"], tr["mu_low"] = mu.min(axis=0), mu.max(axis=0)
        return tr


class ScenarioMPC(MinmaxMPC):
    """The multi-scenario MPC (module docstring) in receding horizon, with the
    fallbacks, checks and records of :class:`~controller.mpc.MinmaxMPC`.

    >>> mpc = ScenarioMPC(MicrogridParameters(), gains="adaptive")
    >>> d = mpc.solve(x0=0.3, delta_prev=1, w_PV=pv[:5], w_L=load[:5])  # doctest: +SKIP

    ``w_PV`` and ``w_L`` are (K, J): scenario s is row s of both."""

    def __init__(self, params: MicrogridParameters | None = None, gains: str = "adaptive",
                 settings: SolverSettings | None = None, topology: Topology | None = None,
                 scenario: ScenarioSettings | None = None, risk: str = "expected",
                 problem_class: Callable[..., ScenarioProblem] = ScenarioProblem):
        self.scenario = scenario or ScenarioSettings()
        self.risk = risk
        # what states the problem: ScenarioProblem, or a variant of it (a lever of
        # benchmarks/controller_speed.py), called with ScenarioProblem's arguments
        self.problem_class = problem_class
        params = params or MicrogridParameters()
        if self.scenario.robust_horizon > params.J:
            raise ParameterError(f"robust_horizon = {self.scenario.robust_horizon} must not "
                                 f"exceed the horizon J = {params.J}")
        super().__init__(params, gains, settings=settings, topology=topology)

    def make_problem(self, soft: bool = False) -> ScenarioProblem:
        s = self.settings
        return self.problem_class(self.params, self.gains, self.scenario.K,
                                  self.scenario.robust_horizon, self.risk, soft=soft,
                                  soft_penalty=s.soft_penalty, shed_penalty=s.shed_penalty,
                                  topology=self.topology)

    def make_tie_break(self) -> None:
        return None  # the mean leaves no scenario's cost free (module docstring)

    def solve(self, x0, delta_prev, w_PV, w_L, **state) -> Decision:
        """One step for the K scenarios ``w_PV``, ``w_L`` (K x J, pu); ``state`` as
        :meth:`MinmaxMPC.solve <controller.mpc.MinmaxMPC.solve>`."""
        return self.solve_vector(self.instance_vector(x0, delta_prev, w_PV, w_L, **state))

    def instance_vector(self, x0, delta_prev, w_PV, w_L, **state) -> np.ndarray:
        """The parameter vector for these arguments, each checked (a bad one raises
        ParameterError naming it), PV clipped to p_PV_max."""
        state = self.checked_state(x0, delta_prev, **state)
        shape = (self.scenario.K, self.params.J)
        w = {}
        for name, v in (("w_PV", w_PV), ("w_L", w_L)):
            try:
                a = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(f"{name} must be a {shape[0]} x {shape[1]} array of "
                                     "numbers") from None
            if a.shape != shape:
                raise ParameterError(f"{name} must have shape K x J = {shape}, got {a.shape}")
            if not np.all(np.isfinite(a)) or np.any(a < -1e-12):
                raise ParameterError(f"{name} must be finite and >= 0")
            w[name] = np.maximum(a, 0.0)
        return self.problem.parameter_vector(w_PV=np.minimum(w["w_PV"], self.params.p_PV_max),
                                             w_L=w["w_L"], **state)


def _check(sc: ScenarioSettings, sections) -> None:
    """[scenario] against the draws and the horizon it plans over."""
    n, J = sections["forecast"].n_scenarios, sections["microgrid"].J
    if n < sc.K:
        raise ValueError(f"[scenario] K = {sc.K} must not exceed the scenarios drawn, "
                         f"[forecast] n_scenarios = {n}")
    if sc.robust_horizon > J:
        raise ValueError(f"[scenario] robust_horizon = {sc.robust_horizon} must not exceed "
                         f"the horizon [microgrid] J = {J}")


CONTROLLER = ControllerType(
    name="scenario",
    build=lambda c: ScenarioMPC(c.microgrid, gains=c.configuration.gains, settings=c.solver,
                                topology=c.topology, scenario=c.settings),
    configurations=(
        Configuration("scenario", "adaptive", "scenarios", "#8c564b",
                      "the multi-scenario MPC with adaptive gains"),
        Configuration("scenario_fixed", "fixed", "scenarios", "#e377c2",
                      "the multi-scenario MPC with fixed gains"),
    ),
    # the same backends and fallbacks as Problem 1's MPC
    roles=("storage", "switched", "up_time"),
    paths=PATHS, decided=("optimal",),
    section=Section("scenario", ScenarioSettings, {
        "K": ("1", "[1, 1000]", "Scenario MPC: scenarios planned with, the first K of "
              "the [forecast] draws (so at most n_scenarios)"),
        "robust_horizon": ("1", "[1, 48]", "Scenario MPC: steps whose inputs all scenarios "
                           "share, at most [microgrid] J; each scenario has its own after"),
    }),
    check=_check, scenarios=lambda sc: sc.K)
