"""Larger microgrids: the topology description and Problem 1 with N units.

The paper's topology written as unit tables must be today's problem bit for bit;
larger ones are checked against an independent statement of the synchronized
sharing (plant.droop_sharing, eq. (8)-(9) for N units), against the paper's
literal bilinear form, and against invariants (adaptive <= fixed, the order of
the units does not matter)."""

from __future__ import annotations

from dataclasses import replace
from typing import ClassVar  # at module level: dataclasses resolves the string annotations here

import numpy as np
import pytest
from exact import EXACT, assert_optimal

from controller import MicrogridParameters, MinmaxMPC, ParameterError
from controller.instances import (
    hard_instance,
    random_instance,
    scaled_parameters,
    scaled_topology,
    topology_instance,
)
from controller.problem import Problem1
from microgrid import Battery, FuelCell, Topology, paper
from plant import droop_sharing

P = MicrogridParameters()
FC = dict(name="F1", kind="fc", p_min=0.2, p_max=2.0, c_Fru=0.13, c_Fru_lin=1.56, c_Fsw=0.9)
BAT = dict(name="B1", kind="battery", p_min=-1.0, p_max=1.0, x_min=0.2, x_max=3.0, x_0=0.3,
           c_B=0.1)


@pytest.mark.parametrize("tables, match", [
    ([FC], r"1 switched unit\(s\) \(FCs, diesel sets\) and 0 batter.*at least one of each"),
    ([BAT], r"0 switched unit\(s\) .*and 1 batter"),
    ([FC, dict(BAT, name="F1")], r"unit name = 'F1' is used twice"),
    ([dict(FC, name="PV"), BAT], r"unit name = 'PV' is taken"),
    ([dict(FC, name="F_1"), BAT], r"unit name = 'F_1' must be a letter followed by"),
    ([dict(FC, kind="engine"), BAT],
     r"unit F1: kind = 'engine' must be one of 'fc', 'battery', 'diesel'"),
    ([dict(FC, x_0=0.3), BAT], r"unit F1: unknown key\(s\) x_0; allowed for kind = 'fc'"),
    ([{k: v for k, v in FC.items() if k != "c_Fsw"}, BAT], r"unit F1: missing key\(s\) c_Fsw"),
    ([dict(FC, p_min=3.0), BAT], r"unit F1 p: the interval \[3, 2\] is empty"),
    ([dict(FC, p_min=0.0), BAT], r"unit F1 p_min = 0.0 is outside the allowed range \(0, inf\)"),
    ([FC, dict(BAT, x_0=5.0)], r"unit B1 x_0 = 5.0 is outside the allowed range \[0.2, 3\]"),
    ([FC, dict(BAT, p_min=0.5)], r"unit B1 p_min = 0.5 is outside the allowed range"),
    ([FC, dict(BAT, c_B="cheap")], r"unit B1 c_B must be a number, got 'cheap'"),
    ([FC, dict(BAT, c_B=float("nan"))], r"unit B1 c_B must be finite"),
    ([FC, "B1"], r"entry 2 must be a table"),
    ([dict(FC, tau=0.0), BAT], r"unit F1 tau = 0.0 is outside the allowed range \(0, inf\)"),
    ([FC, dict(BAT, X=-0.1)], r"unit B1 X = -0.1 is outside the allowed range \(0, inf\)"),
    ([dict(FC, delta_0=2), BAT], r"unit F1 delta_0 = 2 is outside the allowed range \[0, 1\]"),
    ([FC, dict(BAT, delta_0=1)], r"unit B1: unknown key\(s\) delta_0"),
])
def test_unit_tables_are_refused_with_the_field_and_its_range(tables, match):
    with pytest.raises(ParameterError, match=match):
        Topology.from_tables(tables)


def test_a_topology_round_trips_through_its_tables():
    T = scaled_topology(2, 2)
    assert Topology.from_tables(T.to_tables()) == T
    assert Topology.from_tables(T.to_tables()).digest() == T.digest()
    assert scaled_topology(2, 3).digest() != T.digest()
    assert [u.name for u in T.units] == ["F1", "F2", "B1", "B2"]


def _qcqp_arrays(problem: Problem1, pvec: np.ndarray) -> list[np.ndarray]:
    q = problem.qcqp(pvec)
    return [q.lbx, q.ubx, q.integer, np.array([q.c0]), q.c, q.g0, q.A.toarray(), q.q_row,
            q.q_j, q.q_k, q.q_val, q.lbg, q.ubg]


@pytest.mark.parametrize("gains", ["fixed", pytest.param("adaptive", marks=pytest.mark.slow)])
def test_the_papers_topology_as_unit_tables_is_the_default_problem_bit_for_bit(gains):
    """No unit tables means microgrid.paper (the units F and B of Table II); the same
    two units given as tables build the same problem, coefficient for coefficient,
    and the MPC takes the same decisions to the last bit."""
    T = Topology.from_tables([dict(FC, name="F"), dict(BAT, name="B")])
    assert paper() == T and [u.name for u in T.units] == ["F", "B"]
    rng = np.random.default_rng(17)
    insts = [random_instance(rng, P) for _ in range(6)] + [hard_instance(rng, P)
                                                          for _ in range(4)]
    for soft, form in ((False, "shares"), (True, "shares"), (False, "paper")):
        a, b = (Problem1(P, gains, soft=soft, formulation=form, topology=t) for t in (None, T))
        assert a.names == b.names
        pv = a.parameter_vector(0.7, 1, *(np.ones(P.J),) * 4)
        for x, y in zip(_qcqp_arrays(a, pv), _qcqp_arrays(b, pv), strict=True):
            assert np.array_equal(x, y)
    default, tables = MinmaxMPC(P, gains, settings=EXACT), MinmaxMPC(P, gains, settings=EXACT,
                                                                    topology=T)
    for inst in insts:
        d, e = default.solve(**inst), tables.solve(**inst)
        assert d.inputs() == e.inputs() and d.objective == e.objective and d.path == e.path
        assert list(d.inputs()) == ["u_F", "u_B", "u_PV", "delta_F", "chi_F", "chi_B"]


def test_per_unit_arguments_name_the_units():
    T = scaled_topology(2, 2)
    mpc = MinmaxMPC(scaled_parameters(T), "fixed", settings=EXACT, topology=T)
    inst = topology_instance(np.random.default_rng(0), T)
    with pytest.raises(ParameterError, match=r"x0 must be a mapping by unit name \(B1, B2\)"):
        mpc.solve(**dict(inst, x0=0.5))
    with pytest.raises(ParameterError, match=r"delta_prev must give a value for each of "
                                             r"F1, F2, got F1"):
        mpc.solve(**dict(inst, delta_prev={"F1": 1}))
    with pytest.raises(ParameterError, match=r"x0\[B2\] = -1.0 must be a finite number"):
        mpc.solve(**dict(inst, x0={"B1": 0.5, "B2": -1.0}))
    with pytest.raises(ParameterError, match=r"delta_prev\[F2\] = 2 must be 0 or 1"):
        mpc.solve(**dict(inst, delta_prev={"F1": 1, "F2": 2}))


def _case_study(n_fc: int, n_bat: int, n: int, seed: int):
    T = scaled_topology(n_fc, n_bat)
    Ps = scaled_parameters(T)
    rng = np.random.default_rng(seed)
    return T, Ps, [topology_instance(rng, T, hard=i % 2 == 1) for i in range(n)]


def assert_first_step_robust_n(T: Topology, Ps: MicrogridParameters, inst: dict, d, rng,
                               n: int = 300, tol: float = 1e-6) -> None:
    """Independent of the solver and of Problem 1: realisations inside the first
    interval (the corners included), the N-unit synchronized sharing of the plant
    package, every unit's limits, the band and every battery's next SoC."""
    u = d.inputs()
    lo_pv, hi_pv = inst["w_PV_low"][0], min(inst["w_PV_high"][0], Ps.p_PV_max)
    corners = [(pv, wl) for pv in (lo_pv, hi_pv) for wl in (inst["w_L_low"][0],
                                                             inst["w_L_high"][0])]
    samples = corners + [(rng.uniform(lo_pv, hi_pv), rng.uniform(inst["w_L_low"][0],
                                                                 inst["w_L_high"][0]))
                         for _ in range(n)]
    for w_pv, w_l in samples:
        p, p_pv, mu = droop_sharing(u, w_PV=min(w_pv, Ps.p_PV_max), w_L=w_l)
        for U in T.switched:
            if u[f"delta_{U.name}"]:
                assert U.p_min - tol <= p[U.name] <= U.p_max + tol, (U.name, p[U.name])
            else:
                assert p[U.name] == 0.0
        for U in T.storage:
            assert U.p_min - tol <= p[U.name] <= U.p_max + tol, (U.name, p[U.name])
            x_next = inst["x0"][U.name] - Ps.dT * p[U.name]
            assert U.x_min - tol <= x_next <= U.x_max + tol, (U.name, x_next)
        assert Ps.p_PV_min - tol <= p_pv <= Ps.p_PV_max + tol
        assert Ps.mu_min - tol <= mu <= Ps.mu_max + tol
        assert float(sum(p.values()) + p_pv) == pytest.approx(w_l, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("n_fc, n_bat", [(2, 1), (2, 2)])
@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_larger_microgrids_first_step_is_robustly_feasible(n_fc, n_bat, gains):
    T, Ps, insts = _case_study(n_fc, n_bat, 8, seed=5 + n_fc + n_bat)
    mpc = MinmaxMPC(Ps, gains, settings=EXACT, topology=T)
    rng = np.random.default_rng(99)
    optimal = 0
    for inst in insts:
        d = mpc.solve(**inst)
        if d.path == "optimal":
            optimal += 1
            assert_first_step_robust_n(T, Ps, inst, d, rng)
    assert optimal >= 7


@pytest.mark.parametrize("gains", [pytest.param("fixed", marks=pytest.mark.slow), "adaptive"])
def test_recovered_setpoints_reproduce_both_cases_for_four_units(gains):
    """The setpoints and gains of a 4-unit plan give, through the independent N-unit
    sharing, exactly the planned powers and mu of both cases; chi_i d_i = mu for
    every connected unit (one frequency) and the gains lie in their range."""
    T, Ps, insts = _case_study(2, 2, 6, seed=23)
    mpc = MinmaxMPC(Ps, gains, settings=EXACT, topology=T)
    for inst in insts:
        d = mpc.solve(**inst)
        tr = d.trajectories
        for s, w_pv, w_l in (("high", inst["w_PV_high"][0], inst["w_L_low"][0]),
                             ("low", inst["w_PV_low"][0], inst["w_L_high"][0])):
            p, _, mu = droop_sharing(d.inputs(), w_PV=min(w_pv, Ps.p_PV_max), w_L=w_l)
            assert mu == pytest.approx(tr[f"mu_{s}"][0], abs=1e-6)
            for U in T.units:
                on = d.delta.get(U.name, 1)
                assert p[U.name] == pytest.approx(tr[f"p_{U.name}_{s}"][0] if on else 0.0,
                                                  abs=1e-6)
                if on:
                    assert d.chi[U.name] * (p[U.name] - d.u[U.name]) == pytest.approx(
                        mu, abs=1e-6)
        gains_on = [d.chi[U.name] for U in T.units if d.delta.get(U.name, 1)]
        if gains == "fixed":
            assert gains_on == pytest.approx([Ps.chi_fixed] * len(gains_on))
        else:
            assert min(gains_on) == pytest.approx(Ps.chi_min)
            assert max(gains_on) <= Ps.chi_max * (1 + 1e-9)
        assert all(d.chi[U.name] == 0.0 for U in T.switched if not d.delta[U.name])


@pytest.mark.slow
def test_four_unit_adaptive_value_never_above_fixed():
    """The adaptive feasible set contains the fixed one (every gain at 0.5)."""
    T, Ps, insts = _case_study(2, 2, 10, seed=31)
    ad = MinmaxMPC(Ps, "adaptive", settings=EXACT, topology=T)
    fx = MinmaxMPC(Ps, "fixed", settings=EXACT, topology=T)
    better = 0
    for inst in insts:
        a, f = ad.solve(**inst), fx.solve(**inst)
        assert a.path == f.path == "optimal"
        assert a.objective <= f.objective * (1 + 1e-6) + 1e-9
        better += a.objective < f.objective * (1 - 1e-4)
    assert better >= 1  # not vacuous: the gains matter on some instances


@pytest.mark.slow
@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_three_units_shares_form_has_the_papers_bilinear_optimum(gains):
    """The projection (docs/controller.md, Derivations) for N units against the
    paper's literal form with chi_i, mu and the setpoints as variables and
    chi_i d_i = mu for every unit."""
    T, Ps, insts = _case_study(2, 1, 16, seed=3)
    # the instances the bilinear adaptive form solves in under 0.4 s on an idle 2-core
    # machine (the others of the 16 take 2-5 s, one over a minute)
    insts = [insts[i] for i in (1, 3, 6, 8, 9, 10, 13, 14, 15)]
    lit = MinmaxMPC(Ps, gains, settings=EXACT, formulation="paper", topology=T)
    shares = MinmaxMPC(Ps, gains, settings=EXACT, topology=T)
    assert lit.problem.convex == (gains == "fixed")
    for inst in insts:
        a, b = shares.solve(**inst), lit.solve(**inst)
        assert_optimal(a, b)
        assert abs(a.objective - b.objective) <= 2e-6 * abs(b.objective) + 1e-9


@pytest.mark.slow
def test_the_order_of_the_units_does_not_change_the_optimum():
    """Listing the same units in another order permutes rows and columns only."""
    T, Ps, insts = _case_study(2, 2, 5, seed=41)
    R = Topology(T.storage[::-1] + T.switched[::-1])   # grouped again: FCs first
    a = MinmaxMPC(Ps, "adaptive", settings=EXACT, topology=T)
    b = MinmaxMPC(Ps, "adaptive", settings=EXACT, topology=R)
    for inst in insts:
        da, db = a.solve(**inst), b.solve(**inst)
        assert abs(da.objective - db.objective) <= 1e-6 * abs(da.objective) + 1e-9
        assert da.delta == db.delta


def test_an_expensive_fc_stays_off_when_a_cheap_one_can_carry_the_load():
    """Two FCs alike but for their per-pu cost, a night-time load one FC can carry
    alone with the battery: the plan never runs the dear one without the cheap one,
    and the cheap one carries at least as much in both cases."""
    cheap = FuelCell("Fc", 0.2, 2.0, 0.13, 1.0, 0.9)
    dear = FuelCell("Fd", 0.2, 2.0, 0.13, 3.0, 0.9)
    T = Topology((dear, cheap, Battery("B", -1.0, 1.0, 0.2, 3.0, 1.5, 0.1)))
    mpc = MinmaxMPC(P, "adaptive", settings=EXACT, topology=T)
    J = P.J
    d = mpc.solve(x0=1.5, delta_prev={"Fc": 1, "Fd": 1}, w_PV_low=np.zeros(J),
                  w_PV_high=np.zeros(J), w_L_low=np.full(J, 0.9), w_L_high=np.full(J, 1.1))
    tr = d.trajectories
    assert d.path == "optimal" and d.delta == {"Fd": 0, "Fc": 1}
    assert np.all(tr["delta_Fd"] <= tr["delta_Fc"])
    for s in ("high", "low"):
        assert np.all(tr[f"p_Fc_{s}"] >= tr[f"p_Fd_{s}"] - 1e-9)


@pytest.mark.parametrize("gains", [pytest.param("fixed", marks=pytest.mark.slow), "adaptive"])
def test_four_unit_softened_problem_is_an_exact_penalty_and_the_fallback(gains):
    """On feasible 4-unit instances the softened problem has the nominal optimum
    and uses no slack; a load beyond every unit's capacity gives a soft decision
    that says how much load it sheds."""
    T, Ps, insts = _case_study(2, 2, 3, seed=61)
    mpc = MinmaxMPC(Ps, gains, settings=EXACT, topology=T)
    for inst in insts:
        d = mpc.solve(**inst)
        assert d.path == "optimal"
        pvec = mpc.problem.parameter_vector(inst["x0"], inst["delta_prev"],
                                            np.minimum(inst["w_PV_low"], Ps.p_PV_max),
                                            np.minimum(inst["w_PV_high"], Ps.p_PV_max),
                                            inst["w_L_low"], inst["w_L_high"])
        soft = mpc.soft_problem
        raw = mpc.backend.solve(soft, pvec, None)
        x = soft.polish(raw.x)
        slacks = [x[i] for n, i in soft.index.items() if n.startswith(("slack", "shed"))]
        assert raw.status == "optimal" and max(slacks) < 1e-7
        assert abs(soft.objective(x, pvec) - d.objective) <= 1e-5 * abs(d.objective) + 1e-9
    J = Ps.J
    capacity = sum(U.p_max for U in T.units)
    d = mpc.solve(x0={U.name: U.x_min for U in T.storage},
                  delta_prev={U.name: 1 for U in T.switched}, w_PV_low=[0] * J,
                  w_PV_high=[0] * J, w_L_low=[capacity + 0.5] * J,
                  w_L_high=[capacity + 0.7] * J)
    assert d.path == "soft" and d.relaxation["shed"] > 0.5
    assert all(d.delta.values())


@pytest.mark.slow
def test_four_unit_tie_break_keeps_the_optimum():
    """The tie-break (docs/controller.md) for N units: the stage is applied, and the
    plan it gives has the plain optimum's value of Problem 1 (within its 1e-7 and the gap)."""
    T, Ps, insts = _case_study(2, 2, 6, seed=71)
    tied = MinmaxMPC(Ps, "adaptive", settings=EXACT, topology=T)
    plain = MinmaxMPC(Ps, "adaptive", settings=replace(EXACT, tie_break=False), topology=T)
    assert tied._tie is not None and plain._tie is None
    for inst in insts:
        a, b = tied.solve(**inst), plain.solve(**inst)
        assert "tie-break stage not applied" not in a.message
        assert a.objective <= b.objective * (1 + 2e-7) + 1e-9
        assert b.objective <= a.objective * (1 + 1e-6) + 1e-9


def test_a_third_kind_of_unit_is_a_record_type_and_nothing_else(monkeypatch):
    """A kind of unit with a role the code has is one record type declaring its
    roles and its stage cost: a gas engine (switched on/off like an FC, its own fuel
    and start costs) plans and gets its FMU variables without a branch on its kind
    anywhere else."""
    from dataclasses import dataclass

    from microgrid import KINDS
    from microgrid.roles import SWITCHED
    from microgrid.units import GridForming
    from plant.generate import model_description

    @dataclass(frozen=True)
    class Engine(GridForming):
        name: str
        p_min: float
        p_max: float
        c_fuel: float    # per pu
        c_start: float   # per switch
        delta_0: int = 1
        kind: ClassVar[str] = "engine"
        label: ClassVar[str] = "Engine"
        roles: ClassVar[tuple] = (SWITCHED,)
        p_lo: ClassVar[float] = 0.0

        @property
        def spread(self):
            return self.p_max

        def cost(self, p, on, switch):
            return self.c_fuel * p + self.c_start * switch

    monkeypatch.setitem(KINDS, "engine", Engine)
    T = Topology.from_tables([dict(name="D", kind="engine", p_min=0.3, p_max=2.0, c_fuel=2.0,
                                   c_start=0.5), BAT])
    assert T.switched == (T.unit("D"),) and Topology.from_tables(T.to_tables()) == T
    mpc = MinmaxMPC(P, "adaptive", settings=EXACT, topology=T)
    inst = random_instance(np.random.default_rng(3), P)
    d = mpc.solve(**dict(inst, x0={"B1": inst["x0"]}, delta_prev={"D": 1}))
    assert d.path == "optimal" and set(d.inputs()) == {"u_D", "u_B1", "u_PV", "delta_D",
                                                       "chi_D", "chi_B1"}
    on = d.trajectories["delta_D"] > 0.5
    for s in ("high", "low"):   # (5a) with the engine's own limits
        p = d.trajectories[f"p_D_{s}"]
        assert np.all(p[on] >= 0.3 - 1e-6) and np.all(np.abs(p[~on]) <= 1e-6)
    xml = model_description(T)
    for name in ("delta_D", "u_D", "chi_D", "p_min_D", "tau_D", "u_ref_D", "x_B1"):
        assert f'name="{name}"' in xml, name
    assert "Engine D" in xml
