"""MPC speed: seeded instances of Problem 1, both configurations, every backend.

Prints mean, median and max wall time of ``MinmaxMPC.solve`` (model building and
the plan's certification included), how many solves proved optimality (gap <=
1e-6), and per-instance ratios against Gurobi on the same formulation (when
gurobipy is installed), all in one process.

    python benchmarks/mpc_speed.py [--n 50] [--family random|hard] [--time-limit 5]
                                   [--levers] [--csv FILE]

``--family hard`` draws from ``controller.instances.hard_instance`` (wide PV
spread, FC on/off boundary, SoC near a limit, half at night). ``--levers`` adds,
for the adaptive configuration, the variants that measure each lever of the MPC
speed work against the default in the same run: the paper's literal bilinear
form (SCIP and Gurobi), the shares form with SCIP's default settings, the
default with a warm start from the previous instance's plan, and SCIP building
its model afresh for every instance instead of changing it in place. Problem 1 alone is
timed without the tie-break stage; the rows "+ tie-break" time the MPC step as
the closed loop runs it. ``--csv`` writes one
row per instance: time, path and objective of every variant and the SCIP/Gurobi
ratios, for inspection.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import statistics

import numpy as np

from controller import MicrogridParameters, MinmaxMPC, SolverSettings
from controller.backends import ScipBackend
from controller.instances import hard_instance, random_instance


class ScipDefaults(ScipBackend):
    """SCIP with its own defaults for the convex model (heuristics and the
    aggregation separator on, feasibility tolerance 1e-7 kept): the settings lever."""

    def configure(self, model) -> None:
        from pyscipopt import SCIP_PARAMSETTING

        model.setHeuristics(SCIP_PARAMSETTING.DEFAULT)
        model.setParam("separating/aggregation/freq", 10)


class ScipRebuild(ScipBackend):
    """SCIP building its model afresh for every instance: the persistent-model lever."""

    def solve(self, problem, pvec, warm):
        self._models.clear()
        return super().solve(problem, pvec, warm)


def run(label, mpc, insts):
    times, paths, objs = [], [], []
    for inst in insts:
        d = mpc.solve(**inst)
        times.append(d.solve_time)
        paths.append(d.path)
        objs.append(d.objective)
    return dict(label=label, t=np.array(times), paths=paths, obj=np.array(objs))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--levers", action="store_true",
                    help="also measure the adaptive variants of each speed lever")
    ap.add_argument("--family", choices=("random", "hard"), default="random")
    ap.add_argument("--csv", help="write the per-instance table to this file")
    args = ap.parse_args()
    P = MicrogridParameters()
    rng = np.random.default_rng(args.seed)
    draw = hard_instance if args.family == "hard" else random_instance
    insts = [draw(rng, P) for _ in range(args.n)]
    # Problem 1 alone (its global optimum), then the MPC step as the closed loop runs
    # it, with the tie-break stage (docs/controller.md, Derivations)
    settings = SolverSettings(time_limit=args.time_limit, warm_start=False, tie_break=False)
    tied = SolverSettings(**{**settings.__dict__, "tie_break": True})
    gurobi = importlib.util.find_spec("gurobipy") is not None
    backends = ["scip", "bonmin"] + (["gurobi"] if gurobi else [])
    results = {}
    for gains in ("fixed", "adaptive"):
        for b in backends:
            mpc = MinmaxMPC(P, gains=gains, solver=b, settings=settings)
            results[(gains, b)] = run(f"{gains} {b}", mpc, insts)
        for b in ("scip", "gurobi") if gurobi else ("scip",):
            mpc = MinmaxMPC(P, gains=gains, solver=b, settings=tied)
            results[(gains, f"{b}+tie-break")] = run(f"{gains} {b} + tie-break", mpc, insts)
    if args.levers:
        variants = [("scip-paper", "scip", "paper", False, None),
                    ("scip-defaults", "scip", "shares", False, ScipDefaults),
                    ("scip-warm", "scip", "shares", True, None),
                    ("scip-rebuild", "scip", "shares", False, ScipRebuild)]
        if gurobi:
            variants.append(("gurobi-paper", "gurobi", "paper", False, None))
        for key, backend, form, warm, cls in variants:
            s = SolverSettings(**{**settings.__dict__, "warm_start": warm})  # no tie-break
            mpc = MinmaxMPC(P, gains="adaptive", solver=backend, settings=s, formulation=form)
            if cls is not None:
                mpc.backend = cls(s)
            results[("adaptive", key)] = run(f"adaptive {key}", mpc, insts)

    print(f"{args.n} {args.family} instances (seed {args.seed}), time limit "
          f"{args.time_limit:g} s; wall time of MinmaxMPC.solve (s), model building "
          "and certification included; shares form unless named")
    print(f"{'configuration / backend':28s} {'mean':>7s} {'median':>7s} {'max':>7s} optimal")
    for r in results.values():
        t = r["t"]
        print(f"{r['label']:28s} {t.mean():7.4f} {np.median(t):7.4f} {t.max():7.3f} "
              f"{sum(p == 'optimal' for p in r['paths'])}/{len(t)}")
    ratios = {}
    for gains in ("fixed", "adaptive"):
        for num, ref in (("scip", "gurobi"), ("scip", "gurobi-paper"),
                         ("scip+tie-break", "gurobi+tie-break")):
            if (gains, ref) in results:
                ratios[(gains, f"{num} / {ref}")] = (results[(gains, num)]["t"]
                                                     / results[(gains, ref)]["t"])
    for (gains, ref), ratio in ratios.items():
        print(f"{gains}: per-instance {ref} ratio median "
              f"{statistics.median(ratio):.2f} (max {ratio.max():.1f})")
    base = results[("adaptive", "scip")]["t"]
    for key in ("scip-paper", "scip-defaults", "scip-warm", "scip-rebuild"):
        if ("adaptive", key) in results:
            ratio = results[("adaptive", key)]["t"] / base
            print(f"adaptive: {key} / default per-instance ratio median "
                  f"{statistics.median(ratio):.2f} (mean time ratio "
                  f"{results[('adaptive', key)]['t'].mean() / base.mean():.2f})")
    for key, r in results.items():
        ref = results[(key[0], "scip")]["obj"]
        ok = np.isfinite(r["obj"]) & np.isfinite(ref)
        dev = np.abs(r["obj"][ok] - ref[ok]) / np.maximum(np.abs(ref[ok]), 1e-9)
        if key[1] != "scip" and len(dev):
            print(f"{key[0]} {key[1]}: objective vs SCIP, max relative difference "
                  f"{dev.max():.1e} on {ok.sum()} instances")
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.writer(fh)
            keys = list(results)
            w.writerow(["instance"] + [f"{g}_{b}_{col}" for g, b in keys
                                       for col in ("time_s", "path", "objective")]
                       + [f"{g}_{ref.replace(' / ', '_over_')}" for g, ref in ratios])
            for i in range(args.n):
                row = [i]
                for k in keys:
                    r = results[k]
                    row += [f"{r['t'][i]:.6f}", r["paths"][i], f"{r['obj'][i]:.10g}"]
                row += [f"{ratio[i]:.3f}" for ratio in ratios.values()]
                w.writerow(row)
        print(f"per-instance table: {args.csv}")
    a, f = results[("adaptive", "scip")]["obj"], results[("fixed", "scip")]["obj"]
    ok = np.isfinite(a) & np.isfinite(f)
    print(f"adaptive objective <= fixed on {np.sum(a[ok] <= f[ok] * (1 + 1e-6) + 1e-9)}/{ok.sum()}")


if __name__ == "__main__":
    main()
