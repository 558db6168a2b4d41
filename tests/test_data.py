"""The shipped data extracts and their loading."""

from __future__ import annotations

import gzip
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sitedata.data import DATA_DIR, GHI_FILE, LOAD_FILE, DataError, MicrogridData, check_series

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def data():
    return MicrogridData()


def test_irradiance_extract_as_documented(data):
    g = data.ghi
    assert len(g) == 3 * 365 * 48 + 48  # 2011-2013, 2012 a leap year, 30 min
    assert g.index[0] == pd.Timestamp("2011-01-01 00:00")
    assert g.index[-1] == pd.Timestamp("2013-12-31 23:30")
    assert g.min() == 0 and 1000 < g.max() < 1200
    assert (data.ghi_clear >= 0).all()
    # no sun at local midnight, the sun is up at local noon in June
    assert g[g.index.hour == 0].max() == 0
    assert g["2012-06-10 12:00"] > 500


def test_load_extract_as_documented(data):
    raw = pd.read_csv(DATA_DIR / LOAD_FILE)
    assert len(raw) == 366 * 96
    assert list(raw.columns) == ["time", "H0-A", "H0-B", "H0-C", "H0-G", "H0-H", "H0-L"]
    assert raw["time"].iloc[0] == "2016-01-01T00:00:00+01:00"
    assert raw["time"].iloc[-1] == "2016-12-31T23:45:00+01:00"
    s = data.load_raw
    assert s.max() / s.mean() == pytest.approx(2.8, abs=0.05)
    # local-clock artefacts fixed: continuous fixed-offset grid through March and October
    check_series(s["2016-03-27":"2016-03-28"], "load", pd.Timedelta("15min"))
    check_series(s["2016-10-30":"2016-10-31"], "load", pd.Timedelta("15min"))


def test_default_scale_keeps_the_night_within_fc_and_battery(data):
    w = data.load_scale * data.load_raw.resample("30min").mean()
    assert w.mean() == pytest.approx(1.02, abs=0.01)
    assert w.max() < 2.0 + 1.0


def test_signals_and_interval_means(data):
    t = np.arange(0, 48 * 3600, 900.0)
    pv, load = data.pv_available(t), data.load(t)
    assert pv.min() >= 0 and pv.max() <= data.p_PV_peak * 1.2
    assert load.min() > 0 and np.all(np.isfinite(load))
    means = data.interval_means(0, 96, 0.5)
    # interval means of the piecewise-linear signals (trapezoid on a fine grid)
    fine = np.linspace(0, 1800, 1801)
    ref = np.trapezoid(data.load(fine), fine) / 1800
    assert means["w_L"][0] == pytest.approx(ref, rel=1e-9)
    ref = np.trapezoid(data.pv_available(fine + 1800 * 30), fine) / 1800
    assert means["w_PV"][30] == pytest.approx(ref, rel=1e-9)


def test_load_maps_by_day_of_year_and_time_of_day(data):
    d = MicrogridData(start="2012-05-15 06:15")
    expect = data.load_scale * data.load_raw[pd.Timestamp("2016-05-15 06:15")]
    assert d.load(0.0)[0] == pytest.approx(expect)


def test_window_outside_the_data_is_a_clear_error():
    d = MicrogridData(start="2014-02-01 00:00")
    with pytest.raises(DataError, match="outside the irradiance data"):
        d.interval_means(0, 10, 0.5)


def test_bad_start_and_scale():
    with pytest.raises(DataError, match="start = 'yesterday' is not a date"):
        MicrogridData(start="yesterday")
    with pytest.raises(DataError, match="load_scale = -1 must be > 0"):
        MicrogridData(load_scale=-1)


def test_nan_and_gaps_are_reported(tmp_path):
    for name in (GHI_FILE, LOAD_FILE):
        (tmp_path / name).write_bytes((DATA_DIR / name).read_bytes())
    g = pd.read_csv(DATA_DIR / GHI_FILE)
    g.loc[100, "ghi_W_m2"] = np.nan
    g.to_csv(tmp_path / GHI_FILE, index=False)
    with pytest.raises(DataError, match="GHI has 1 missing"):
        MicrogridData(data_dir=tmp_path)
    g = pd.read_csv(DATA_DIR / GHI_FILE).drop(index=200)
    g.to_csv(tmp_path / GHI_FILE, index=False)
    with pytest.raises(DataError, match="GHI has a gap"):
        MicrogridData(data_dir=tmp_path)


def _damaged(data: bytes, how: str) -> bytes:
    if how == "truncated":
        return data[: len(data) // 2]
    if how == "not gzip":
        return b"time,ghi_W_m2\n2012-01-01,1\n"
    text = gzip.decompress(data).decode().splitlines()
    head, row = text[0].split(","), text[500].split(",")
    row[head.index("ghi_W_m2") if "ghi_W_m2" in head else 1] = "abc"
    text[500] = ",".join(row)
    return gzip.compress(("\n".join(text) + "\n").encode())


@pytest.mark.parametrize("name", [GHI_FILE, LOAD_FILE])
@pytest.mark.parametrize("how, what", [("truncated", "is truncated"),
                                       ("not gzip", "is not a gzip-compressed CSV"),
                                       ("text in a cell", "has a cell that is not a number")])
def test_a_damaged_data_file_is_named_with_what_is_wrong_and_how_to_restore_it(
        tmp_path, name, how, what):
    for n in (GHI_FILE, LOAD_FILE):
        (tmp_path / n).write_bytes((DATA_DIR / n).read_bytes())
    (tmp_path / name).write_bytes(_damaged((DATA_DIR / name).read_bytes(), how))
    with pytest.raises(DataError) as info:
        MicrogridData(data_dir=tmp_path)
    text = str(info.value)
    assert str(tmp_path / name) in text and what in text, text
    assert "scripts/extract_data.py" in text and "\n" not in text


EXTRACT_PYTHON = os.environ.get("DROOPMPC_EXTRACT_PYTHON") or (
    sys.executable if importlib.util.find_spec("simbench") and
    importlib.util.find_spec("pvanalytics") else None)


@pytest.mark.skipif(EXTRACT_PYTHON is None,
                    reason="the source packages simbench and pvanalytics are not installed "
                           "(set DROOPMPC_EXTRACT_PYTHON to a Python that has them)")
def test_extraction_script_reproduces_the_extracts_byte_for_byte(tmp_path):
    subprocess.run([EXTRACT_PYTHON, str(ROOT / "scripts" / "extract_data.py"), "--out",
                    str(tmp_path)], check=True, capture_output=True)
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == sorted(p.name for p in DATA_DIR.glob("*.csv.gz"))
    for name in written:
        assert (tmp_path / name).read_bytes() == (DATA_DIR / name).read_bytes(), name
