"""Data path speed: what the PV and load series cost per MPC step of a run.

Per MPC step the closed loop reads w_PV and w_L at every communication point of
the interval (``pv_available``, ``load``; 130 points with the default steps) and
the forecasts read interval means (``interval_means`` once per run). Timed for
the shipped extracts (the baseline, in the same process), the same data read
from the user's CSV files, a one-minute PV file and the example site's pvlib
PVWatts source; the one-off reading time (parsing, checks, pvlib) beside it.

    python benchmarks/data_speed.py [--steps 96] [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.config import ExperimentConfig, open_data
from cosim.engine.loop import comm_grid
from sitedata.data import DATA_DIR, GHI_FILE, HOUSEHOLDS, LOAD_FILE, MicrogridData
from sitedata.sources import Source

ROOT = Path(__file__).resolve().parent.parent


def sources(folder: Path) -> dict[str, callable]:
    """name -> a function that builds the MicrogridData of that source."""
    g = pd.read_csv(DATA_DIR / GHI_FILE)
    ld = pd.read_csv(DATA_DIR / LOAD_FILE)
    ld["load"] = ld[list(HOUSEHOLDS)].sum(axis=1)
    g.to_csv(folder / "ghi.csv", index=False)
    ld[["time", "load"]].to_csv(folder / "load.csv", index=False)
    # one-minute PV for 2012 (the 30-min signal's interpolant sampled every minute)
    t = pd.to_datetime(g["time"])
    fine_t = pd.date_range("2011-12-01", "2013-01-01", freq="1min", tz="-07:00",
                           inclusive="left")
    x = (t - t.iloc[0]).dt.total_seconds().to_numpy()
    xf = (fine_t - t.iloc[0]).total_seconds().to_numpy()
    pd.DataFrame({"time": fine_t.strftime("%Y-%m-%dT%H:%M:%S-07:00"),
                  "ghi": np.interp(xf, x, g["ghi_W_m2"].to_numpy())}).to_csv(
        folder / "ghi_1min.csv", index=False)
    irr = dict(quantity="irradiance", unit="W/m2")
    load = Source(str(folder / "load.csv"), "load", scale=0.9, align="day_of_year")
    site = ExperimentConfig.from_toml(ROOT / "examples" / "greensboro.toml")
    return {
        "shipped extracts": lambda: MicrogridData(),
        "the same data as CSV files": lambda: MicrogridData(
            pv_source=Source(str(folder / "ghi.csv"), "ghi_W_m2",
                             clear_sky_column="ghi_clear_W_m2", **irr), load_source=load),
        "one-minute PV file": lambda: MicrogridData(
            pv_source=Source(str(folder / "ghi_1min.csv"), "ghi", **irr), load_source=load),
        "pvlib PVWatts (examples/greensboro.toml)": lambda: open_data(site.data),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=96)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cfg = ExperimentConfig()
    grid = comm_grid(cfg.run, cfg.microgrid.interval_s)
    with tempfile.TemporaryDirectory() as tmp:
        made = sources(Path(tmp))
        rows, base = [], None
        # the baseline first and again last: how much the machine drifted meanwhile
        order = [*made, "shipped extracts"]
        for i, name in enumerate(order):
            t = time.perf_counter()
            data = made[name]()
            read_s = time.perf_counter() - t
            if i == len(order) - 1:
                name += " (again, last)"
            per = []
            data.pv_available(grid)  # warm-up: first calls allocate
            data.load(grid)
            for _ in range(args.repeat):
                for k in range(args.steps):
                    times = k * cfg.microgrid.interval_s + grid
                    t = time.perf_counter()
                    data.pv_available(times)
                    data.load(times)
                    per.append(time.perf_counter() - t)
            med = statistics.median(per)
            base = base or med
            rows.append((name, read_s, med, med / base))
    print(f"per MPC step: w_PV and w_L at the {len(grid)} communication points of one "
          f"interval; median of {args.steps} steps x {args.repeat}")
    print(f"{'source':44s} {'read (s)':>9s} {'per step (ms)':>14s} {'ratio':>7s}")
    for name, read_s, med, ratio in rows:
        print(f"{name:44s} {read_s:9.2f} {med * 1e3:14.3f} {ratio:7.2f}")


if __name__ == "__main__":
    main()
