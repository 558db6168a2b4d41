"""Plant speed: 48 h of plant time with inputs changed every 60 s.

Prints the FMU's CPU and wall time (median of repeats) and, as the baseline
in the same process, the same input sequence through scipy ``solve_ivp``
(RK45 and Radau on the Python statement of the equations). The Python runs
cover a shorter window (``--baseline-hours``); ratios are per simulated hour.

    python benchmarks/plant_speed.py [--hours 48] [--repeats 5] [--baseline-hours 1]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

from microgrid import paper
from plant import FMUPlant, build_fmu
from plant.parameters import PlantDynamics
from plant.reference_ode import rhs, steady_start


def input_sequence(hours: float, seed: int = 1) -> list[dict]:
    """Realistic inputs every 60 s: slow load and PV with noise, setpoints every 30 min."""
    rng = np.random.default_rng(seed)
    n = int(hours * 60)
    seq, sp = [], {}
    for k in range(n):
        t_h = k / 60
        if k % 30 == 0:
            sp = dict(u_F=float(rng.uniform(0.4, 1.5)), u_B=float(rng.uniform(-0.5, 0.5)),
                      chi_F=float(rng.uniform(0.314, 3.141)),
                      chi_B=float(rng.uniform(0.314, 3.141)), u_PV=float(rng.uniform(0.5, 3)))
        w_pv = max(0.0, 2.5 * np.sin(np.pi * ((t_h % 24) - 6) / 12)) * rng.uniform(0.8, 1.0)
        w_l = 1.0 + 0.4 * np.sin(2 * np.pi * t_h / 24) + rng.normal(0, 0.05)
        seq.append(dict(sp, w_PV=float(w_pv), w_L=float(max(w_l, 0.2)), delta_F=True))
    return seq


def run_fmu(fmu, seq) -> tuple[float, float]:
    with FMUPlant(fmu, parameters={"x_0_B": 1.5}, inputs=seq[0]) as p:
        w0, c0 = time.perf_counter(), time.process_time()
        for u in seq:
            p.set(**u)
            p.step(60.0)
            p.get_vector(("p_F", "p_B", "x_B"))
        return time.perf_counter() - w0, time.process_time() - c0


def run_scipy(seq, method: str) -> float:
    topology, dynamics = paper({"microgrid": {"x_0": 1.5}}), PlantDynamics()
    s = steady_start(seq[0], topology, dynamics)
    w0 = time.perf_counter()
    for u in seq:
        s = solve_ivp(rhs, (0, 60), s, args=(u, topology, dynamics), method=method, rtol=1e-8,
                      atol=1e-10).y[:, -1]
    return time.perf_counter() - w0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=48.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline-hours", type=float, default=1.0)
    args = ap.parse_args()
    fmu = build_fmu()
    seq = input_sequence(args.hours)
    runs = [run_fmu(fmu, seq) for _ in range(args.repeats)]
    wall = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    base_seq = seq[: int(args.baseline_hours * 60)]
    print(f"FMU, {args.hours:g} h plant time, inputs every 60 s, {args.repeats} repeats")
    print(f"  wall median {wall:.3f} s   cpu median {cpu:.3f} s   "
          f"({wall / args.hours * 1e3:.2f} ms per simulated hour)   goal <= 0.5 s")
    fmu_per_h = wall / args.hours
    for method in ("RK45", "Radau"):
        t = statistics.median(run_scipy(base_seq, method) for _ in range(3))
        per_h = t / args.baseline_hours
        print(f"scipy solve_ivp {method:5s} (Python rhs, same rtol), {args.baseline_hours:g} h: "
              f"median {t:.2f} s = {per_h:.3f} s/h; FMU is {per_h / fmu_per_h:.0f}x faster")


if __name__ == "__main__":
    main()
