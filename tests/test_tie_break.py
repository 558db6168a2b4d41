"""The tie-break stage (docs/controller.md, Derivations): its plan is
Pareto robustly optimal among the optima of the optimum's FC commitment, it is
applied where the optimum's point is feasible only to the solver's tolerance,
and where it fails the step says so.

Pareto optimality is checked against an independent search: the same stage
stated in the paper's literal bilinear form (chi, mu and u as variables, the
sharing (10)-(11) with big-Ms) instead of the shares projection, with the
applied plan's FC commitment fixed and its minmax cost as the bound. It finds
the least sum of the two cases' costs; a plan cheaper in one case and no dearer
in the other would have a smaller sum than the applied plan's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from exact import EXACT

from controller import MicrogridParameters, MinmaxMPC
from controller.backends import make_backend
from controller.instances import (
    hard_instance,
    random_instance,
    scaled_parameters,
    scaled_topology,
    topology_instance,
)
from controller.problem import Problem1
from microgrid import paper

P = MicrogridParameters()


def paper_instances(n: int, seed: int = 101) -> list[dict]:
    """Random and hard instances of the paper's microgrid, alternately."""
    rng = np.random.default_rng(seed)
    return [(hard_instance if i % 2 else random_instance)(rng, P) for i in range(n)]


def least_sum(params, topology, gains: str, mpc: MinmaxMPC, inst: dict) -> tuple[float, float]:
    """(the applied plan's sum of both cases' costs, the least such sum the bilinear
    form finds with the applied FC commitment and a minmax cost no higher)."""
    shares = mpc.problem
    x = mpc.last_point
    pvec = mpc.instance_vector(**inst)
    applied = sum(shares.case_costs(x, pvec).values())
    bound = shares.objective(x, pvec)
    lit = Problem1(params, gains, formulation="paper", tie_break=True, topology=topology)
    commitment = [x[shares.index[n]] for n, c in zip(lit.names, lit.commitment, strict=True)
                  if c]
    tvec = np.concatenate([pvec, [bound * (1 + 1e-9) + 1e-12], np.round(commitment)])
    res = make_backend(EXACT).solve(lit, tvec, None)
    assert res.status == "optimal", res.message
    return applied, float(res.objective)


CASES = ([("paper", g, i) for g in ("fixed", "adaptive") for i in range(30)]
         + [((2, 1), "fixed", i) for i in range(15)] + [((2, 1), "adaptive", i) for i in range(10)]
         + [((1, 2), "fixed", i) for i in range(15)] + [((1, 2), "adaptive", i) for i in range(10)])


@pytest.fixture(scope="module")
def setups():
    """Per (topology, gains): the parameters, the topology, the MPC and its instances."""
    out = {}
    for key in {(t, g) for t, g, _ in CASES}:
        t, gains = key
        if t == "paper":
            T, Ps, insts = paper(), P, paper_instances(30)
        else:
            T = scaled_topology(*t)
            Ps = scaled_parameters(T)
            rng = np.random.default_rng(103)
            insts = [topology_instance(rng, T, hard=i % 2 == 1) for i in range(15)]
        out[key] = (Ps, T, MinmaxMPC(Ps, gains, settings=EXACT, topology=T), insts)
    return out


# in blocks of ten, so that two test workers share the 110 bilinear solves
BLOCKS = [CASES[i:i + 10] for i in range(0, len(CASES), 10)]


@pytest.mark.slow
@pytest.mark.parametrize("block", BLOCKS, ids=[
    f"{t if t == 'paper' else f'{t[0]}FC-{t[1]}B'}-{g}-{i}" for (t, g, i), *_ in BLOCKS])
def test_no_plan_of_the_same_commitment_dominates_the_applied_one(setups, block):
    """110 instance-configurations of the paper's microgrid, two FCs and a battery,
    and an FC and two batteries: the applied plan's sum of the two cases' costs is
    the least the bilinear form finds, to a relative 5e-6 plus 3e-7. Each stage is
    solved to a relative gap of 1e-6 and to SCIP's feasibility tolerance 1e-7 on
    rows whose cost coefficients reach about 2 per pu, which moves a cost by up to
    2e-7 absolute: objectives reach 0.0027, where a relative tolerance alone would
    be below the solvers' numerics. The plans this test exists for were dominated
    by 1e-3 to 0.2 relative."""
    worse = []
    for t, gains, i in block:
        Ps, T, mpc, insts = setups[(t, gains)]
        d = mpc.solve(**insts[i])
        assert d.path == "optimal" and d.tie_break == "applied", (t, gains, i, d.message)
        applied, best = least_sum(Ps, T, gains, mpc, insts[i])
        if applied > best * (1 + 5e-6) + 3e-7:
            worse.append(f"{t} {gains} #{i}: {applied:.9g} > {best:.9g}")
    assert not worse, "a dominating plan exists:\n" + "\n".join(worse)


@pytest.mark.parametrize("gains", ["fixed", "adaptive"])
def test_a_stage_one_point_feasible_only_to_tolerance_still_gets_the_tie_break(gains):
    """Instance 22 of the paper's seed-101 family: the optimum's point is feasible
    only to SCIP's tolerance, so no plan of its commitment meets its cost to 1e-7;
    the stage is applied with Problem 1's least cost for that commitment, solved
    again, as its bound: the cost rises by what the tolerance hid (a relative
    1e-5 at most), the cost of both cases falls."""
    inst = paper_instances(23)[22]
    plain = MinmaxMPC(P, gains, settings=replace(EXACT, tie_break=False))
    tied = MinmaxMPC(P, gains, settings=EXACT)
    a, b = plain.solve(**inst), tied.solve(**inst)
    assert a.tie_break == "off" and b.tie_break == "applied", b.message
    assert "solved again with the optimum's FC commitment fixed" in b.message
    assert a.objective <= b.objective <= a.objective * (1 + 1e-5)
    pvec = plain.instance_vector(**inst)
    ca = sum(plain.problem.case_costs(plain.last_point, pvec).values())
    cb = sum(tied.problem.case_costs(tied.last_point, pvec).values())
    assert cb <= ca + 1e-9


def test_a_failed_tie_break_is_recorded_in_the_step_and_counted(monkeypatch, tmp_path):
    """With no bound the stage can meet, every step applies the optimum's own plan
    and says so: the decision, steps.csv and the metrics."""
    import json

    import pandas as pd

    import controller.mpc as mpc_module
    from cosim.config import ExperimentConfig
    from cosim.studies.closed_loop import run

    monkeypatch.setattr(mpc_module, "TIE_BREAK_ABS", -1.0)
    d = MinmaxMPC(P, "adaptive", settings=EXACT).solve(**paper_instances(1)[0])
    assert d.path == "optimal" and d.tie_break == "failed"
    assert "tie-break stage not applied" in d.message
    folder = run(ExperimentConfig().with_hours(1.0), "fixed", tmp_path / "fixed")
    steps = pd.read_csv(folder.path / "steps.csv")
    assert steps["tie_break"].tolist() == ["failed", "failed"]
    metrics = json.loads((folder.path / "metrics.json").read_text())
    assert metrics["tie_break_failed_steps"] == 2 and metrics["paths"] == {"optimal": 2}
