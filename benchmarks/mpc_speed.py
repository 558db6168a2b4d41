"""MPC speed: seeded realistic instances of Problem 1, both configurations, every backend.

Prints mean, median and max wall time of ``MinmaxMPC.solve`` (model building
included), how many solves proved optimality, and per-instance ratios against
Gurobi (when installed) and against the paper's literal formulation solved by
SCIP (the baseline, run in the same process with ``--baseline``).

    python benchmarks/mpc_speed.py [--n 50] [--family random|hard] [--time-limit 5]
                                   [--baseline] [--csv FILE]

``--family hard`` draws from ``controller.instances.hard_instance`` (wide PV
spread, FC on/off boundary, SoC near a limit, a third at night). ``--csv`` writes
one row per instance: the time, path and objective of every backend and the
SCIP/Gurobi ratio, for inspection.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import statistics

import numpy as np

from controller import MicrogridParameters, MinmaxMPC, SolverSettings
from controller.instances import hard_instance, random_instance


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
    ap.add_argument("--baseline", action="store_true",
                    help="also solve the paper's literal formulation with SCIP")
    ap.add_argument("--warm", action="store_true",
                    help="warm start from the previous instance (not a closed loop)")
    ap.add_argument("--family", choices=("random", "hard"), default="random")
    ap.add_argument("--csv", help="write the per-instance table to this file")
    args = ap.parse_args()
    P = MicrogridParameters()
    rng = np.random.default_rng(args.seed)
    draw = hard_instance if args.family == "hard" else random_instance
    insts = [draw(rng, P) for _ in range(args.n)]
    settings = SolverSettings(time_limit=args.time_limit, warm_start=args.warm)
    backends = ["scip", "bonmin"] + (["gurobi"] if importlib.util.find_spec("gurobipy") else [])
    results = {}
    for gains in ("fixed", "adaptive"):
        for b in backends:
            mpc = MinmaxMPC(P, gains=gains, solver=b, settings=settings)
            results[(gains, b)] = run(f"{gains:8s} {b}", mpc, insts)
        if args.baseline and gains == "adaptive":
            mpc = MinmaxMPC(P, gains=gains, solver="scip", settings=settings,
                            formulation="paper")
            results[(gains, "scip-paper")] = run(f"{gains:8s} scip, paper's form", mpc, insts)

    print(f"{args.n} {args.family} instances (seed {args.seed}), time limit "
          f"{args.time_limit:g} s, "
          "wall time of MinmaxMPC.solve incl. model building")
    print(f"{'configuration / backend':30s} {'mean':>8s} {'median':>8s} {'max':>8s} optimal")
    for r in results.values():
        t = r["t"]
        print(f"{r['label']:30s} {t.mean():8.3f} {np.median(t):8.3f} {t.max():8.3f} "
              f"{sum(p == 'optimal' for p in r['paths'])}/{len(t)}")
    for gains in ("fixed", "adaptive"):
        ref = results.get((gains, "gurobi"))
        if ref is not None:
            ratio = results[(gains, "scip")]["t"] / ref["t"]
            print(f"{gains}: per-instance scip/gurobi ratio median {statistics.median(ratio):.2f}"
                  f" (max {ratio.max():.1f})")
    if (("adaptive", "scip-paper")) in results:
        ratio = results[("adaptive", "scip-paper")]["t"] / results[("adaptive", "scip")]["t"]
        print(f"adaptive: paper's form / projected form (SCIP) median ratio "
              f"{statistics.median(ratio):.2f}")
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.writer(fh)
            keys = list(results)
            w.writerow(["instance"] + [f"{g}_{b}_{col}" for g, b in keys
                                       for col in ("time_s", "path", "objective")]
                       + [f"{g}_scip_over_gurobi" for g in ("fixed", "adaptive")
                          if (g, "gurobi") in results])
            for i in range(args.n):
                row = [i]
                for k in keys:
                    r = results[k]
                    row += [f"{r['t'][i]:.6f}", r["paths"][i], f"{r['obj'][i]:.10g}"]
                for g in ("fixed", "adaptive"):
                    if (g, "gurobi") in results:
                        ratio = results[(g, "scip")]["t"][i] / results[(g, "gurobi")]["t"][i]
                        row.append(f"{ratio:.3f}")
                w.writerow(row)
        print(f"per-instance table: {args.csv}")
    a, f = results[("adaptive", "scip")]["obj"], results[("fixed", "scip")]["obj"]
    ok = np.isfinite(a) & np.isfinite(f)
    print(f"adaptive objective <= fixed on {np.sum(a[ok] <= f[ok] * (1 + 1e-6) + 1e-9)}/{ok.sum()}")


if __name__ == "__main__":
    main()
