"""Per-step decision time of every configuration, on the same instances.

Each instance is a step of the default study's 48 h: the forecaster's bounds (or
its first K scenarios, or its median, or the realised means, as the
configuration plans) at step k, with a seeded state of charge and previous FC
bit. Every configuration's controller (cosim.engine.loop.controller_of) decides
all of them in one process; the table gives median, mean and max wall time of
``solve`` (model building, certification and fallbacks included) and the ratio of
medians against ``adaptive`` measured in the same run.

    python benchmarks/controller_speed.py [--n 24] [--levers] [--soft]

``--levers`` adds the scenario MPC's variants: K = 5 and 20 beside the default,
the robust horizon over the whole horizon, SCIP's model changed in place
between instances instead of rebuilt (what makes a resumed run differ), and
SCIP's defaults with the RLT separator in place of the lean tuning.

``--soft`` times the softened problems alone (the fallback's solve, without the
nominal attempt) on instances as the year's softened steps are: the
battery just above x_min at night with the load's scenarios reaching above the
FC's p_max (the SoC slacks act). The scenario MPC plans with the K scenarios,
Problem 1 with their envelope; the lever is the scenario MPC softened with the
deviations as d_i = beta_i Delta, Delta their sum. Each row also counts the
instances on which its nominal problem is infeasible.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from controller.scenario import ScenarioMPC, ScenarioProblem, ScenarioSettings
from cosim.config import ExperimentConfig, configurations, open_data
from cosim.engine.loop import controller_of, forecast_of, scenarios_of
from sitedata.forecast import Forecaster


class InPlace(ScenarioProblem):
    """The scenario problem with SCIP's model changed in place between instances."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.persistent = True


class Bilinear(ScenarioProblem):
    """The scenario problem with SCIP's "bilinear" tuning (its defaults and the RLT
    separator, as for Problem 1's paper form) in place of the lean one."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.tuning = "bilinear"


class DeltaSoft(ScenarioProblem):
    """The scenario problem softened with d_i = beta_i Delta (Delta the sum of the
    deviations) in place of z_i = beta_i shed."""

    def __init__(self, *a, **kw):
        super().__init__(*a, soft_sharing="delta", **kw)


def instances(n: int, seed: int = 7) -> list[tuple[int, float, int]]:
    rng = np.random.default_rng(seed)
    ks = np.linspace(0, 95, n).astype(int)
    return [(int(k), float(rng.uniform(0.25, 2.9)), int(rng.integers(0, 2))) for k in ks]


def time_controller(ctl, fc: Forecaster, conf, K: int, insts) -> tuple[list[float], list[str]]:
    times, paths = [], []
    for k, x0, dp in insts:
        f, _ = forecast_of(fc, k, conf, K)
        t0 = time.perf_counter()
        d = ctl.solve(x0=x0, delta_prev=dp, **f)
        times.append(time.perf_counter() - t0)
        paths.append(d.path)
    return times, paths


def soft_instances(fc: Forecaster, K: int, n: int, seed: int = 11) -> list[tuple]:
    """(x0, delta_prev, PV scenarios, load scenarios) of ``n`` infeasible steps: night
    steps of the 48 h, the load scaled so that its highest first-step scenario is
    2.0 .. 2.3 pu (the FC's p_max is 2.0), the battery 0 .. 0.02 pu h above x_min."""
    rng = np.random.default_rng(seed)
    nights = [k for k in range(96) if fc.scenarios(k)[0][:K].max() == 0.0]
    out = []
    for k in np.resize(nights, n):
        pv, load = (a[:K] for a in fc.scenarios(int(k)))
        load = load * (2.0 + 0.3 * rng.random()) / load[:, 0].max()
        out.append((0.2 + 0.02 * rng.random(), 1, pv, load))
    return out


def time_soft(cfg: ExperimentConfig, fc: Forecaster, n: int) -> None:
    K = cfg.section("scenario").K
    insts = soft_instances(fc, K, n)
    print(f"{n} night instances (battery at x_min, load above the FC); wall time of the "
          "softened problem's solve, s")
    print(f"{'configuration':34s}{'median':>9s}{'mean':>9s}{'max':>9s}  statuses")
    delta = ScenarioMPC(cfg.microgrid, "adaptive", cfg.solver,
                        scenario=ScenarioSettings(K=K), problem_class=DeltaSoft)
    for name, ctl in [*((n, controller_of(cfg, n)) for n in
                        ("adaptive", "fixed", "scenario", "scenario_fixed")),
                      ("scenario, soft as d = beta Delta", delta)]:
        times, statuses, infeasible = [], [], 0
        for x0, dp, pv, load in insts:
            if isinstance(ctl, ScenarioMPC):
                pvec = ctl.instance_vector(x0, dp, pv, load)
            else:
                pvec = ctl.instance_vector(x0, dp, pv.min(axis=0), pv.max(axis=0),
                                           load.min(axis=0), load.max(axis=0))
            raw = ctl.backend.solve(ctl.soft_problem, pvec, None)
            times.append(raw.time)
            statuses.append(raw.status)
            infeasible += ctl.backend.solve(ctl.problem, pvec, None).status == "infeasible"
        counts = {p: statuses.count(p) for p in sorted(set(statuses))}
        print(f"{name:34s}{statistics.median(times):9.4f}{statistics.fmean(times):9.4f}"
              f"{max(times):9.4f}  {counts}, nominal infeasible on {infeasible}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=24, help="instances (steps of the 48 h)")
    ap.add_argument("--levers", action="store_true")
    ap.add_argument("--soft", action="store_true", help="time the softened problems only")
    args = ap.parse_args()
    cfg = ExperimentConfig()
    fc = Forecaster(open_data(cfg.data), cfg.microgrid, hours=48, settings=cfg.forecast)
    if args.soft:
        time_soft(cfg, fc, args.n)
        return
    insts = instances(args.n)
    rows = []
    known = configurations()
    variants = [(name, controller_of(cfg, name), conf, scenarios_of(cfg, name))
                for name, conf in known.items()]
    if args.levers:
        mg, solver = cfg.microgrid, cfg.solver
        sc = known["scenario"]
        for K in (5, 20):
            variants.append((f"scenario, K = {K}", ScenarioMPC(
                mg, "adaptive", solver, scenario=ScenarioSettings(K=K)), sc, K))
        K = cfg.section("scenario").K
        variants.append(("scenario, robust horizon J", ScenarioMPC(
            mg, "adaptive", solver, scenario=ScenarioSettings(K=K, robust_horizon=mg.J)),
            sc, K))
        for label, kind in (("scenario, model changed in place", InPlace),
                            ("scenario, SCIP defaults + RLT", Bilinear)):
            variants.append((label, ScenarioMPC(mg, "adaptive", solver,
                                                scenario=ScenarioSettings(K=K),
                                                problem_class=kind), sc, K))
    for name, ctl, conf, K in variants:
        times, paths = time_controller(ctl, fc, conf, K, insts)
        rows.append((name, times, paths))
    base = statistics.median(rows[0][1])
    print(f"{len(insts)} instances (steps of the default 48 h, seeded states); wall time "
          "of solve() per step, s")
    print(f"{'configuration':34s}{'median':>9s}{'mean':>9s}{'max':>9s}{'vs adaptive':>13s}"
          "  paths")
    for name, times, paths in rows:
        med = statistics.median(times)
        counts = {p: paths.count(p) for p in sorted(set(paths))}
        print(f"{name:34s}{med:9.4f}{statistics.fmean(times):9.4f}{max(times):9.4f}"
              f"{med / base:12.2f}x  {counts}")


if __name__ == "__main__":
    main()
