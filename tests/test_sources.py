"""A user's own PV and load files: read exactly as the shipped extracts, every unfit
file refused in one line before anything is written, PV power from weather by pvlib."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from cli_inprocess import assert_refused_before_any_folder, droopmpc, one_error_line

from controller.parameters import MicrogridParameters
from cosim.config import ConfigError, ExperimentConfig
from sitedata.data import DATA_DIR, HOUSEHOLDS, LOAD_FILE, MicrogridData
from sitedata.forecast import Forecaster
from sitedata.sources import DataError, PVSystem, Source, read

GHI_FILE = "nsrdb_golden_ghi_30min.csv.gz"
IRR = dict(quantity="irradiance", unit="W/m2", clear_sky_column="ghi_clear_W_m2")


@pytest.fixture(scope="module")
def shipped_as_files(tmp_path_factory):
    """The shipped extracts written out as a user would have them."""
    d = tmp_path_factory.mktemp("files")
    g = pd.read_csv(DATA_DIR / GHI_FILE)
    ld = pd.read_csv(DATA_DIR / LOAD_FILE)
    ld["load"] = ld[list(HOUSEHOLDS)].sum(axis=1)
    g.to_csv(d / "ghi.csv", index=False)
    ld[["time", "load"]].to_csv(d / "load.csv", index=False)
    g.to_parquet(d / "ghi.parquet")
    # local clock time of another zone, with daylight saving, no offsets written
    berlin = pd.to_datetime(g["time"]).dt.tz_convert("Europe/Berlin").dt.tz_localize(None)
    g.assign(time=berlin.dt.strftime("%Y-%m-%d %H:%M")).to_csv(d / "ghi_berlin.csv",
                                                                index=False)
    # another fixed offset written in the times, as a Parquet timestamp column
    kolkata = pd.to_datetime(g["time"]).dt.tz_convert("+05:30")
    g.assign(time=kolkata).to_parquet(d / "ghi_kolkata.parquet")
    # 15 min: the midpoints of the linear interpolant (the same signal, more knots)
    t = pd.to_datetime(g["time"])
    mid = g[["ghi_W_m2", "ghi_clear_W_m2"]].rolling(2).mean().iloc[1:]
    mid["time"] = (t.iloc[:-1] + pd.Timedelta("15min")).to_numpy()
    fine = pd.concat([g.assign(time=t), mid.assign(time=pd.to_datetime(mid["time"]))])
    fine = fine.sort_values("time")
    fine.assign(time=fine["time"].map(lambda x: x.isoformat())).to_csv(d / "ghi_15min.csv",
                                                                         index=False)
    # 1 h: every other GHI sample, every fourth load sample
    g.iloc[::2].to_csv(d / "ghi_1h.csv", index=False)
    ld[["time", "load"]].iloc[::4].to_csv(d / "load_1h.csv", index=False)
    return d


def _files(d, pv="ghi.csv", load="load.csv", **pv_keys):
    return dict(pv_source=Source(str(d / pv), "ghi_W_m2", **{**IRR, **pv_keys}),
                load_source=Source(str(d / load), "load", scale=0.9, align="day_of_year"))


@pytest.mark.parametrize("pv, keys", [("ghi.csv", {}), ("ghi.parquet", {}),
                                      ("ghi_berlin.csv", {"time_zone": "Europe/Berlin"}),
                                      ("ghi_kolkata.parquet", {})])
def test_the_shipped_data_as_files_give_the_same_signals_bit_for_bit(shipped_as_files, pv,
                                                                       keys):
    ref = MicrogridData()
    # the run's clock is the PV site's standard time: named where the file is elsewhere
    mine = MicrogridData(utc_offset="-07:00", **_files(shipped_as_files, pv, **keys))
    t = np.arange(0.0, 48 * 3600.0, 7.3)
    assert np.array_equal(ref.pv_available(t), mine.pv_available(t))
    assert np.array_equal(ref.load(t), mine.load(t))
    a, b = ref.interval_means(-28 * 48, 28 * 48 + 102, 0.5), mine.interval_means(
        -28 * 48, 28 * 48 + 102, 0.5)
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_a_file_at_a_finer_step_of_the_same_signal_gives_the_same_means(shipped_as_files):
    ref = MicrogridData()
    mine = MicrogridData(**_files(shipped_as_files, "ghi_15min.csv"))
    assert mine.sources["[data.pv]"].step == pd.Timedelta("15min")
    a, b = ref.interval_means(-1344, 1500, 0.5), mine.interval_means(-1344, 1500, 0.5)
    np.testing.assert_allclose(b["w_PV"], a["w_PV"], rtol=1e-12, atol=1e-12)


def test_a_coarser_file_stays_within_the_stated_tolerance(shipped_as_files):
    """1-h samples of the 30-min GHI and the 15-min load: over 2012 the energies
    agree to 1 %, the 30-min interval means to an RMS of 0.15 pu (PV) and 0.1 pu
    (load) (docs/data.md)."""
    ref = MicrogridData(start="2012-01-01 00:00")
    mine = MicrogridData(start="2012-01-01 00:00",
                         **_files(shipped_as_files, "ghi_1h.csv", "load_1h.csv"))
    n = 366 * 48
    a, b = ref.interval_means(0, n, 0.5), mine.interval_means(0, n, 0.5)
    for key, rms in (("w_PV", 0.15), ("w_L", 0.1)):
        assert abs(b[key].sum() / a[key].sum() - 1) < 0.01, key
        assert np.sqrt(np.mean((b[key] - a[key]) ** 2)) < rms, key
        assert not np.array_equal(a[key], b[key])  # coarser is not the same signal


def test_a_profile_on_a_local_clock_with_daylight_saving_reads_as_one_regular_grid():
    farm = read(Source(str(DATA_DIR / "simbench_l0_load_15min.csv.gz"), "L0-A",
                       time_zone="Europe/Berlin"), "[data.load]", 10.0)
    assert len(farm.values) == 366 * 96 and farm.filled == 0
    assert (np.diff(farm.times.asi8) == 900 * 10**9).all()  # through March and October
    # the October hour twice: its first pass is summer time
    oct30 = farm.times[(farm.times.month == 10) & (farm.times.day == 30)
                       & (farm.times.hour == 2) & (farm.times.minute == 0)]
    assert [t.utcoffset() for t in oct30] == [pd.Timedelta(hours=2), pd.Timedelta(hours=1)]


# -- refusals ----------------------------------------------------------------------------

START = pd.Timestamp("2012-05-15 00:00", tz="-07:00")


def _good(n_days_before=30, n_days_after=2, step="15min") -> pd.DataFrame:
    t = pd.date_range(START - pd.Timedelta(days=n_days_before),
                      START + pd.Timedelta(days=n_days_after), freq=step)
    h = (t.hour + t.minute / 60).to_numpy()
    return pd.DataFrame({"time": [x.isoformat() for x in t],
                         "P": 1.0 + 0.3 * np.sin(2 * np.pi * h / 24)})


def _toml(path, extra="") -> str:
    return (f"[run]\nhours = 1.0\n[data]\nstart = \"2012-05-15 00:00\"\n[data.load]\n"
            f"file = \"{path}\"\nvalue_column = \"P\"\n{extra}")


def _write(tmp_path, name, frame_or_bytes):
    p = tmp_path / name
    if isinstance(frame_or_bytes, bytes):
        p.write_bytes(frame_or_bytes)
    elif name.endswith(".parquet"):
        frame_or_bytes.to_parquet(p)
    else:
        frame_or_bytes.to_csv(p, index=False)
    return p


def _bad_cases():
    g = _good()
    cases = {
        "missing column": (g.rename(columns={"P": "Q"}), "", "has no column 'P'"),
        "text in a number": (g.assign(P=g["P"].astype(object).where(g.index != 5, "1,2")), "",
                             "row 6 holds '1,2', not a number"),
        "duplicate timestamps": (pd.concat([g.iloc[:10], g.iloc[9:]]), "", "twice"),
        "unsorted timestamps": (g.iloc[[*range(0, 20), 21, 20, *range(22, len(g))]], "",
                                "not in order"),
        "gap over max_gap": (g.drop(index=range(100, 104)), "max_gap_minutes = 45\n",
                             "gap of 60 min (4 missing samples)"),
        "negative load": (g.assign(P=g["P"].where(g.index != 50, -0.2)), "", "negative load"),
        "NaN": (g.assign(P=g["P"].where(g.index != 70, np.nan)), "",
                "gap of 15 min (1 missing sample)"),
        "span too short": (_good(n_days_before=10), "", "outside [data.load], which covers"),
        "irregular step": (g.drop(index=[7]).iloc[::2], "", "not sampled on a regular"),
        "step below 1 min": (_good(n_days_before=0, n_days_after=0.01, step="30s"), "",
                             "sampling step of 0.5 min"),
        "empty file": (b"", "", "is empty"),
        "header only": (b"time,P\n", "", "has a header but no rows"),
        "binary file": (bytes(range(256)) * 40, "", "is not a readable CSV"),
        "not Parquet": (b"PAR1 not really", "", "is not a readable Parquet file"),
        "mixed offsets": (g.assign(time=g["time"].where(g.index != 3, "2012-04-15 00:45")),
                          "", "some timestamps carry a UTC offset and some do not"),
        "local time without a zone": (g.assign(time=g["time"].str[:16]), "",
                                      "carry no UTC offset; set time_zone"),
        "not a time": (g.assign(time=g["time"].where(g.index != 2, "15.04.2012 00:30")), "",
                       "row 3 holds '15.04.2012 00:30', not an ISO 8601"),
    }
    # local clock time in Berlin: the October hour that appears once cannot be placed
    t = pd.date_range("2012-10-27 00:00", "2012-10-29 00:00", freq="15min", tz="Europe/Berlin")
    local = pd.DataFrame({"time": t.tz_localize(None).strftime("%Y-%m-%d %H:%M"),
                          "P": 1.0}).drop_duplicates("time", keep="first")
    cases["ambiguous local time"] = (local, "time_zone = \"Europe/Berlin\"\n",
                                     "cannot be placed")
    spring = pd.DataFrame({"time": ["2012-03-25 01:45", "2012-03-25 02:00",
                                    "2012-03-25 02:15"], "P": 1.0})
    cases["local time that does not exist"] = (spring, "time_zone = \"Europe/Berlin\"\n",
                                               "cannot be placed")
    return cases


BAD = _bad_cases()


@pytest.mark.parametrize("case", list(BAD))
def test_an_unfit_file_is_refused_in_one_line_before_any_folder(tmp_path, case):
    frame, extra, message = BAD[case]
    name = "load.parquet" if case == "not Parquet" else "load.csv"
    path = _write(tmp_path, name, frame)
    assert_refused_before_any_folder(droopmpc, tmp_path, _toml(path, extra), message)


@pytest.mark.parametrize("extra, message", [
    ("unit = \"kWh\"\n", "unit = 'kWh' is not a unit of power: allowed pu, W, kW, MW"),
    ("quantity = \"irradiance\"\n", "quantity = 'irradiance' must be one of power"),
    ("colour = 3\n", "unknown key(s) in [data.load]: colour"),
    ("time_zone = \"Mars/Olympus\"\n", "time_zone = 'Mars/Olympus' must be an IANA"),
    ("max_gap_minutes = -1\n", "max_gap_minutes = -1 must be a number in [0, 10080]"),
    ("stamp = \"middle\"\n", "stamp = 'middle' must be one of instant, start, end"),
])
def test_a_bad_key_of_a_source_is_refused_naming_it(tmp_path, extra, message):
    path = _write(tmp_path, "load.csv", _good())
    assert_refused_before_any_folder(droopmpc, tmp_path, _toml(path, extra), message)


def test_a_gap_within_max_gap_is_filled_linearly_and_counted(tmp_path):
    g = _good()
    path = _write(tmp_path, "load.csv", g.drop(index=range(100, 103)))
    src = Source(str(path), "P", max_gap_minutes=45.0)
    s = read(src, "[data.load]", 10.0)
    assert s.filled == 3 and len(s.values) == len(g)
    np.testing.assert_allclose(s.values[100:103], np.interp([1, 2, 3], [0, 4], [
        g["P"][99], g["P"][103]]))
    data = MicrogridData(load_source=src)
    assert data.summary()["[data.load]"]["filled"] == 3


def test_units_and_base_power_convert_to_pu(tmp_path):
    g = _good()
    kw = _write(tmp_path, "kw.csv", g.assign(P=g["P"] * 10.0))
    mw = _write(tmp_path, "mw.csv", g.assign(P=g["P"] / 100.0))
    for path, unit, base in ((kw, "kW", 10.0), (mw, "MW", 10.0), (kw, "kW", 20.0)):
        s = read(Source(str(path), "P", unit=unit), "[data.load]", base)
        np.testing.assert_allclose(s.values, g["P"] * 10.0 / base, rtol=1e-12)


def test_a_value_that_is_a_mean_over_its_step_is_placed_mid_step(tmp_path):
    path = _write(tmp_path, "load.csv", _good())
    a = read(Source(str(path), "P", stamp="end"), "[data.load]", 10.0)
    b = read(Source(str(path), "P", stamp="start"), "[data.load]", 10.0)
    assert (b.times - a.times == pd.Timedelta("15min")).all()
    assert a.times[0] == START - pd.Timedelta(days=30) - pd.Timedelta("7.5min")


def test_the_shipped_factors_beside_a_users_series_are_refused():
    with pytest.raises(ConfigError, match=r"p_PV_peak scales the shipped data"):
        ExperimentConfig.from_dict({"data": {"p_PV_peak": 3.0, "pv": {
            "file": "x.csv", "value_column": "P"}}})
    with pytest.raises(ConfigError, match=r"utc_offset = 'Europe/Berlin' must be a fixed "):
        ExperimentConfig.from_dict({"data": {"utc_offset": "Europe/Berlin"}})
    with pytest.raises(ConfigError, match=r"\[data.pv_system\] describes the PV plant"):
        ExperimentConfig.from_dict({"data": {"pv_system": {"latitude": 1.0,
                                                           "longitude": 2.0}}})


def test_a_relative_file_is_found_beside_the_config_and_stored_absolute(tmp_path):
    (tmp_path / "site").mkdir()
    _write(tmp_path / "site", "load.csv", _good())
    cfg_file = tmp_path / "site" / "c.toml"
    cfg_file.write_text(_toml("load.csv"))
    cfg = ExperimentConfig.from_toml(cfg_file)
    assert cfg.data.load.file == str((tmp_path / "site" / "load.csv").resolve())
    assert ExperimentConfig.from_stored(cfg.to_toml()) == cfg


def test_the_forecasts_learn_from_the_users_series_at_its_own_step(tmp_path):
    """dT = 1 h: the season is 24 intervals; a one-hour file serves it, and a
    history shorter than train_days is refused with the span needed."""
    g = _good(step="1h")
    path = _write(tmp_path, "load.csv", g)
    p = MicrogridParameters(dT=1.0, J=6)
    data = MicrogridData(load_source=Source(str(path), "P"))
    fc = Forecaster(data, p, hours=24)
    assert fc.load_model.season == 24
    real = fc.realised(0)["w_L"]
    # the mean of the interpolant over an hour between two samples: their average
    y = 1.0 + 0.3 * np.sin(2 * np.pi * np.arange(7) / 24)
    np.testing.assert_allclose(real, (y[:-1] + y[1:]) / 2, rtol=1e-12)
    short = MicrogridData(load_source=Source(str(_write(tmp_path, "s.csv", _good(10))), "P"))
    with pytest.raises(DataError, match=r"the run needs.*2012-04-17 00:00 .. 2012-05-16 "
                                        r"06:00, outside \[data.load\], which covers "
                                        r"2012-05-05 00:00"):
        Forecaster(short, p, hours=24)


# -- PV power from weather ----------------------------------------------------------------

SITE = PVSystem(latitude=36.1, longitude=-79.95, altitude=273.0, tilt=0.0, azimuth=180.0,
                dc_kW=40.0, ac_kW=36.0, losses_percent=0.0)


def _pvwatts_inverter(pdc: np.ndarray, pac0: float, eta: float) -> np.ndarray:
    """The PVWatts inverter (Dobos 2014, eq. 11-12), written out independently."""
    pdc0 = pac0 / eta
    z = np.where(pdc > 0, pdc / pdc0, 1.0)
    e = eta / 0.9637 * (-0.0162 * z - 0.0059 / z + 0.9858)
    return np.where(pdc > 0, np.minimum(e * pdc, pac0), 0.0)


def test_a_horizontal_array_at_25_degrees_is_the_linear_law_through_the_inverter():
    """Tilt 0: the plane of array is the horizontal, so POA = GHI whatever the Erbs
    split; without temperature the cell is at 25 deg C: P_dc = dc_kW GHI / 1000."""
    from sitedata import pvmodel

    t = pd.date_range("2013-06-01", periods=48, freq="30min", tz="-05:00")
    ghi = np.clip(900 * np.sin(np.pi * (np.arange(48) - 12) / 26), 0, None)
    pac = pvmodel.ac_power(t, ghi, SITE, base_kW=10.0)
    pdc = 40.0 * ghi / 1000.0
    np.testing.assert_allclose(pac * 10.0, _pvwatts_inverter(pdc, 36.0, 0.96), rtol=1e-9,
                               atol=1e-9)


def test_a_hot_cell_makes_less_power_and_the_wind_cools_it():
    from sitedata import pvmodel

    t = pd.date_range("2013-06-01 12:00", periods=3, freq="1h", tz="-05:00")
    ghi = np.full(3, 800.0)
    tilted = PVSystem(latitude=36.1, longitude=-79.95, tilt=25.0)
    cold = pvmodel.ac_power(t, ghi, tilted, 10.0, temp_air=np.full(3, 0.0))
    hot = pvmodel.ac_power(t, ghi, tilted, 10.0, temp_air=np.full(3, 35.0))
    windy = pvmodel.ac_power(t, ghi, tilted, 10.0, temp_air=np.full(3, 35.0),
                             wind=np.full(3, 8.0))
    assert (hot < cold).all() and (windy > hot).all()


def test_the_example_site_runs_its_weather_through_pvwatts_and_knows_the_night():
    cfg = ExperimentConfig.from_toml("examples/greensboro.toml")
    from cosim.config import open_data

    data = open_data(cfg.data)
    assert data.clock == "-05:00"
    m = data.interval_means(0, 48, 0.5)
    night = m["clear"] == 0
    assert night.sum() >= 12 and (m["w_PV"][night] < 1e-9).all()
    assert 0 < m["w_PV"].max() <= 3.6 + 1e-9  # the 36 kW inverter, 10 kW base
    fc = Forecaster(data, cfg.microgrid, hours=24)
    # no PV forecast at night: the first intervals of the run are before sunrise
    assert fc.bounds(0)["w_PV_high"][0] == 0.0


# -- droopmpc data ---------------------------------------------------------------------------


def test_droopmpc_data_reports_the_series_and_draws_a_week(tmp_path):
    fig = tmp_path / "week.png"
    res = droopmpc("data", "--config", "examples/greensboro.toml", "--figure", str(fig))
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "step 60 min; time zone -05:00; 0 samples filled" in out
    assert "time zone Europe/Berlin" in out and "peak 2.700 pu" in out
    assert "load above FC + battery capacity (3 pu): 0.00% of hours" in out
    assert fig.stat().st_size > 10_000
    before = fig.read_bytes()
    line = one_error_line(droopmpc("data", "--config", "examples/greensboro.toml",
                                   "--figure", str(fig)))
    assert "exists; it is never overwritten" in line and fig.read_bytes() == before


def test_droopmpc_data_computes_energy_and_the_share_above_capacity(tmp_path):
    """A load of 2 pu with 4 pu for one hour a day: mean (23 * 2 + 4) / 24, peak 4,
    and 1 hour in 24 above the paper's 3 pu of FC and battery."""
    t = pd.date_range(START - pd.Timedelta(days=30), START + pd.Timedelta(days=3),
                      freq="15min", inclusive="left")
    p = np.where(t.hour == 12, 4.0, 2.0)
    # linear between samples: the step 2 -> 4 -> 2 is a ramp of one sample each side
    path = _write(tmp_path, "load.csv", pd.DataFrame({"time": [x.isoformat() for x in t],
                                                      "P": p}))
    cfg = tmp_path / "c.toml"
    cfg.write_text(_toml(path))
    res = droopmpc("data", "--config", str(cfg), "--figure", str(tmp_path / "w.png"))
    assert res.returncode == 0, res.stderr
    line = next(ln for ln in res.stdout.splitlines() if "annual energy" in ln and
                "peak 4.000" in ln)
    mean = float(line.split("mean ")[1].split(" pu")[0])
    # the interpolant: 3 samples at 4 per day, ramps of 15 min on either side
    assert math.isclose(mean, (2 * 24 + 2 * 0.75 + 2 * 0.25 * 0.5 * 2) / 24, abs_tol=2e-3)
    share = float(res.stdout.split("capacity (3 pu): ")[1].split("%")[0]) / 100
    assert math.isclose(share, 1 / 24, abs_tol=0.002)


# -- a run on a user's files ----------------------------------------------------------------


@pytest.mark.slow
def test_a_run_on_the_shipped_data_as_files_is_the_same_run(shipped_as_files, tmp_path):
    """Bit for bit: the steps and the plant's samples; the data's digests and what was
    read are in the run's provenance, and a resume after the file changed is refused."""
    import shutil

    for f in ("ghi.csv", "load.csv"):
        shutil.copy(shipped_as_files / f, tmp_path / f)
    files = _files(tmp_path)
    pv, load = vars(files["pv_source"]), vars(files["load_source"])
    cfgs = {"ref": ExperimentConfig.from_dict({"run": {"hours": 1.0}}),
            "files": ExperimentConfig.from_dict({"run": {"hours": 1.0},
                                                 "data": {"pv": pv, "load": load}})}
    for name, cfg in cfgs.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(cfg.to_toml())
        res = droopmpc("run", "--configuration", "adaptive", "--out", str(tmp_path / name),
                       "--config", str(path), "--quiet")
        assert res.returncode == 0, res.stderr
    # every column as written (text, so bit for bit) but the solver's wall-clock time
    a, b = (pd.read_csv(tmp_path / n / "steps.csv", dtype=str).drop(columns="solve_time")
            for n in ("ref", "files"))
    pd.testing.assert_frame_equal(a, b)
    a, b = (pd.read_csv(tmp_path / n / "plant.csv.gz", dtype=str) for n in ("ref", "files"))
    pd.testing.assert_frame_equal(a, b)
    prov = json.loads((tmp_path / "files" / "provenance.json").read_text())
    assert prov["data"]["[data.pv]"]["step_s"] == 1800.0
    assert prov["data"]["[data.load]"]["filled"] == 0
    assert len(prov["data"]["[data.pv]"]["sha256"]) == 64
    # the file changes under the run: resuming it would mix two data sets
    with open(tmp_path / "load.csv", "a") as fh:
        fh.write("\n")
    line = one_error_line(droopmpc("run", "--out", str(tmp_path / "files"), "--resume",
                                   "--hours", "2"))
    assert "[data.load] file" in line and "changed since the run started" in line


def test_a_campaign_whose_last_window_the_file_does_not_cover_is_refused(tmp_path):
    path = _write(tmp_path, "load.csv", _good(n_days_after=10))
    cfg = tmp_path / "c.toml"
    cfg.write_text(_toml(path).replace("[run]\nhours = 1.0\n", "") + "[campaign]\n"
                   "start = \"2012-05-15 00:00\"\nwindows = 3\nwindow_hours = 24.0\n"
                   "stride_hours = 168.0\n")
    out = tmp_path / "out"
    line = one_error_line(droopmpc("campaign", "--out", str(out), "--config", str(cfg)))
    # the last window, its training days before it and its horizon after it
    assert "2012-05-01 00:00 .. 2012-05-30 03:00, outside [data.load]" in line
    assert not out.exists()


@pytest.mark.slow
def test_a_run_on_hourly_files_stays_within_the_stated_tolerance(shipped_as_files, tmp_path):
    """12 h from 2012-05-15 00:00, adaptive, on 1-h samples of the shipped series:
    PV available within 1 %, PV energy within 2 %, FC energy within 5 % of the run on
    the shipped extracts (measured: +0.11 %, +0.36 %, +1.9 %; docs/data.md)."""
    files = _files(shipped_as_files, "ghi_1h.csv", "load_1h.csv")
    pv, load = vars(files["pv_source"]), vars(files["load_source"])
    metrics = {}
    for name, data in (("ref", {}), ("files", {"data": {"pv": pv, "load": load}})):
        cfg = ExperimentConfig.from_dict({"run": {"hours": 12.0}, **data})
        path = tmp_path / f"{name}.toml"
        path.write_text(cfg.to_toml())
        res = droopmpc("run", "--configuration", "adaptive", "--out", str(tmp_path / name),
                       "--config", str(path), "--quiet")
        assert res.returncode == 0, res.stderr
        metrics[name] = json.loads((tmp_path / name / "metrics.json").read_text())
    for key, tol in (("pv_available_puh", 0.01), ("pv_energy_puh", 0.02),
                     ("fc_energy_puh", 0.05)):
        a, b = metrics["ref"][key], metrics["files"][key]
        assert abs(b / a - 1) < tol, (key, a, b)
        assert a != b  # a coarser series is not the same one


def test_results_inside_a_checkout_do_not_mark_its_code_changed(tmp_path):
    """A run's provenance says git_dirty only for code: a changed tracked file or an
    untracked file that could be imported or built, not a results folder written
    inside the checkout (droopmpc campaign --out controllers) nor ignored files."""
    import subprocess

    from cosim.engine.policy import code_changed

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text("x = 1\n")
    (tmp_path / ".gitignore").write_text("/build/\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c")
    assert not code_changed(tmp_path / "pkg")
    for name in ("out/runs/a/steps.csv", "out/config.toml", "out/fig3.png",
                 "build/x.py"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("1\n")
    assert not code_changed(tmp_path / "pkg")
    (tmp_path / "pkg" / "new.py").write_text("y = 2\n")
    assert code_changed(tmp_path / "pkg")
    (tmp_path / "pkg" / "new.py").unlink()
    (tmp_path / "pkg" / "m.py").write_text("x = 2\n")
    assert code_changed(tmp_path / "pkg")
