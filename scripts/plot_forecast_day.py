"""Draw one day's forecast bounds (eq. (21)) against the realisation (forecast_day.png).

For every MPC step k of the day, the first-step band [w_low(k|k), w_high(k|k)]
and the band six steps ahead, with the realised interval means.

    python scripts/plot_forecast_day.py [--start "2012-05-16 00:00"] [--out docs/figures]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from controller import MicrogridParameters  # noqa: E402
from cosim.analyses.plots import COLOURS, STYLE, save  # noqa: E402
from sitedata.data import MicrogridData  # noqa: E402
from sitedata.forecast import Forecaster  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--start", default="2012-05-16 00:00")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parent.parent / "docs" / "figures")
    args = ap.parse_args()
    fc = Forecaster(MicrogridData(start=args.start), MicrogridParameters(), hours=24)
    K = 48
    b = [fc.bounds(k) for k in range(K)]
    r = [fc.realised(k) for k in range(K)]
    t = np.arange(K) * 0.5
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 3.4), sharex=True)
        for ax, s, name in ((axes[0], "PV", "PV availability"), (axes[1], "L", "load")):
            for j, alpha in ((5, 0.18), (0, 0.45)):
                lo = [b[k - j][f"w_{s}_low"][j] for k in range(j, K)]
                hi = [b[k - j][f"w_{s}_high"][j] for k in range(j, K)]
                ax.fill_between(t[j:], lo, hi, step="post", color=COLOURS[s], alpha=alpha, lw=0,
                                label=f"band, {j + 1} step{'s' if j else ''} ahead")
            ax.step(t, [x[f"w_{s}"][0] for x in r], where="post", color="k", lw=0.7,
                    label="realised (30 min mean)")
            ax.set_ylabel(f"{name} (pu)")
            ax.legend(loc="upper left")
        axes[1].set_xlabel(f"hours from {args.start} (local standard time, UTC-7)")
        fig.tight_layout()
    for p in save(fig, args.out / "forecast_day"):
        print(p)


if __name__ == "__main__":
    main()
