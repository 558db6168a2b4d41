"""Scalability of the MPC: solve time against the number of grid-forming units.

For N = 2, 3, 4, 6, 8 grid-forming units (ceil(N/2) fuel cells, floor(N/2)
batteries, of different sizes: ``controller.instances.scaled_topology``, PV and
load scaled with the FC capacity), ``--n`` seeded instances each (half of the
random family, half of the hard one), both configurations, SCIP, and Gurobi on
the same formulation where gurobipy is installed and its licence admits the
model's size (the pip licence: 200 variables with quadratic terms). All in one
process; every solve is the closed loop's ``MinmaxMPC.solve`` (model update,
solve, certification, tie-break stage).

Printed per N and configuration: mean / median / max wall time, how many solves
proved optimality within the MPC's gap (1e-6), how many reached gap <= 1e-4
within the time limit (5 s), the median against N = 2's median (ratio), and the
growth exponent b of a least-squares fit median ~ N^b over the N measured.

    python benchmarks/scaling.py [--n 20] [--sizes 2,3,4,6,8] [--time-limit 5]
                                 [--csv FILE]

The goals: N = 4 adaptive mean <= 0.5 s with global optimality;
N = 8 solved to gap <= 1e-4 within 5 s on >= 95 % of instances.

``--fmu``: also 48 h of the generated FMU for each N (the study's data, PV and
load scaled with the FC capacity, every FC on, setpoints the capacity shares of
the net load updated every 30 min, gains 0.5, a 10-s communication grid),
median of ``--repeats`` runs, its ratio to N = 2 and the fitted growth (goal: no
worse than linear in N).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import math
import statistics

import numpy as np

from controller import MinmaxMPC, SolverSettings
from controller.instances import scaled_parameters, scaled_topology, topology_instance

GAP_GOAL = 1e-4
# Gurobi's size-limited (pip) licence: at most 2000 variables and 2000 constraints,
# and 200 variables where quadratic terms are present (as in Problem 1's cost rows)
GUROBI_MAX_ROWS, GUROBI_MAX_QUADRATIC_VARS = 2000, 200


def topology_of(n: int):
    return scaled_topology((n + 1) // 2, n // 2)


def instances_of(T, P, n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [topology_instance(rng, T, hard=i % 2 == 1) for i in range(n)]


def measure(mpc: MinmaxMPC, insts: list[dict]) -> dict:
    times, gaps, paths = [], [], []
    for inst in insts:
        d = mpc.solve(**inst)
        times.append(d.solve_time)
        gaps.append(d.gap if d.path in ("optimal", "time_limit") else math.inf)
        paths.append(d.path)
    return dict(times=times, gaps=gaps, paths=paths)


def gurobi_admits(mpc: MinmaxMPC) -> bool:
    problems = [mpc.problem, mpc.soft_problem] + ([mpc._tie] if mpc._tie else [])
    return all(len(pr.names) <= GUROBI_MAX_QUADRATIC_VARS and len(pr.lbg) <= GUROBI_MAX_ROWS
               for pr in problems)


def fmu_48h(n: int, repeats: int) -> tuple[float, int]:
    """Median wall time (s) of 48 h of the N-unit FMU, and its solver steps."""
    import time

    from plant import FMUPlant
    from plant.build import build_fmu
    from sitedata.data import MicrogridData

    T = topology_of(n)
    fmu = build_fmu(topology=T)
    cap = sum(u.p_max for u in T.units)
    scale = sum(u.p_max for u in T.switched) / 2.0
    data = MicrogridData(load_scale=0.9 * scale, p_PV_peak=4.0 * scale)
    grid = np.arange(0.0, 1800.0 + 1e-9, 10.0)
    walls, steps = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        inputs = {**{f"delta_{u.name}": True for u in T.switched},
                  **{f"chi_{u.name}": 0.5 for u in T.units}, "u_PV": 4.0 * scale}
        with FMUPlant(fmu, inputs={**inputs, "w_L": 0.5 * scale, "w_PV": 0.0}) as p:
            for k in range(96):
                times = k * 1800.0 + grid
                w_pv, w_l = data.pv_available(times), data.load(times)
                net = float(w_l[0] - min(w_pv[0], 4.0 * scale))
                p.set(**{f"u_{u.name}": net * u.p_max / cap for u in T.units})
                p.sweep(times, {"w_PV": w_pv, "w_L": w_l}, ("mu",))
            steps = int(p.get("n_steps")["n_steps"])
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), steps


def fit_exponent(sizes: list[int], medians: list[float]) -> float:
    b, _ = np.polyfit(np.log(sizes), np.log(medians), 1)
    return float(b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="instances per N (default 20)")
    ap.add_argument("--sizes", default="2,3,4,6,8", help="numbers of grid-forming units")
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--csv", help="one row per instance and solver")
    ap.add_argument("--fmu", action="store_true", help="also time 48 h of the FMU per N")
    ap.add_argument("--repeats", type=int, default=3, help="FMU runs per N (median)")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    backends = ["scip"] + (["gurobi"] if importlib.util.find_spec("gurobipy") else [])
    settings = SolverSettings(time_limit=args.time_limit, warm_start=False)
    rows, summary = [], {}
    print(f"{args.n} instances per N (half random, half hard), time limit "
          f"{args.time_limit:g} s, solvers: {', '.join(backends)}\n")
    print("| N | FCs+batteries | config | solver | variables / rows | mean s | median s | "
          "max s | optimal | gap <= 1e-4 | median / N=2 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in sizes:
        T = topology_of(n)
        P = scaled_parameters(T)
        insts = instances_of(T, P, args.n, seed=1000 + n)
        for gains in ("adaptive", "fixed"):
            for backend in backends:
                mpc = MinmaxMPC(P, gains, solver=backend, settings=settings, topology=T)
                size = f"{len(mpc.problem.names)} / {len(mpc.problem.lbg)}"
                if backend == "gurobi" and not gurobi_admits(mpc):
                    print(f"| {n} | {len(T.switched)}+{len(T.storage)} | {gains} | "
                          f"gurobi | {size} | (beyond the size-limited licence) |||||| ")
                    continue
                r = measure(mpc, insts)
                t = r["times"]
                opt = sum(p == "optimal" for p in r["paths"])
                good = sum(g <= GAP_GOAL for g in r["gaps"])
                summary[(n, gains, backend)] = dict(mean=statistics.mean(t),
                                                    median=statistics.median(t), max=max(t),
                                                    optimal=opt, good=good)
                base = summary.get((sizes[0], gains, backend), summary[(n, gains, backend)])
                print(f"| {n} | {len(T.switched)}+{len(T.storage)} | {gains} | {backend} "
                      f"| {size} | {statistics.mean(t):.3f} | {statistics.median(t):.3f} | "
                      f"{max(t):.3f} | {opt}/{len(t)} | {good}/{len(t)} | "
                      f"{statistics.median(t) / base['median']:.2f} |", flush=True)
                for i, (ti, g, p) in enumerate(zip(t, r["gaps"], r["paths"], strict=True)):
                    rows.append(dict(N=n, gains=gains, solver=backend, instance=i, time_s=ti,
                                     gap=g, path=p))
    print()
    for gains in ("adaptive", "fixed"):
        for backend in backends:
            ns = [n for n in sizes if (n, gains, backend) in summary]
            if len(ns) >= 2:
                b = fit_exponent(ns, [summary[(n, gains, backend)]["median"] for n in ns])
                print(f"{gains}, {backend}: median solve time grows as N^{b:.2f} over "
                      f"N = {', '.join(map(str, ns))}")
    goal4 = summary.get((4, "adaptive", "scip"))
    if goal4:
        print(f"goal N = 4 adaptive mean <= 0.5 s with global optimality: mean "
              f"{goal4['mean']:.3f} s, {goal4['optimal']}/{args.n} proven optimal")
    goal8 = summary.get((8, "adaptive", "scip"))
    if goal8:
        print(f"goal N = 8 gap <= 1e-4 within {args.time_limit:g} s on >= 95 %: "
              f"{goal8['good']}/{args.n} ({100 * goal8['good'] / args.n:.0f} %) adaptive, "
              f"{summary[(8, 'fixed', 'scip')]['good']}/{args.n} fixed")
    if args.fmu:
        print("\n| N | FMU 48 h, median wall s | solver steps | ratio to N = 2 |")
        print("|---|---|---|---|")
        walls = {}
        for n in sizes:
            walls[n], st = fmu_48h(n, args.repeats)
            print(f"| {n} | {walls[n]:.3f} | {st} | {walls[n] / walls[sizes[0]]:.2f} |",
                  flush=True)
        if len(sizes) >= 2:
            print(f"FMU 48 h grows as N^{fit_exponent(sizes, [walls[n] for n in sizes]):.2f} "
                  f"over N = {', '.join(map(str, sizes))} (goal: exponent <= 1)")
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
