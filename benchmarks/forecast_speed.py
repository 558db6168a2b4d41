"""Forecast speed: time per MPC step for both series (N = 100 scenarios, J = 6).

Prints the one-off fitting time and the median time per step of
``Forecaster.bounds`` (both series), against the baseline in the same
process: statsmodels' own conditional simulation (``apply(refit=False)`` +
``simulate(anchor='end', repetitions=N)``) for the same models.

    python benchmarks/forecast_speed.py [--steps 96]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from statsmodels.tsa.statespace.sarimax import SARIMAX

from controller import MicrogridParameters
from sitedata.data import MicrogridData
from sitedata.forecast import Forecaster


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=96)
    ap.add_argument("--baseline-steps", type=int, default=10)
    args = ap.parse_args()
    data = MicrogridData()
    t0 = time.perf_counter()
    P = MicrogridParameters()   # Table II: J = 6, dT = 0.5 h
    fc = Forecaster(data, P, hours=args.steps * P.dT)
    fit = time.perf_counter() - t0
    per = []
    for k in range(args.steps):
        t = time.perf_counter()
        fc.bounds(k)
        per.append(time.perf_counter() - t)
    ours = statistics.median(per)
    print(f"fit (data, both SARIMAX models): {fit:.2f} s")
    print(f"bounds per MPC step (both series, 100 scenarios): median {ours * 1e3:.3f} ms, "
          f"max {max(per) * 1e3:.3f} ms   goal <= 20 ms")
    # baseline: statsmodels' simulation smoother for the same fitted models
    models = []
    for y, ar, m in ((fc.pv_raw, 1, fc.pv_model), (fc.w_L, 0, fc.load_model)):
        mod = SARIMAX(y[: fc.n_train], order=(ar, 0, 0), seasonal_order=(0, 1, 0, P.steps_per_day),
                      trend="n")
        params = [m.phi, m.sigma2] if ar else [m.sigma2]
        models.append((y, mod.filter(params)))
    base = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in range(args.baseline_steps):
            t = time.perf_counter()
            for y, res in models:
                r = res.apply(y[: fc.n_train + k], refit=False)
                r.simulate(6, anchor="end", repetitions=100)
            base.append(time.perf_counter() - t)
    b = statistics.median(base)
    print(f"baseline statsmodels apply + simulate per step: median {b * 1e3:.1f} ms "
          f"({b / ours:.0f}x slower)")


if __name__ == "__main__":
    main()
