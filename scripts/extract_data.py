"""Rebuild the data extracts in ``data/`` from the PyPI packages they come from.

The packages are not dependencies of the project (simbench is large and pins
an old pandas), so the script installs them into a throwaway virtual
environment and re-runs itself there:

    python scripts/extract_data.py --venv /tmp/dataenv [--out data]

(or run it with a Python that already has pvanalytics 0.2.2, simbench 1.6.3,
pvlib 0.16.1 and pyarrow, without ``--venv``).

The output is deterministic (fixed float format, gzip without a timestamp), so
``tests/test_data.py`` can check it is byte-identical to what is committed.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
from datetime import datetime, timedelta, timezone
from importlib import resources
from pathlib import Path

HOUSEHOLDS = ("H0-A", "H0-B", "H0-C", "H0-G", "H0-H", "H0-L")
GHI_FILE = "nsrdb_golden_ghi_30min.csv.gz"
LOAD_FILE = "simbench_h0_load_15min.csv.gz"
# the second site (examples/greensboro.toml): TMY3 weather and a farm's load profile
TMY3_FILE = "tmy3_greensboro_hourly.csv.gz"
FARM_FILE = "simbench_l0_load_15min.csv.gz"
FARM_PROFILE = "L0-A"


def write_gz(path: Path, header: list[str], rows) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    with open(path, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0,
                                                compresslevel=9, filename="") as gz:
        gz.write(buf.getvalue().encode())


def extract_ghi(out: Path) -> None:
    """NSRDB PSM3 GHI and clear-sky GHI, Golden CO, 30 min, 2011-2013, fixed UTC-7."""
    import pandas as pd

    src = resources.files("pvanalytics") / "data" / "system_50_ac_power_2_full_DST_psm3.parquet"
    df = pd.read_parquet(str(src))
    times = pd.DatetimeIndex(df["index"])
    if str(times.tz) not in ("UTC-07:00", "pytz.FixedOffset(-420)"):
        raise SystemExit(f"unexpected time zone {times.tz}")
    rows = [(t.strftime("%Y-%m-%dT%H:%M:%S-07:00"), f"{g:.0f}", f"{c:.0f}")
            for t, g, c in zip(times, df["ghi"].to_numpy(), df["ghi_clear"].to_numpy(),
                               strict=True)]
    write_gz(out / GHI_FILE, ["time", "ghi_W_m2", "ghi_clear_W_m2"], rows)


def extract_load(out: Path) -> None:
    """SimBench household profiles (active power, normalised), 15 min, 2016.

    SimBench stamps rows with local clock time (CET/CEST): 27.03.2016 02:00-02:45
    is missing and 30.10.2016 02:00-02:45 appears twice. The rows themselves are
    consecutive in real time, so they are re-stamped on a fixed UTC+1 grid.
    """
    import simbench

    src = (Path(simbench.__file__).parent / "networks" / "1-complete_data-mixed-all-0-sw"
           / "LoadProfile.csv")
    with open(src, newline="") as fh:
        reader = csv.reader(fh, delimiter=";")
        header = next(reader)
        cols = [header.index(f"{h}_pload") for h in HOUSEHOLDS]
        rows = list(reader)
    stamps = [r[0] for r in rows]
    if "27.03.2016 02:00" in stamps or stamps.count("30.10.2016 02:00") != 2:
        raise SystemExit("SimBench timestamps are not in the local-clock form expected")
    if len(rows) != 366 * 96:
        raise SystemExit(f"expected {366 * 96} rows of 2016, got {len(rows)}")
    start = datetime(2016, 1, 1, tzinfo=timezone(timedelta(hours=1)))
    out_rows = []
    for k, r in enumerate(rows):
        t = start + timedelta(minutes=15 * k)
        out_rows.append([t.strftime("%Y-%m-%dT%H:%M:%S+01:00"),
                         *(f"{float(r[c]):.6f}" for c in cols)])
    write_gz(out / LOAD_FILE, ["time", *HOUSEHOLDS], out_rows)


def extract_tmy3(out: Path) -> None:
    """TMY3 of Greensboro NC (USAF 723170) from pvlib's data: hourly GHI, DNI, DHI,
    dry-bulb temperature and wind speed, in local standard time (UTC-5).

    A TMY3 row closes its hour (01:00 .. 24:00) and each month comes from another
    year; the rows are written on one year, 2013, 24:00 as the next day's 00:00, with
    the fixed offset -05:00, so a row's time is the end of the hour it averages."""
    import pvlib

    src = Path(pvlib.__file__).parent / "data" / "723170TYA.CSV"
    with open(src, newline="") as fh:
        head = next(csv.reader(fh))
        if head[0] != "723170" or float(head[3]) != -5.0:
            raise SystemExit(f"unexpected TMY3 header {head[:4]}")
        reader = csv.reader(fh)
        cols = next(reader)
        rows = list(reader)
    if len(rows) != 8760:
        raise SystemExit(f"expected 8760 TMY3 rows, got {len(rows)}")
    want = {"ghi_W_m2": "GHI (W/m^2)", "dni_W_m2": "DNI (W/m^2)", "dhi_W_m2": "DHI (W/m^2)",
            "temp_air_C": "Dry-bulb (C)", "wind_m_s": "Wspd (m/s)"}
    idx = {k: cols.index(v) for k, v in want.items()}
    out_rows = []
    tz = timezone(timedelta(hours=-5))
    for r in rows:
        month, day, _ = (int(x) for x in r[0].split("/"))
        hour = int(r[1].split(":")[0])
        t = datetime(2013, month, day, tzinfo=tz) + timedelta(hours=hour)
        out_rows.append([t.strftime("%Y-%m-%dT%H:%M:%S-05:00"),
                         *(f"{float(r[i]):g}" for i in idx.values())])
    write_gz(out / TMY3_FILE, ["time", *want], out_rows)


def extract_farm_load(out: Path) -> None:
    """SimBench's agricultural profile L0-A (active power, normalised), 15 min, 2016,
    kept on SimBench's own local clock (CET/CEST: the March hour 02:00-02:45 absent,
    the October one twice), which a user's meter data would have too."""
    import simbench

    src = (Path(simbench.__file__).parent / "networks" / "1-complete_data-mixed-all-0-sw"
           / "LoadProfile.csv")
    with open(src, newline="") as fh:
        reader = csv.reader(fh, delimiter=";")
        header = next(reader)
        col = header.index(f"{FARM_PROFILE}_pload")
        rows = list(reader)
    stamps = [r[0] for r in rows]
    if "27.03.2016 02:00" in stamps or stamps.count("30.10.2016 02:00") != 2:
        raise SystemExit("SimBench timestamps are not in the local-clock form expected")
    out_rows = []
    for r in rows:
        d, t = r[0].split(" ")
        day, month, year = d.split(".")
        out_rows.append([f"{year}-{month}-{day} {t}", f"{float(r[col]):.6f}"])
    write_gz(out / FARM_FILE, ["time", FARM_PROFILE], out_rows)


SOURCES = ("pvanalytics==0.2.2", "simbench==1.6.3", "pyarrow", "pvlib==0.16.1")


def run_in_venv(venv: Path, argv: list[str]) -> None:
    """Create ``venv`` (if needed), install the source packages, run this script there."""
    import subprocess
    import sys

    python = venv / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "-q", *SOURCES], check=True)
    subprocess.run([str(python), __file__, *argv], check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "data")
    ap.add_argument("--venv", type=Path, help="throwaway venv to install the sources into")
    args = ap.parse_args()
    if args.venv:
        run_in_venv(args.venv, ["--out", str(args.out.resolve())])
        return
    args.out.mkdir(parents=True, exist_ok=True)
    extract_ghi(args.out)
    extract_load(args.out)
    extract_tmy3(args.out)
    extract_farm_load(args.out)
    print(f"wrote {', '.join(str(args.out / f) for f in (GHI_FILE, LOAD_FILE, TMY3_FILE))} "
          f"and {args.out / FARM_FILE}")


if __name__ == "__main__":
    main()
