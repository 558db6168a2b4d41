"""Problem 1: optimality relations, backend agreement, robust feasibility, fallbacks."""

from __future__ import annotations

import importlib.util
from dataclasses import replace

import numpy as np
import pytest
from exact import EXACT, assert_optimal

from controller import MicrogridParameters, MinmaxMPC, ParameterError, SolverSettings
from controller.instances import random_instance
from microgrid import paper
from plant import steady_state

P = MicrogridParameters()
F, B = paper().units   # the paper's FC and battery (Table II)
HAS_GUROBI = importlib.util.find_spec("gurobipy") is not None


def instances(n: int, seed: int = 2024) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [random_instance(rng, P) for _ in range(n)]


def close(a: float, b: float, rel: float = 1e-6) -> bool:
    return abs(a - b) <= rel * max(abs(a), abs(b)) + 1e-9


@pytest.fixture(scope="module")
def mpcs():
    return {g: MinmaxMPC(P, gains=g, settings=EXACT) for g in ("fixed", "adaptive")}


@pytest.mark.slow
def test_adaptive_value_never_above_fixed(mpcs):
    """The adaptive feasible set contains the fixed one (chi = 0.5 is admissible)."""
    for inst in instances(20):
        a, f = mpcs["adaptive"].solve(**inst), mpcs["fixed"].solve(**inst)
        assert_optimal(a, f)
        assert f.chi["B"] == P.chi_fixed and f.chi["F"] in (0.0, P.chi_fixed)  # really fixed
        assert a.objective <= f.objective * (1 + 1e-6) + 1e-9


def test_adaptive_with_collapsed_gain_bounds_equals_fixed():
    Pc = MicrogridParameters(chi_min=0.5, chi_max=0.5)
    ad = MinmaxMPC(Pc, gains="adaptive", settings=EXACT)
    fx = MinmaxMPC(Pc, gains="fixed", settings=EXACT)
    for inst in instances(6, seed=5):
        a, f = ad.solve(**inst), fx.solve(**inst)
        assert a.path == f.path == "optimal"
        assert close(a.objective, f.objective)
        assert a.chi["B"] == pytest.approx(0.5)
        assert a.chi["F"] == 0 or a.chi["F"] == pytest.approx(0.5)


def pvec_of(problem, inst) -> np.ndarray:
    w = [np.minimum(inst[k], P.p_PV_max) if "PV" in k else np.asarray(inst[k], dtype=float)
         for k in ("w_PV_low", "w_PV_high", "w_L_low", "w_L_high")]
    return problem.parameter_vector(inst["x0"], inst["delta_prev"], *w)


def hard_instances(n: int, seed: int = 0) -> list[dict]:
    from controller.instances import hard_instance

    rng = np.random.default_rng(seed)
    return [hard_instance(rng, P) for _ in range(n)]


@pytest.mark.slow
@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_shares_form_has_the_papers_optimum(gains):
    """The shares form (docs/controller.md): projecting chi, mu and the setpoints out
    of (10)-(13) leaves the optimum unchanged (the paper's literal form solved by
    Gurobi where installed)."""
    lit = MinmaxMPC(P, gains=gains, settings=EXACT, formulation="paper",
                    solver="gurobi" if HAS_GUROBI else "scip")
    shares = MinmaxMPC(P, gains=gains, settings=EXACT)
    assert shares.problem.formulation == "shares" and shares.problem.convex
    assert lit.problem.convex == (gains == "fixed")
    for inst in instances(8, seed=11) + hard_instances(6):
        a, b = shares.solve(**inst), lit.solve(**inst)
        assert_optimal(a, b)
        assert close(a.objective, b.objective, 2e-6), (a.objective, b.objective)


def paper_point(paper, shares_problem, x: np.ndarray, tr: dict) -> np.ndarray:
    """A shares solution written as a point of the paper's form: the powers as they
    are, setpoints, gains, deviations and mu from recover_setpoints."""
    out = np.empty(len(paper.names))
    for i, name in enumerate(paper.names):
        base, j = name[:-1].split("[")
        if name in shares_problem.index:
            out[i] = x[shares_problem.index[name]]
        elif base in ("u_F", "u_B", "chi_B") or base.startswith(("d_B_", "d_F_", "mu_")):
            out[i] = tr[base][int(j)]
        elif base == "chi_F":  # an FC that is off has no gain; any admissible one
            out[i] = tr["chi_F"][int(j)] or P.chi_min
        else:
            raise AssertionError(f"no value for {name}")
    return out


@pytest.mark.parametrize("gains", ["fixed", pytest.param("adaptive", marks=pytest.mark.slow)])
def test_the_projection_maps_feasible_points_both_ways(gains):
    """Without trusting any solver's optimum: every solution of the paper's form,
    restricted to the powers, is feasible for the shares form at the same cost,
    and every shares solution with recover_setpoints' setpoints, gains,
    deviations and mu is feasible for the paper's form at the same cost."""
    lit = MinmaxMPC(P, gains=gains, settings=EXACT, formulation="paper",
                    solver="gurobi" if HAS_GUROBI else "scip")
    shares = MinmaxMPC(P, gains=gains, settings=EXACT)
    ps, pp = shares.problem, lit.problem
    for inst in instances(5, seed=31) + hard_instances(4, seed=3):
        pv = pvec_of(ps, inst)
        a = shares.solve(**inst)
        xa = shares.last_point
        xp = paper_point(pp, ps, xa, a.trajectories)
        worst, what = pp.violation(xp, pv)
        assert worst < 1e-6, what
        assert close(pp.objective(xp, pv), ps.objective(xa, pv), 1e-9)
        b = lit.solve(**inst)
        xb = lit.last_point
        xs = np.array([xb[pp.index[n]] for n in ps.names])
        worst, what = ps.violation(xs, pv)
        assert worst < 1e-5, what
        assert close(ps.objective(xs, pv), b.objective, 1e-9)


@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_recovered_setpoints_reproduce_both_cases(gains):
    """recover_setpoints against the steady-state sharing (8) of the plant package:
    the setpoints and gains give exactly the planned powers in both cases sigma,
    the setpoints are the centre of the two cases (symmetric band), the gains are
    the smallest that realise the share, and mu^high = -mu^low."""
    mpc = MinmaxMPC(P, gains=gains, settings=EXACT)
    for inst in instances(6, seed=41) + hard_instances(4, seed=4):
        d = mpc.solve(**inst)
        tr = d.trajectories
        for s, w_pv, w_l in (("high", inst["w_PV_high"][0], inst["w_L_low"][0]),
                             ("low", inst["w_PV_low"][0], inst["w_L_high"][0])):
            ss = steady_state(**d.inputs(), w_PV=min(w_pv, P.p_PV_max), w_L=w_l)
            assert ss.p_B == pytest.approx(tr[f"p_B_{s}"][0], abs=1e-6)
            assert ss.p_F == pytest.approx(tr[f"p_F_{s}"][0] if d.delta["F"] else 0.0, abs=1e-6)
            assert ss.mu == pytest.approx(tr[f"mu_{s}"][0], abs=1e-6)
        assert d.u["B"] == pytest.approx(0.5 * (tr["p_B_high"][0] + tr["p_B_low"][0]))
        assert tr["mu_high"][0] == pytest.approx(-tr["mu_low"][0])
        if gains == "adaptive":
            on_F = d.chi["F"] if d.delta["F"] else np.inf
            assert min(d.chi["B"], on_F) == pytest.approx(P.chi_min)


@pytest.mark.parametrize("gains", [pytest.param("fixed", marks=pytest.mark.slow), "adaptive"])
def test_tie_break_keeps_the_optimum_and_lowers_both_cases_cost(gains):
    """The tie-break (docs/controller.md): its plan has Problem 1's value (within 1e-7 of the
    optimum and the feasibility tolerance), the optimum's FC commitment, and a cost
    of both cases no higher than the plain optimum's (by a statement of the cases'
    costs written here, which Problem1.case_costs must equal)."""
    plain = MinmaxMPC(P, gains=gains, settings=replace(EXACT, tie_break=False))
    tied = MinmaxMPC(P, gains=gains, settings=EXACT)
    assert tied.settings.tie_break
    ix = plain.problem.index

    def both_cases_cost(x, inst):
        total = 0.0
        for j in range(P.J):
            for s, w in (("high", inst["w_PV_high"]), ("low", inst["w_PV_low"])):
                p_PV = x[ix[f"p_PV_{s}[{j}]"]]
                total += P.gamma ** (j + 1) * (
                    F.c_Fru * x[ix[f"delta_F[{j}]"]] + F.c_Fru_lin * x[ix[f"p_F_{s}[{j}]"]]
                    + F.c_Fsw * x[ix[f"switch_F[{j}]"]] + B.c_B * x[ix[f"p_B_{s}[{j}]"]] ** 2
                    + P.c_PV * (min(w[j], P.p_PV_max) - p_PV) ** 2)
        return total

    improved = 0
    for inst in instances(6, seed=51) + hard_instances(4, seed=5):
        a, b = plain.solve(**inst), tied.solve(**inst)
        assert a.path == b.path == "optimal"
        # z = optimum (1 + 1e-7), met within SCIP's feasibility tolerance 1e-7
        assert b.objective <= a.objective * (1 + 1e-7) + 1e-7
        assert b.objective >= a.objective * (1 - 2e-6)
        xa, xb = plain.last_point, tied.last_point
        fcs = plain.problem.commitment
        assert np.array_equal(np.round(xa[fcs]), np.round(xb[fcs]))
        assert b.tie_break == "applied" and a.tie_break == "off"
        ca, cb = both_cases_cost(xa, inst), both_cases_cost(xb, inst)
        pvec = plain.instance_vector(**inst)
        assert sum(plain.problem.case_costs(xa, pvec).values()) == pytest.approx(ca, abs=1e-12)
        assert cb <= ca + 1e-7
        improved += cb < ca - 1e-6
    # not vacuous: the optimum is degenerate on most adaptive instances, some fixed ones
    assert improved >= (3 if gains == "adaptive" else 1)


@pytest.mark.slow
@pytest.mark.parametrize("gains, formulation", [("fixed", "shares"), ("adaptive", "shares"),
                                                ("adaptive", "paper")])
def test_the_persistent_scip_model_solves_like_a_fresh_one(gains, formulation):
    """The SCIP model of a convex problem is changed in place between instances; every
    solve must be bit for bit what a model built afresh gives (else a resumed run,
    which starts with fresh models, could differ from an uninterrupted one). Day and
    night instances, the nominal and the tie-break model. The paper's bilinear form
    is rebuilt for every instance (changed in place, SCIP's spatial branch and bound
    returned other points of the same optimum) and so solves like a fresh one too."""
    settings = SolverSettings(**{**EXACT.__dict__, "formulation": formulation})
    persistent = MinmaxMPC(P, gains=gains, settings=settings)
    # the paper's form is rebuilt (what is checked is that it is); three instances
    # show it, the slow spatial branch and bound needs no more
    insts = (instances(3, seed=61) if formulation == "paper" else
             instances(8, seed=61) + hard_instances(8, seed=6))
    for inst in insts:
        fresh = MinmaxMPC(P, gains=gains, settings=settings)
        a, b = persistent.solve(**inst), fresh.solve(**inst)
        assert np.array_equal(persistent.last_point, fresh.last_point)
        assert a.inputs() == b.inputs()
    if formulation == "paper":
        assert persistent.backend.updates == 0 and persistent.backend.builds >= len(insts)
        return
    # really changed in place: one build per problem (nominal, tie-break), then updates
    assert persistent.backend.builds == 2 and persistent.backend.updates >= 28
    # an instance for which the previous instance's optimum is still feasible (only
    # delta_F(k-1) flipped): a model that remembered it would start from it
    for inst in instances(6, seed=62):
        flipped = dict(inst, delta_prev=1 - inst["delta_prev"])
        persistent.solve(**inst)
        persistent.solve(**flipped)
        fresh = MinmaxMPC(P, gains=gains, settings=EXACT)
        fresh.solve(**flipped)
        assert np.array_equal(persistent.last_point, fresh.last_point)


def test_a_model_left_half_changed_is_never_reused(monkeypatch):
    """An exception while the SCIP model is changed in place (after some of the
    changes) sends the step to the fallback chain and drops that model: the next
    solve is bit for bit a fresh one."""
    from controller import backends

    mpc = MinmaxMPC(P, gains="adaptive", settings=EXACT)
    first, second, third = instances(3, seed=81)
    mpc.solve(**first)
    original = backends._ScipModel.update

    # a row whose side is the same for every instance here: an in-place update
    # would never touch it again, so a wrong value there would stay
    sides = [mpc.problem.qcqp(pvec_of(mpc.problem, i)) for i in (first, second, third)]
    ub = [d.ubg - d.g0 for d in sides]
    row = int(np.flatnonzero(np.isfinite(ub[0]) & (ub[0] == ub[1]) & (ub[0] == ub[2])
                             & (ub[0] > 0))[0])

    def half_done(self, new):
        self.model.freeTransform()
        self.model.chgRhs(self.conss[row], -1.0)  # one wrong change made, then trouble
        raise RuntimeError("trouble mid-update")

    monkeypatch.setattr(backends._ScipModel, "update", half_done)
    d = mpc.solve(**second)
    assert d.path == "soft" and "trouble mid-update" in d.message  # soft: a fresh model
    monkeypatch.setattr(backends._ScipModel, "update", original)
    mpc.solve(**third)
    fresh = MinmaxMPC(P, gains="adaptive", settings=EXACT)
    fresh.solve(**third)
    assert np.array_equal(mpc.last_point, fresh.last_point)


@pytest.mark.slow
def test_warm_started_solves_stay_optimal(capfd):
    """[solver] warm_start = true (the previous plan as a partial solution) on a
    sequence of solves: every one optimal, with the cold optimum, and SCIP
    reports no error (partial solutions piling up in a reused model did)."""
    warm = MinmaxMPC(P, gains="adaptive", settings=replace(EXACT, warm_start=True))
    cold = MinmaxMPC(P, gains="adaptive", settings=EXACT)
    for inst in instances(12, seed=71):
        a, b = warm.solve(**inst), cold.solve(**inst)
        assert a.path == "optimal", a.message
        assert close(a.objective, b.objective, 2e-6)
    assert "ERROR" not in capfd.readouterr().err


@pytest.mark.slow
def test_softened_forms_agree_where_softening_is_needed():
    """Three instances no plan can meet (load beyond FC + battery: shedding; an
    empty battery: the SoC bound; a spread too wide for the band): the softened
    shares form reaches the softened paper form's optimum."""
    J = P.J
    cases = [dict(x0=B.x_min, delta_prev=1, w_PV_low=[0] * J, w_PV_high=[0] * J,
                  w_L_low=[3.4] * J, w_L_high=[3.6] * J),
             dict(x0=B.x_min, delta_prev=1, w_PV_low=[0] * J, w_PV_high=[0] * J,
                  w_L_low=[2.3] * J, w_L_high=[2.4] * J),
             dict(x0=1.5, delta_prev=1, w_PV_low=[0] * J, w_PV_high=[0] * J,
                  w_L_low=[0.1] * J, w_L_high=[2.9] * J)]
    for gains in ("fixed", "adaptive"):
        shares = MinmaxMPC(P, gains=gains, settings=EXACT)
        lit = MinmaxMPC(P, gains=gains, settings=EXACT, formulation="paper",
                        solver="gurobi" if HAS_GUROBI else "scip")
        for inst in cases:
            a, b = shares.solve(**inst), lit.solve(**inst)
            assert a.path == "soft", a.message
            assert b.path == "soft" or gains == "fixed" or not HAS_GUROBI, b.message
            if b.path == "soft" and b.status == "optimal":
                assert close(a.objective, b.objective, 1e-6), (gains, a.objective,
                                                                b.objective)
            assert max(a.relaxation.values()) > 1e-3  # really softened


@pytest.mark.slow
def test_scip_and_bonmin_agree_on_the_convex_fixed_problem(mpcs):
    bonmin = MinmaxMPC(P, gains="fixed", solver="bonmin", settings=EXACT)
    for inst in instances(8, seed=3):
        s, b = mpcs["fixed"].solve(**inst), bonmin.solve(**inst)
        assert s.path == b.path == "optimal"
        assert close(s.objective, b.objective), (s.objective, b.objective)


@pytest.mark.skipif(not HAS_GUROBI, reason="gurobipy is not installed")
@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_scip_and_gurobi_agree(mpcs, gains):
    gurobi = MinmaxMPC(P, gains=gains, solver="gurobi", settings=EXACT)
    for inst in instances(8, seed=4):
        s, g = mpcs[gains].solve(**inst), gurobi.solve(**inst)
        assert_optimal(s, g)
        assert close(s.objective, g.objective, 2e-6), (s.objective, g.objective)


@pytest.mark.parametrize("gains", [pytest.param("fixed", marks=pytest.mark.slow), "adaptive"])
def test_first_step_is_robustly_feasible(mpcs, gains):
    """Independent of the solver: realisations inside the interval, steady-state
    sharing (8) from the plant package, every limit checked."""
    rng = np.random.default_rng(99)
    for inst in instances(10, seed=8):
        d = mpcs[gains].solve(**inst)
        assert d.path == "optimal"
        assert_first_step_robust(inst, d, rng)


@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_hand_checked_night_with_empty_battery(mpcs, gains):
    """No PV, battery at x_min, load in [0.8, 1.0] for the whole horizon.

    The battery cannot discharge in the deficit case (x^low would leave [x_min,
    x_max]) and charging only costs FC energy, so p_B^low = 0 and the FC carries the
    worst-case load 1.0 at every step: l^low = c_Fru + c'_Fru * 1.0 = 1.69, which
    exceeds l^high for any sharing both configurations allow. The FC cannot switch
    off (the battery alone cannot carry 0.8 pu). Objective = 1.69 sum_j gamma^(j+1).
    """
    J, g = P.J, P.gamma
    d = mpcs[gains].solve(x0=B.x_min, delta_prev=1, w_PV_low=[0] * J, w_PV_high=[0] * J,
                          w_L_low=[0.8] * J, w_L_high=[1.0] * J)
    expected = (F.c_Fru + F.c_Fru_lin * 1.0) * g * (1 - g**J) / (1 - g)
    assert d.path == "optimal"
    assert d.objective == pytest.approx(expected, rel=1e-6)
    assert d.delta["F"] == 1
    assert d.trajectories["p_B_low"] == pytest.approx(np.zeros(J), abs=1e-6)
    assert d.trajectories["p_F_low"] == pytest.approx(np.ones(J), abs=1e-6)
    assert d.trajectories["x_B_low"][1:] == pytest.approx(np.full(J, B.x_min), abs=1e-6)


def test_infeasible_start_returns_a_soft_decision(mpcs):
    J = P.J
    d = mpcs["adaptive"].solve(x0=B.x_min, delta_prev=1, w_PV_low=[0] * J,
                               w_PV_high=[0] * J, w_L_low=[3.4] * J, w_L_high=[3.6] * J)
    assert d.path == "soft"
    assert max(d.relaxation.values()) > 0.1
    assert all(np.isfinite([d.u["F"], d.u["B"], d.u_PV, d.chi["B"]]))
    assert "infeasible" in d.message


@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_soft_problem_is_an_exact_penalty(mpcs, gains):
    """On a feasible instance the softened problem has the nominal optimum and
    uses no slack."""
    mpc = mpcs[gains]
    for inst in instances(3, seed=21):
        d = mpc.solve(**inst)
        pvec = mpc.problem.parameter_vector(inst["x0"], inst["delta_prev"],
                                            inst["w_PV_low"], inst["w_PV_high"],
                                            inst["w_L_low"], inst["w_L_high"])
        soft = mpc.soft_problem
        raw = mpc.backend.solve(soft, pvec, None)
        assert raw.status in ("optimal", "time_limit")
        x = soft.polish(raw.x)
        slacks = [x[i] for n, i in soft.index.items() if n.startswith(("slack", "shed"))]
        assert max(slacks) < 1e-7
        value = soft.objective(x, pvec)
        # the relaxation can only be lower; exactness says it is not (up to what the
        # feasibility tolerance 1e-7 allows against penalties of 1e3-1e4: 1e-5)
        assert value >= d.objective * (1 - 1e-5)
        if raw.status == "optimal":
            assert close(value, d.objective, 1e-5)


def test_backend_failures_fall_back_without_raising(monkeypatch):
    mpc = MinmaxMPC(P, gains="fixed", settings=EXACT)
    inst = instances(1, seed=1)[0]
    assert mpc.solve(**inst).path == "optimal"

    def broken(*args, **kwargs):
        raise RuntimeError("numerical trouble")

    monkeypatch.setattr(mpc.backend, "solve", broken)
    d = mpc.solve(**inst)
    assert d.path == "shifted" and "numerical trouble" in d.message
    mpc.reset()
    d = mpc.solve(**inst)
    assert d.path == "heuristic" and d.delta["F"] == 1 and d.u["F"] == F.p_max


def test_a_restored_plan_shifts_as_the_saved_one(monkeypatch):
    """A plan written as a checkpoint's named arrays (through numpy's .npz, no
    pickle) and restored in a fresh MPC is the same plan: its shifted fallback
    gives the inputs and trajectories the MPC that saved it gives."""
    import io

    mpc = MinmaxMPC(P, gains="fixed", settings=EXACT)
    inst = instances(1, seed=1)[0]
    d = mpc.solve(**inst)
    buf = io.BytesIO()
    np.savez(buf, **mpc.plan_state())
    with np.load(io.BytesIO(buf.getvalue()), allow_pickle=False) as npz:
        state = {n: npz[n] for n in npz.files}
    fresh = MinmaxMPC(P, gains="fixed", settings=EXACT)
    fresh.restore_plan(state)
    again = fresh.plan_state()
    assert again.keys() == state.keys() and "last.path" in state
    for n, v in state.items():
        assert np.array_equal(again[n], v, equal_nan=v.dtype.kind == "f"), n
    assert state["last.objective"] == d.objective and np.array_equal(fresh.last_point,
                                                                      mpc.last_point)

    def broken(*args, **kwargs):
        raise RuntimeError("numerical trouble")

    monkeypatch.setattr(fresh.backend, "solve", broken)
    monkeypatch.setattr(mpc.backend, "solve", broken)
    a, b = fresh.solve(**inst), mpc.solve(**inst)
    assert a.path == b.path == "shifted" and a.inputs() == b.inputs()
    for name, v in b.trajectories.items():
        assert np.array_equal(a.trajectories[name], v, equal_nan=True), name


def assert_first_step_robust(inst: dict, d, rng, n: int = 200, tol: float = 1e-6) -> None:
    """Independent of the solver: realisations inside the first interval, the
    steady-state sharing (8) from the plant package, every limit checked."""
    u = d.inputs()
    for _ in range(n):
        w_pv = rng.uniform(inst["w_PV_low"][0], inst["w_PV_high"][0])
        w_l = rng.uniform(inst["w_L_low"][0], inst["w_L_high"][0])
        ss = steady_state(**u, w_PV=w_pv, w_L=w_l)
        if d.delta["F"]:
            assert F.p_min - tol <= ss.p_F <= F.p_max + tol
        else:
            assert ss.p_F == 0.0
        assert B.p_min - tol <= ss.p_B <= B.p_max + tol
        assert P.p_PV_min - tol <= ss.p_PV <= P.p_PV_max + tol
        assert P.mu_min - tol <= ss.mu <= P.mu_max + tol
        x_next = inst["x0"] - P.dT * ss.p_B
        assert B.x_min - tol <= x_next <= B.x_max + tol


@pytest.mark.slow
def test_a_solve_cut_short_keeps_the_incumbent():
    """An instance SCIP needs about 1 s for in the paper's bilinear form, stopped at
    its first solution (a work limit, the same on every machine, where a time
    limit would stop at another point on a busy machine): the incumbent is applied
    with its gap, and is feasible. The time limit takes the same path in the
    backend (a status of 'stopped with an incumbent')."""
    rng = np.random.default_rng(12345)
    hard = [random_instance(rng, P) for _ in range(43)][-1]
    full = MinmaxMPC(P, gains="adaptive", settings=EXACT, formulation="paper").solve(**hard)
    assert_optimal(full)
    mpc = MinmaxMPC(P, gains="adaptive", formulation="paper",
                    settings=replace(EXACT, options={"limits/solutions": 1}))
    d = mpc.solve(**hard)
    assert d.path == "work_limit", d.message
    assert EXACT.gap < d.gap < 1.0  # stopped early, with a real incumbent
    assert d.objective >= full.objective * (1 - 1e-6)
    worst, what = mpc.problem.violation(mpc.last_point, mpc.problem.parameter_vector(
        hard["x0"], hard["delta_prev"], *(np.minimum(hard[k], P.p_PV_max) if "PV" in k
                                            else np.asarray(hard[k]) for k in
                                            ("w_PV_low", "w_PV_high", "w_L_low", "w_L_high"))))
    assert worst <= 1e-5, what
    assert_first_step_robust(hard, d, np.random.default_rng(1))


@pytest.mark.parametrize("bad, match", [
    (dict(w_L_low=[1.0] * 5), "w_L_low must have length J = 6"),
    (dict(w_PV_high=[np.nan] * 6), "w_PV_high contains NaN"),
    (dict(w_L_low=[2.0] * 6), r"w_L_low\[0\] = 2 exceeds w_L_high\[0\]"),
    (dict(x0=float("nan")), "x0 = nan must be a finite number"),
    (dict(delta_prev=2), "delta_prev = 2 must be 0 or 1"),
    (dict(w_PV_low=[-1.0] * 6), "w_PV_low must be >= 0"),
])
def test_bad_arguments_name_the_field(mpcs, bad, match):
    J = P.J
    args = dict(x0=0.5, delta_prev=1, w_PV_low=[0.0] * J, w_PV_high=[0.5] * J,
                w_L_low=[0.8] * J, w_L_high=[1.0] * J)
    args.update(bad)
    with pytest.raises(ParameterError, match=match):
        mpcs["fixed"].solve(**args)


def test_unknown_solver_is_a_clear_error():
    with pytest.raises(ParameterError, match="backend = 'cplex' is not one of scip"):
        MinmaxMPC(P, solver="cplex")


def test_a_point_that_violates_the_constraints_is_never_applied(monkeypatch):
    """Whatever a backend reports, its point must satisfy Problem 1 to be applied."""
    from controller.backends import RawResult

    mpc = MinmaxMPC(P, gains="fixed", settings=EXACT)
    inst = instances(1, seed=3)[0]
    good = mpc.solve(**inst)
    assert good.path == "optimal"
    mpc.reset()

    def liar(problem, pvec, warm):  # all zeros, FC off: "time_limit" with an incumbent
        x = np.clip(np.zeros(len(problem.names)), problem.lbx, problem.ubx)
        return RawResult(x, 0.0, "time_limit", 0.5, 0.0, 0.0, "made up")

    monkeypatch.setattr(mpc.backend, "solve", liar)
    d = mpc.solve(**inst)
    assert d.path == "heuristic"
    assert "violates" in d.message and "not applied" in d.message


def test_bonmin_limit_exceeded_points_go_to_the_fallback_chain():
    """A Bonmin time limit returns its last iterate, violating (6a) by pu: checked
    like every backend's point, it is not applied (it was, as the plan, before)."""
    mpc = MinmaxMPC(P, gains="adaptive",
                    settings=SolverSettings(backend="bonmin", time_limit=1e-3, warm_start=False))
    inst = instances(1, seed=11)[0]
    d = mpc.solve(**inst)
    assert d.path in ("soft", "heuristic")  # never the uncertified time_limit point
    assert "violates" in d.message and "Bonmin LIMIT_EXCEEDED" in d.message


def test_the_hard_instance_family_is_valid_and_feasible(mpcs):
    """benchmarks/mpc_speed.py --family hard: intervals ordered, SoC in range, and
    Problem 1 feasible (the FC alone carries the worst case), half at night."""
    from controller.instances import hard_instance

    rng = np.random.default_rng(0)
    insts = [hard_instance(rng, P) for _ in range(40)]
    nights = sum(float(np.max(i["w_PV_high"])) == 0.0 for i in insts)
    assert 10 <= nights <= 30
    for inst in insts:
        for k in ("PV", "L"):
            assert np.all(inst[f"w_{k}_low"] <= inst[f"w_{k}_high"])
        assert B.x_min <= inst["x0"] <= B.x_max
    for inst in insts[:8]:
        assert mpcs["fixed"].solve(**inst).path == "optimal"
