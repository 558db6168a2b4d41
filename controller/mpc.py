"""The minmax MPC of the paper (Problem 1) in receding horizon, with fallbacks.

``MinmaxMPC.solve`` never raises inside the closed loop for solver trouble. The
decision records the path that produced it:

1. ``optimal``: Problem 1 solved with gap <= ``settings.gap``;
2. ``time_limit``: the time limit hit with a feasible incumbent (its gap is kept);
   ``work_limit`` likewise for a node or solution limit set through the backend's
   options (a limit that, unlike time, gives the same plan on every machine);
3. ``soft``: Problem 1 infeasible or failed; the softened problem (slacks on the
   state bounds (3b), the frequency band (13) and load shedding in (6a), exact L1
   penalties) solved instead. ``relaxation`` says by how much bounds were relaxed;
4. ``shifted``: the previous plan shifted by one step (its first input reused when
   it has run out);
5. ``heuristic``: no plan yet: FC on at its maximum with battery setpoint 0 and
   no curtailment, fixed gains.

Invalid *arguments* (wrong lengths, NaN, low > high) do raise
:class:`controller.parameters.ParameterError`: that is a caller bug, not solver
trouble.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from microgrid import Topology, paper

from . import roles
from .backends import APPLICABLE, BackendUnavailable, RawResult, make_backend
from .decision import Decision
from .parameters import MicrogridParameters, ParameterError, SolverSettings
from .problem import Problem1, Program
from .registry import Configuration, ControllerType

# how far a backend's point may violate a constraint (relative to max(1, |bound|)), a
# bound or integrality and still be applied: above SCIP's feastol 1e-7 and its
# integrality tolerance 1e-6 times the largest big-M coefficient (4 pu)
FEASIBILITY_TOL = 1e-5
# how far the tie-break stage may raise the minmax cost above a bound z: z (1 + 1e-7)
# + 1e-9, the cost to the solver's numerics. z is the optimum point's cost; where
# that stage is infeasible (the point is feasible only to SCIP's feastol 1e-7, and
# the plans of its FC commitment that the stage accepts cost more, by up to a
# relative 7e-6 measured), z is instead the least cost of Problem 1 with that
# commitment fixed, solved again (MinmaxMPC._tie_break)
TIE_BREAK_REL, TIE_BREAK_ABS = 1e-7, 1e-9
# how a step's inputs came about (Decision.path, module docstring); the first is
# the step decided as intended, the others are its fallbacks
PATHS = ("optimal", "time_limit", "work_limit", "soft", "shifted", "heuristic")


def _vector(name: str, value, J: int, lo: float = 0.0) -> np.ndarray:
    given = np.asarray(value, dtype=object).ravel()
    if any(isinstance(v, bool | np.bool_) for v in given):  # a bound is no True
        raise ParameterError(f"{name} must be a sequence of {J} numbers, not booleans")
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a sequence of {J} numbers") from None
    if arr.shape != (J,):
        raise ParameterError(f"{name} must have length J = {J}, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} contains NaN or infinite values")
    if np.any(arr < lo - 1e-12):
        raise ParameterError(f"{name} must be >= {lo:g}, got min {arr.min():g}")
    return arr


def checked_state(T: Topology, x0, delta_prev, **state) -> dict[str, dict[str, Any]]:
    """The measured state as mappings by unit name, by its role's keyword, each value
    checked (a bad one raises ParameterError naming it): the batteries' states of
    charge ``x0`` (pu h), the switched units' previous on/off bits ``delta_prev``
    and every other role's (``on_time``, h, of a unit with a minimum up time):
    :func:`controller.roles.checked_state`."""
    return roles.checked_state(T, dict(x0=x0, delta_prev=delta_prev, **state))


class MinmaxMPC:
    """Robust minmax MPC with fixed or adaptive droop gains.

    >>> mpc = MinmaxMPC(MicrogridParameters(), gains="adaptive", solver="scip")
    >>> d = mpc.solve(x0=0.3, delta_prev=1, w_PV_low=[0]*6, w_PV_high=[0]*6,
    ...               w_L_low=[0.8]*6, w_L_high=[1.0]*6)      # doctest: +SKIP

    ``topology`` (default: the paper's, :func:`microgrid.paper`) lists
    the grid-forming units; with several batteries or FCs, ``x0`` and
    ``delta_prev`` are mappings by unit name.
    """

    def __init__(self, params: MicrogridParameters | None = None, gains: str = "adaptive",
                 solver: str | None = None, settings: SolverSettings | None = None,
                 formulation: str | None = None, topology: Topology | None = None):
        if gains not in ("adaptive", "fixed"):
            raise ParameterError(f"gains = {gains!r} must be 'adaptive' or 'fixed'")
        self.params = params or MicrogridParameters()
        settings = settings or SolverSettings()
        if solver is not None and solver != settings.backend:
            settings = SolverSettings(**{**settings.__dict__, "backend": solver})
        if formulation is not None and formulation != settings.formulation:
            settings = SolverSettings(**{**settings.__dict__, "formulation": formulation})
        self.settings = settings
        self.gains = gains
        self.topology = topology if topology is not None else paper()
        self.problem = self.make_problem()
        self._tie = self.make_tie_break()
        # Problem 1 with the optimum's commitment fixed: the tie-break stage's bound
        # where the optimum's point is feasible only to tolerance (built when needed)
        self._commit: Problem1 | None = None
        self._soft: Program | None = None
        try:
            self.backend = make_backend(settings)
        except BackendUnavailable as exc:
            raise ParameterError(f"solver {settings.backend!r} is unavailable: {exc}") from None
        self._last: Decision | None = None
        self._last_x: np.ndarray | None = None
        self._shift = 0

    def make_problem(self, soft: bool = False) -> Program:
        """The problem solved at every step (``soft``: its softened fallback). A
        controller stating another problem (:class:`controller.scenario.ScenarioMPC`)
        overrides this and keeps everything else: fallbacks, checks, records."""
        if not soft:
            return Problem1(self.params, self.gains, formulation=self.settings.formulation,
                            topology=self.topology)
        return Problem1(self.params, self.gains, soft=True,
                        formulation=self.settings.formulation, topology=self.topology,
                        soft_penalty=self.settings.soft_penalty,
                        shed_penalty=self.settings.shed_penalty)

    def make_tie_break(self) -> Problem1 | None:
        """The tie-break stage (docs/controller.md): a Pareto robustly optimal plan
        among the optima; None where it is off."""
        if self.settings.tie_break and self.settings.formulation == "shares":
            return Problem1(self.params, self.gains, tie_break=True, topology=self.topology)
        return None

    @property
    def soft_problem(self) -> Program:
        if self._soft is None:
            self._soft = self.make_problem(soft=True)
        return self._soft

    @property
    def commitment_problem(self) -> Problem1:
        """Problem 1 with the FC commitment fixed (built when first needed)."""
        if self._commit is None:
            self._commit = Problem1(self.params, self.gains, topology=self.topology,
                                    fixed_commitment=True)
        return self._commit

    def reset(self) -> None:
        """Forget the previous plan (no warm start, no shifted fallback)."""
        self._last, self._last_x, self._shift = None, None, 0

    @property
    def last_point(self) -> np.ndarray | None:
        """The solution vector of Problem 1 (``problem.names``) of the last solve
        that was not a fallback to the previous plan or the heuristic."""
        return None if self._last_x is None else self._last_x.copy()

    def plan_state(self) -> dict[str, np.ndarray]:
        """What the next solve depends on besides its arguments (the previous plan,
        for the warm start and the shifted fallback), as named arrays for a
        checkpoint: ``shift``, ``x`` (if any) and ``last.<field>`` (if any)."""
        out = {"shift": np.asarray(self._shift)}
        if self._last_x is not None:
            out["x"] = self._last_x.copy()
        if self._last is not None:
            out.update(self._last.to_arrays("last."))
        return out

    def restore_plan(self, state: Mapping[str, np.ndarray]) -> None:
        """Continue from a :meth:`plan_state` (e.g. when resuming a killed run)."""
        self._shift = int(state["shift"])
        self._last_x = np.array(state["x"]) if "x" in state else None
        self._last = Decision.from_arrays(state, "last.") if "last.path" in state else None

    # -- the step ----------------------------------------------------------------------
    def solve(self, x0, delta_prev, w_PV_low, w_PV_high, w_L_low, w_L_high,
              **state) -> Decision:
        """Solve Problem 1 at one step for the forecast intervals of the J steps.

        ``x0``: the batteries' states of charge (pu h), ``delta_prev``: the switched
        units' on/off bits of the previous step; a number each for the paper's
        topology, else mappings by unit name. ``state``: the other roles' states
        (``on_time`` of a unit with a minimum up time, :mod:`microgrid.roles`)."""
        return self.solve_vector(self.instance_vector(x0, delta_prev, w_PV_low, w_PV_high,
                                                      w_L_low, w_L_high, **state))

    def solve_vector(self, pvec: np.ndarray) -> Decision:
        """One step for the instance with parameter vector ``pvec`` of
        :attr:`problem`: the solve, the tie-break and the fallbacks."""
        t0 = time.perf_counter()
        warm = self._warm_start(self.problem) if self.settings.warm_start else None
        messages = []
        raw = self._attempt(self.problem, pvec, warm, messages)
        if self._certified(self.problem, raw, pvec, messages):
            tie = "off"
            if self._tie is not None:
                raw, tie = self._tie_break(raw, pvec, messages)
            d = self._decision(self.problem, raw, raw.status, t0, pvec)
            d.tie_break = tie
        else:
            raw = self._attempt(self.soft_problem, pvec, None, messages)
            if self._certified(self.soft_problem, raw, pvec, messages):
                d = self._decision(self.soft_problem, raw, "soft", t0, pvec)
            elif self._last is not None:
                d = self._shifted(t0)
            else:
                d = self._heuristic(t0)
        d.message = "; ".join(messages + ([d.message] if d.message else []))
        if d.path not in ("shifted", "heuristic"):
            self._last, self._shift = d, 0
        return d

    def checked_state(self, x0, delta_prev, **state) -> dict[str, dict[str, Any]]:
        """:func:`checked_state` for this controller's microgrid."""
        return checked_state(self.topology, x0, delta_prev, **state)

    def instance_vector(self, x0, delta_prev, w_PV_low, w_PV_high, w_L_low,
                        w_L_high, **state) -> np.ndarray:
        """The parameter vector of Problem 1 that :meth:`solve` solves for these
        arguments: each checked (a bad one raises ParameterError naming it), the PV
        bounds clipped to p_PV_max."""
        J, P = self.params.J, self.params
        state = self.checked_state(x0, delta_prev, **state)
        w = {n: _vector(n, v, J) for n, v in (("w_PV_low", w_PV_low), ("w_PV_high", w_PV_high),
                                              ("w_L_low", w_L_low), ("w_L_high", w_L_high))}
        for kind in ("PV", "L"):
            lo, hi = w[f"w_{kind}_low"], w[f"w_{kind}_high"]
            if np.any(lo > hi + 1e-12):
                j = int(np.argmax(lo > hi))
                raise ParameterError(f"w_{kind}_low[{j}] = {lo[j]:g} exceeds "
                                     f"w_{kind}_high[{j}] = {hi[j]:g}")
        # PV availability beyond the unit's rating cannot be used: clip to p_PV_max
        for n in ("w_PV_low", "w_PV_high"):
            w[n] = np.minimum(w[n], P.p_PV_max)
        return self.problem.parameter_vector(w_PV_low=w["w_PV_low"], w_PV_high=w["w_PV_high"],
                                             w_L_low=w["w_L_low"], w_L_high=w["w_L_high"],
                                             **state)

    def _attempt(self, problem: Program, pvec, warm, messages) -> RawResult | None:
        try:
            raw = self.backend.solve(problem, pvec, warm)
        except Exception as exc:  # numerical trouble inside a backend: fall back
            messages.append(f"{self.backend.name} failed on {'soft' if problem.soft else 'nominal'}"
                            f" problem: {type(exc).__name__}: {exc}")
            return None
        if raw.status not in APPLICABLE:
            messages.append(f"{'soft' if problem.soft else 'nominal'} problem: {raw.message}")
        return raw

    def _tie_break(self, raw: RawResult, pvec: np.ndarray,
                   messages: list[str]) -> tuple[RawResult, str]:
        """The optimal plan of the optimum's FC commitment that is cheapest in both
        cases (docs/controller.md, Derivations), and "applied"; the optimum's point and
        "failed" where that stage fails."""
        x = self.problem.polish(np.asarray(raw.x, dtype=float))
        n = len(self.problem.names)
        spent = solver = 0.0
        tie, notes = None, []
        for attempt in ("optimum", "commitment"):
            if attempt == "optimum":
                z = self.problem.objective(x, pvec)
            else:
                # the least cost of Problem 1 with this commitment, as the same
                # solver and tolerances reach it: a bound the stage can meet
                commit = self.commitment_problem
                cvec = commit.commitment_vector(pvec, x)
                again = self._attempt(commit, cvec, None, notes)
                if again is not None:
                    spent, solver = spent + again.time, solver + again.solver_time
                if not self._certified(commit, again, cvec, notes):
                    break
                z = commit.objective(commit.polish(np.asarray(again.x)), cvec)
            tvec = self._tie.tie_break_vector(pvec, x, z * (1 + TIE_BREAK_REL) + TIE_BREAK_ABS)
            tried: list[str] = []
            tie = self._attempt(self._tie, tvec, None, tried)
            if tie is not None:
                spent, solver = spent + tie.time, solver + tie.solver_time
            if self._certified(self._tie, tie, tvec, tried):
                break
            notes += [f"tie-break stage with the {attempt}'s cost as bound: {m}" for m in tried]
            tie = None
        if tie is None:
            messages.extend([*notes, "tie-break stage not applied"])
            return raw, "failed"
        if attempt == "commitment":
            messages.append("tie-break stage applied with the bound of Problem 1 solved again "
                            "with the optimum's FC commitment fixed")
        x2 = np.asarray(tie.x, dtype=float)[:n]
        worst, what = self.problem.violation(x2, pvec)
        if worst > FEASIBILITY_TOL:
            messages.append(f"tie-break point violates {what} by {worst:.3g}; not applied")
            return raw, "failed"
        # the objective is Problem 1's at this point: _decision evaluates it
        return RawResult(x2, raw.objective, raw.status, raw.gap, raw.time + spent,
                         raw.solver_time + solver, raw.message), "applied"

    def _certified(self, problem: Program, raw: RawResult | None, pvec: np.ndarray,
                   messages: list[str]) -> bool:
        """A plan is applied only if its point satisfies every constraint, bound and
        integrality of the problem (within FEASIBILITY_TOL), whatever the backend said."""
        if raw is None or raw.status not in APPLICABLE or raw.x is None:
            return False
        worst, what = problem.violation(np.asarray(raw.x, dtype=float), pvec)
        if worst > FEASIBILITY_TOL:
            messages.append(f"{'soft' if problem.soft else 'nominal'} problem: "
                            f"{self.backend.name} returned a point that violates {what} by "
                            f"{worst:.3g} ({raw.message}); not applied")
            return False
        return True

    def _warm_start(self, problem: Program) -> np.ndarray | None:
        """The previous solution shifted by one step (last step repeated)."""
        if self._last_x is None or self._last_x.shape != (len(problem.names),):
            return None
        J = self.params.J
        prev = dict(zip(problem.names, self._last_x, strict=True))
        guess = np.empty(len(problem.names))
        for i, name in enumerate(problem.names):
            base, idx = name[:-1].split("[")
            j = int(idx)
            src = min(j + 1, J if base.startswith("x_") else J - 1)
            guess[i] = prev.get(f"{base}[{src}]", prev[name])
        return guess

    # -- building decisions --------------------------------------------------------------
    def _decision(self, problem: Program, raw: RawResult, path: str, t0: float,
                  pvec: np.ndarray) -> Decision:
        raw.x = problem.polish(raw.x)
        raw.objective = problem.objective(raw.x, pvec)
        traj = problem.trajectories(raw.x)
        relaxation: dict[str, float] = {}
        if problem.soft:
            ix, x, P = problem.index, raw.x, self.params
            for key, base in (("x", "slack_x"), ("shed", "shed")):
                vals = [x[i] for n, i in ix.items() if n.startswith(base + "_")]
                relaxation[key] = float(max(vals)) if vals else 0.0
            # how far the planned mu^sigma (as applied) leave the band (13)
            mu = np.concatenate([traj["mu_high"], traj["mu_low"]])
            relaxation["mu"] = float(max(0.0, np.max(mu) - P.mu_max, P.mu_min - np.min(mu)))
        if problem is self.problem:
            self._last_x = raw.x.copy()
        return Decision(**self._step(traj, 0), objective=float(raw.objective),
                        status=raw.status, gap=float(raw.gap),
                        solve_time=time.perf_counter() - t0, path=path, relaxation=relaxation,
                        message="", trajectories=traj)

    def _step(self, tr: dict[str, np.ndarray], j: int) -> dict:
        """The inputs of step j of a plan's trajectories (Decision's unit fields)."""
        T = self.topology
        delta = {U.name: int(tr[f"delta_{U.name}"][j] > 0.5) for U in T.switched}
        return dict(u={U.name: float(tr[f"u_{U.name}"][j]) if delta.get(U.name, 1) else 0.0
                       for U in T.units},
                    u_PV=float(tr["u_PV"][j]), delta=delta,
                    chi={U.name: float(tr[f"chi_{U.name}"][j]) for U in T.units})

    def _shifted(self, t0: float) -> Decision:
        last = self._last
        self._shift += 1
        j = min(self._shift, self.params.J - 1)
        tr = last.trajectories
        return Decision(**self._step(tr, j), objective=math.nan, status="fallback",
                        gap=math.nan, solve_time=time.perf_counter() - t0, path="shifted",
                        message=f"step {j} of the plan from {self._shift} step(s) ago",
                        trajectories={k: v.copy() for k, v in tr.items()})

    def _heuristic(self, t0: float) -> Decision:
        P, T = self.params, self.topology
        return Decision(u={**{U.name: U.p_max for U in T.switched},
                           **{U.name: 0.0 for U in T.storage}}, u_PV=P.p_PV_max,
                        delta={U.name: 1 for U in T.switched},
                        chi={U.name: P.chi_fixed for U in T.units}, objective=math.nan,
                        status="fallback", gap=math.nan, solve_time=time.perf_counter() - t0,
                        path="heuristic", message="no previous plan: FC at maximum")


CONTROLLER = ControllerType(
    name="minmax",
    build=lambda c: MinmaxMPC(c.microgrid, gains=c.configuration.gains, settings=c.solver,
                              topology=c.topology),
    # the paper's two; two baselines that are the same Problem 1 with degenerate
    # bounds: certainty equivalence (the scenarios' median) and perfect foresight
    configurations=(
        Configuration("adaptive", "adaptive", "interval", "#1f77b4",
                      "the paper's MPC with adaptive droop gains"),
        Configuration("fixed", "fixed", "interval", "#ff7f0e",
                      "the paper's MPC with every gain at chi_fixed"),
        Configuration("adaptive_ce", "adaptive", "median", "#2ca02c",
                      "adaptive gains planning for the scenarios' median"),
        Configuration("adaptive_prescient", "adaptive", "prescient", "#9467bd",
                      "adaptive gains planning for the realised values"),
    ),
    roles=("storage", "switched", "up_time"),
    paths=PATHS, decided=("optimal",))
