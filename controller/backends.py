"""Solver backends. Each receives the one formulation of a
:class:`controller.problem.Program` (Problem 1, or the scenario MPC's problem):
SCIP and Gurobi its exact QCQP data, Bonmin its CasADi graph. None of them
restates the model.

- ``scip``: PySCIPOpt, branch-and-bound (spatial where the paper's bilinear form
  is solved), **global**; reports the optimality gap.
- ``bonmin``: CasADi's Bonmin plugin (B-BB). Global for a convex problem (the
  default "shares" form of either configuration, the fixed-gain paper form), but
  only **local** for the paper's bilinear adaptive form (it trusts Ipopt's local
  optima at each node); reports no gap.
- ``gurobi``: optional (``pip install gurobipy``; its size-limited pip licence
  covers this problem). Global (``NonConvex = 2`` for the bilinear form).

:attr:`controller.problem.QCQP.convex` tells a backend which kind it has.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from .parameters import ParameterError, SolverSettings
from .problem import QCQP, Program

# a solve cut short with an incumbent: by the time limit, or by a work limit (nodes,
# solutions, stalled nodes) set through [solver] options. A work limit does not
# depend on the machine's speed, so a run limited that way is the same everywhere
STOPPED = ("time_limit", "work_limit")
APPLICABLE = ("optimal", *STOPPED)
SCIP_WORK_LIMITS = ("nodelimit", "totalnodelimit", "stallnodelimit", "sollimit",
                    "bestsollimit")


@dataclass
class RawResult:
    x: np.ndarray | None
    objective: float
    status: str          # optimal | time_limit | work_limit | infeasible | error
    gap: float           # relative gap (nan where the backend has none)
    time: float          # wall time in the backend, model building included
    solver_time: float   # the solver's own time
    message: str = ""

    def __post_init__(self) -> None:
        if self.status in STOPPED and self.x is None:
            self.status = "error"  # a limit hit without an incumbent gives no plan


class BackendUnavailable(RuntimeError):  # noqa: N818 (reads as a state, not an error kind)
    """The backend's package is not installed."""


def _rows(data: QCQP):
    """Per constraint: (linear indices, linear values, quadratic (j, k, v) list)."""
    A = data.A
    quad: dict[int, list[tuple[int, int, float]]] = {}
    for r, j, k, v in zip(data.q_row, data.q_j, data.q_k, data.q_val, strict=True):
        if v != 0.0:
            quad.setdefault(int(r), []).append((int(j), int(k), float(v)))
    for i in range(data.m):
        lo, hi = A.indptr[i], A.indptr[i + 1]
        yield i, A.indices[lo:hi], A.data[lo:hi], quad.get(i, [])


@contextlib.contextmanager
def _quiet_fd():
    """Silence C-level stdout (Bonmin and Ipopt print regardless of options)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)


# SCIP settings that crash the process (a segmentation fault inside
# Model.optimize, found with PySCIPOpt 6.3 / SCIP 10.0), refused before a run
# starts: parameter -> (the values that crash, what happens)
SCIP_CRASHES = {
    "presolving/maxrounds": ((0,), "SCIP crashes (segmentation fault) solving the "
                             "tie-break's bilinear problem without presolving; use 1 or more"),
}


class ScipBackend:
    name = "scip"

    def __init__(self, settings: SolverSettings):
        from pyscipopt import Model

        self.settings = settings
        self._models: dict[int, _ScipModel] = {}
        self.builds = self.updates = 0  # how the models of the solves came about
        probe = Model()  # refuse unknown options now, not at every step of a run
        probe.hideOutput()
        for k, v in settings.options.items():
            crashes, why = SCIP_CRASHES.get(k, ((), ""))
            if not isinstance(v, bool) and v in crashes:
                raise ParameterError(f"[solver] options: {k} = {v!r} is refused: {why}")
            try:
                probe.setParam(k, v)
            except (LookupError, ValueError, TypeError) as exc:
                raise ParameterError(f"[solver] options: {k} = {v!r} is not a valid SCIP "
                                     f"parameter setting ({exc})") from None

    def configure(self, model) -> None:
        """Hook for subclasses: change SCIP settings (emphases, plugins) of a model
        when it is built; a persistent model keeps them for every later solve."""

    def solve(self, problem: Program, pvec: np.ndarray, warm: np.ndarray | None) -> RawResult:
        t0 = time.perf_counter()
        data = problem.qcqp(pvec)
        try:
            return self._solve(problem, data, warm, t0)
        except BaseException:
            # a model left half changed or mid-solve must not serve the next instance
            self._models.pop(id(problem), None)
            raise

    def _solve(self, problem: Program, data: QCQP, warm: np.ndarray | None,
               t0: float) -> RawResult:
        cached = self._models.get(id(problem))
        if warm is not None:
            # SCIP keeps partial solutions across freeTransform (and refuses more
            # once its store is full): a warm start gets a model of its own
            rec = _ScipModel(problem, data, self, persistent=False)
            self.builds += 1
        elif (cached is not None and cached.problem is problem and problem.persistent
              and cached.update(data)):
            rec = cached
            self.updates += 1
        else:
            rec = self._models[id(problem)] = _ScipModel(problem, data, self)
            self.builds += 1
        m, xs = rec.model, rec.xs
        if warm is not None:
            sol = m.createPartialSol()
            for j in np.flatnonzero(data.integer):
                m.setSolVal(sol, xs[j], float(round(warm[j])))
            m.addSol(sol)
        m.optimize()
        status = m.getStatus()
        x, obj, gap = None, np.nan, np.nan
        if m.getNSols() > 0:
            best = m.getBestSol()
            x = np.array([m.getSolVal(best, v) for v in xs])
            obj = m.getSolObjVal(best)
            gap = m.getGap()
        kind = {"optimal": "optimal", "gaplimit": "optimal", "timelimit": "time_limit",
                "infeasible": "infeasible", **dict.fromkeys(SCIP_WORK_LIMITS, "work_limit")
                }.get(status, "error")
        return RawResult(x, obj, kind, gap, time.perf_counter() - t0, m.getSolvingTime(),
                         f"SCIP status {status}")


class _ScipModel:
    """One SCIP model per problem, built once and then changed in place between
    instances (the persistent-model lever, docs/benchmarks.md): after freeTransform,
    the sides, the variable bounds and the linear coefficients that depend on the
    parameters are changed. The model is rebuilt whenever that would not give
    the same original problem as building it afresh (a coefficient that becomes
    zero or nonzero, since a fresh build drops zeros; any change in a quadratic
    row's coefficients or in the objective), so a solve never depends on the
    instances before it (tests/test_mpc.py checks this bit for bit)."""

    def __init__(self, problem: Program, data: QCQP, backend: ScipBackend,
                 persistent: bool = True):
        from pyscipopt import SCIP_PARAMSETTING, Model, quicksum

        self.problem = problem
        m = self.model = Model()
        m.hideOutput()
        settings = backend.settings
        m.setParam("limits/time", settings.time_limit)
        m.setParam("limits/gap", settings.gap)
        m.setParam("randomization/randomseedshift", 0)
        # SCIP's own SIGINT handler would swallow Ctrl-C and end the solve early as
        # "userinterrupt"; the run's handler stops the whole run instead
        m.setParam("misc/catchctrlc", False)
        if persistent:
            # a persistent model must not remember earlier instances' solutions: SCIP
            # keeps them in the original problem across freeTransform and starts from
            # any that is still feasible (a flipped delta_prev made 6 of 20 solves
            # differ from a fresh model's). The same limit caps partial solutions,
            # so a warm-started model (used once) keeps the default
            m.setParam("limits/maxorigsol", 0)
        if data.tuning == "lean":
            # measured on benchmarks/mpc_speed.py (docs/benchmarks.md): on the convex
            # MIQCP SCIP's primal heuristics (undercover, sub-NLP, RENS) cost more
            # than they find, and the aggregation (c-MIR) separator runs 100 root
            # rounds on the outer approximation of the quadratic cost: both off
            # halve the mean time and cut the maximum 5-15x; the node LPs find the
            # incumbents. The same holds for the scenario MPC with adaptive gains
            # (two products per unit and common step; benchmarks/controller_speed.py
            # --levers times it with the "bilinear" tuning, docs/benchmarks.md)
            m.setHeuristics(SCIP_PARAMSETTING.OFF)
            m.setParam("separating/aggregation/freq", -1)
        else:
            # the paper's bilinear form: the RLT separator closes the bilinear gap
            # where defaults stall
            m.setParam("separating/rlt/freq", 1)
        # SCIP's default 1e-6 lets the point undercut the optimum by a relative 6e-6
        # on small objectives (a test against Bonmin found it); 1e-7 does not
        m.setParam("numerics/feastol", 1e-7)
        for k, v in settings.options.items():
            m.setParam(k, v)
        self.xs = xs = [m.addVar(name=n, vtype="B" if b else "C", lb=_finite(lo), ub=_finite(hi))
                        for n, lo, hi, b in zip(data.names, data.lbx, data.ubx, data.integer,
                                                strict=True)]
        self.conss = []
        quad_rows = set()
        for i, idx, vals, quad in _rows(data):
            expr = quicksum(float(v) * xs[j] for j, v in zip(idx, vals, strict=True))
            if quad:
                expr = expr + quicksum(v * xs[j] * xs[k] for j, k, v in quad)
                quad_rows.add(i)
            lo, hi = data.lbg[i] - data.g0[i], data.ubg[i] - data.g0[i]
            if lo == hi:
                self.conss.append(m.addCons(expr == lo))
            elif np.isfinite(lo):
                self.conss.append(m.addCons(expr >= lo))
            else:
                self.conss.append(m.addCons(expr <= hi))
        nz = np.flatnonzero(data.c)
        m.setObjective(quicksum(float(data.c[j]) * xs[j] for j in nz), "minimize")
        if data.c0:
            m.addObjoffset(data.c0)
        backend.configure(m)
        # what a later instance may change in place
        rows = np.repeat(np.arange(data.m), np.diff(data.A.indptr))
        self.in_quad = np.isin(rows, list(quad_rows))
        self.rows = rows
        self.data = data

    def update(self, new: QCQP) -> bool:
        """Change the model to ``new``'s instance in place; False where that could
        differ from a fresh build (the caller rebuilds)."""
        old = self.data
        A0, A1 = old.A, new.A
        if (A0.shape != A1.shape or not np.array_equal(A0.indptr, A1.indptr)
                or not np.array_equal(A0.indices, A1.indices)
                or not np.array_equal(A0.data != 0, A1.data != 0)
                or not np.array_equal(old.c, new.c) or old.c0 != new.c0
                or not np.array_equal(old.q_val, new.q_val)):
            return False
        changed = np.flatnonzero(A0.data != A1.data)
        if np.any(self.in_quad[changed]):
            return False
        m, xs = self.model, self.xs
        m.freeTransform()
        for p in changed:
            m.chgCoefLinear(self.conss[self.rows[p]], xs[A1.indices[p]], float(A1.data[p]))
        lo0, hi0 = old.lbg - old.g0, old.ubg - old.g0
        lo1, hi1 = new.lbg - new.g0, new.ubg - new.g0
        for i in np.flatnonzero((lo0 != lo1) & np.isfinite(lo1)):
            m.chgLhs(self.conss[i], float(lo1[i]))
        for i in np.flatnonzero((hi0 != hi1) & np.isfinite(hi1)):
            m.chgRhs(self.conss[i], float(hi1[i]))
        for j in np.flatnonzero((old.lbx != new.lbx) | (old.ubx != new.ubx)):
            # never lb > ub in between: raise the upper bound first where the new
            # lower bound exceeds the old upper one (an integer fixed 0 -> 1)
            if new.lbx[j] > old.ubx[j]:
                m.chgVarUb(xs[j], _finite(new.ubx[j]))
                m.chgVarLb(xs[j], _finite(new.lbx[j]))
            else:
                m.chgVarLb(xs[j], _finite(new.lbx[j]))
                m.chgVarUb(xs[j], _finite(new.ubx[j]))
        self.data = new
        return True


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


class GurobiBackend:
    name = "gurobi"

    def __init__(self, settings: SolverSettings):
        try:
            import gurobipy as gp
        except ImportError as exc:
            raise BackendUnavailable("gurobipy is not installed (pip install gurobipy)") from exc
        self.settings = settings
        with _quiet_fd():
            self.env = gp.Env(empty=True)
            self.env.setParam("OutputFlag", 0)
            self.env.start()
        probe = gp.Model(env=self.env)
        for k, v in settings.options.items():
            try:
                probe.setParam(k, v)
            except (gp.GurobiError, TypeError, ValueError) as exc:
                raise ParameterError(f"[solver] options: {k} = {v!r} is not a valid Gurobi "
                                     f"parameter setting ({exc})") from None
        probe.dispose()

    def solve(self, problem: Program, pvec: np.ndarray, warm: np.ndarray | None) -> RawResult:
        import gurobipy as gp
        from gurobipy import GRB

        t0 = time.perf_counter()
        data = problem.qcqp(pvec)
        m = gp.Model(env=self.env)
        m.Params.TimeLimit = self.settings.time_limit
        m.Params.MIPGap = self.settings.gap
        m.Params.Threads = self.settings.threads
        if data.convex:
            # measured on benchmarks/mpc_speed.py: Gurobi's default feasibility
            # tolerance (1e-6) let points undercut the optimum by a relative 8e-6 on
            # small objectives, and the barrier's QCP convergence tolerance (1e-6)
            # left objectives 2e-6 away from SCIP's and Bonmin's optimum
            m.Params.FeasibilityTol = 1e-7
            m.Params.BarQCPConvTol = 1e-9
        else:
            # the paper's bilinear form; a tighter feasibility tolerance there makes
            # the gap stall at ~1e-5 on one more instance in 50
            m.Params.NonConvex = 2
        for k, v in self.settings.options.items():
            m.setParam(k, v)
        xs = m.addVars(data.n, lb=[lo if np.isfinite(lo) else -GRB.INFINITY for lo in data.lbx],
                       ub=[hi if np.isfinite(hi) else GRB.INFINITY for hi in data.ubx],
                       vtype=[GRB.BINARY if b else GRB.CONTINUOUS for b in data.integer])
        for i, idx, vals, quad in _rows(data):
            lin = gp.LinExpr([float(v) for v in vals], [xs[int(j)] for j in idx])
            lo, hi = data.lbg[i] - data.g0[i], data.ubg[i] - data.g0[i]
            if quad:
                expr = gp.QuadExpr(lin)
                for j, k, v in quad:
                    expr.add(xs[j] * xs[k], v)
                if lo == hi:
                    m.addQConstr(expr == lo)
                elif np.isfinite(lo):
                    m.addQConstr(expr >= lo)
                else:
                    m.addQConstr(expr <= hi)
            else:
                sense = GRB.EQUAL if lo == hi else (GRB.GREATER_EQUAL if np.isfinite(lo)
                                                     else GRB.LESS_EQUAL)
                m.addLConstr(lin, sense, lo if np.isfinite(lo) else hi)
        nz = np.flatnonzero(data.c)
        m.setObjective(gp.LinExpr([float(data.c[j]) for j in nz], [xs[int(j)] for j in nz])
                       + data.c0, GRB.MINIMIZE)
        if warm is not None:
            for j in np.flatnonzero(data.integer):
                xs[int(j)].Start = float(round(warm[j]))
        m.optimize()
        x, obj, gap = None, np.nan, np.nan
        if m.SolCount > 0:
            x = np.array([xs[j].X for j in range(data.n)])
            obj = m.ObjVal
            gap = m.MIPGap
        kind = {GRB.OPTIMAL: "optimal", GRB.TIME_LIMIT: "time_limit", GRB.INFEASIBLE:
                "infeasible", GRB.INF_OR_UNBD: "infeasible", GRB.NODE_LIMIT: "work_limit",
                GRB.SOLUTION_LIMIT: "work_limit", GRB.ITERATION_LIMIT: "work_limit"
                }.get(m.Status, "error")
        return RawResult(x, obj, kind, gap, time.perf_counter() - t0, m.Runtime,
                         f"Gurobi status {m.Status}")


class BonminBackend:
    name = "bonmin"

    def __init__(self, settings: SolverSettings):
        import casadi as ca

        self.settings = settings
        self._solvers: dict[int, object] = {}
        if settings.options:  # Bonmin checks its options only when it solves: probe once
            x = ca.SX.sym("x")
            opts = {"discrete": [False], "print_time": False, "bonmin.print_level": 0,
                    **{f"bonmin.{k}": v for k, v in settings.options.items()}}
            try:
                with _quiet_fd():
                    ca.nlpsol("probe", "bonmin", {"x": x, "f": x**2}, opts)(x0=1.0)
            except RuntimeError as exc:
                reason = str(exc).strip().splitlines()[-1]
                raise ParameterError(f"[solver] options: {reason}") from None

    def _solver(self, problem: Program):
        import casadi as ca

        key = id(problem)
        if key not in self._solvers:
            opts = {"discrete": problem.integer.tolist(), "print_time": False,
                    "bonmin.print_level": 0, "bonmin.bb_log_level": 0,
                    "bonmin.nlp_log_level": 0, "bonmin.algorithm": "B-BB",
                    "bonmin.time_limit": self.settings.time_limit,
                    "bonmin.allowable_fraction_gap": self.settings.gap,
                    # Bonmin prunes nodes that cannot beat the incumbent by cutoff_decr
                    # (default 1e-5, absolute): far coarser than the gap we ask for
                    "bonmin.cutoff_decr": 1e-9}
            opts.update({f"bonmin.{k}": v for k, v in self.settings.options.items()})
            nlp = {"x": problem.x, "p": problem.p, "f": problem.f, "g": problem.g}
            self._solvers[key] = (problem, ca.nlpsol("bonmin", "bonmin", nlp, opts))
        return self._solvers[key][1]

    def solve(self, problem: Program, pvec: np.ndarray, warm: np.ndarray | None) -> RawResult:
        t0 = time.perf_counter()
        solver = self._solver(problem)
        lbx, ubx = problem.bounds(pvec)
        if warm is not None:
            guess = warm
        else:
            lo, hi = np.nan_to_num(lbx, neginf=0.0), np.nan_to_num(ubx, posinf=0.0)
            guess = np.where(np.isfinite(lbx) & np.isfinite(ubx), 0.5 * (lo + hi),
                             np.where(np.isfinite(lbx), lo, 0.0))
        with _quiet_fd():
            res = solver(x0=guess, p=pvec, lbx=lbx, ubx=ubx, lbg=problem.lbg, ubg=problem.ubg)
        stats = solver.stats()
        rs = stats.get("return_status", "")
        ok = bool(stats.get("success", False))
        kind = "optimal" if ok else ("infeasible" if "INFEASIBLE" in rs.upper() else
                                     "time_limit" if "LIMIT" in rs.upper() else "error")
        x = np.array(res["x"]).ravel() if ok or kind == "time_limit" else None
        elapsed = time.perf_counter() - t0
        return RawResult(x, float(res["f"]) if x is not None else np.nan, kind, np.nan,
                         elapsed, elapsed, f"Bonmin {rs}")


BACKENDS = {"scip": ScipBackend, "bonmin": BonminBackend, "gurobi": GurobiBackend}


def make_backend(settings: SolverSettings):
    return BACKENDS[settings.backend](settings)
