"""The zoom: a saved run's updates replayed through the phasor and the detailed plant.
Its replay of the phasor plant is the run itself; a plant compared with itself differs
by nothing; the detailed plant's droop follows the phasor plant's where the inner
loops are fast; bad options are refused in one line before anything is written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cli_inprocess import droopmpc, one_error_line

from cosim.config import ExperimentConfig
from cosim.engine.folders import RunFolder
from cosim.errors import RunFolderError
from cosim.studies.closed_loop import run
from cosim.studies.zoom import (
    FINE,
    ZoomSettings,
    fine_times,
    parse_intervals,
    windows,
    zoom,
    zoom_run,
)
from plant import FMUFactory

HOURS = 2.5  # five intervals: the start and four updates
FOUR_UNITS = Path(__file__).parent.parent / "examples" / "four_units.toml"


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A short closed-loop run with adaptive gains (5-s ramps, the default)."""
    out = tmp_path_factory.mktemp("zoom") / "run"
    run(ExperimentConfig().with_hours(HOURS), "adaptive", out)
    return out


@pytest.fixture(scope="module")
def zoomed(saved, detailed_fmu, fmu_path):
    plants = {"phasor": FMUFactory(fmu_path), "detailed": FMUFactory(detailed_fmu)}
    return zoom_run(RunFolder(saved), ZoomSettings(), workers=1, plants=plants)


def test_the_replay_points_hold_the_runs_and_refine_them():
    run_times = 3600.0 + np.r_[0.0, np.arange(1, 201) * 0.1, 30.0, 40.0]
    t, owner = fine_times(run_times)
    assert set(np.round(run_times, 9)) <= set(np.round(t, 9))
    assert np.all(np.diff(t) > 0)
    # every point holds the inputs of the run step it lies in
    for i, (a, b) in enumerate(zip(run_times[:-1], run_times[1:], strict=True)):
        inside = (t > a + 1e-12) & (t <= b + 1e-9)
        assert np.all(owner[inside] == i)
    steps = np.diff(t)
    assert steps[t[1:] - 3600.0 <= FINE[0][0]].max() <= FINE[0][1] + 1e-12
    assert steps.max() <= run_times[-1] - run_times[-2] + 1e-9


def test_the_phasor_replay_is_the_saved_run(zoomed):
    """From the consistent start, the phasor plant replays each update as the run
    had it: the start is the state the run was in."""
    t = zoomed.table
    assert list(t["k"]) == list(range(1, int(HOURS * 2)))
    assert not t["fc_switch"].any() and not t["limited_start"].any()
    assert t["replay_dp"].max() < 1e-5
    assert t["replay_dmu"].max() < 1e-5


def test_a_plant_compared_with_itself_differs_by_nothing(saved, fmu_path):
    z = zoom_run(RunFolder(saved), ZoomSettings(intervals=(1, 3)), workers=1,
                 plants={"phasor": FMUFactory(fmu_path), "detailed": FMUFactory(fmu_path)})
    t = z.table
    for m in ("mu_peak", "unit_mu_peak", "spread", "settling", "excess"):
        np.testing.assert_array_equal(t[f"{m}_phasor"], t[f"{m}_detailed"])
    assert (t["dp_max"] == 0).all() and (t["dmu_max"] == 0).all()


@pytest.mark.slow
def test_the_zoom_replays_through_any_plant_of_the_protocol(saved, fmu_path):
    """The zoom speaks only to the Plant protocol: the Python reference plant in
    the detailed plant's place replays an update as the FMU does, to the FMU's
    integration error."""
    from microgrid import paper
    from plant.reference_plant import ReferenceFactory

    cfg = ExperimentConfig.from_run_folder(saved)
    z = zoom_run(RunFolder(saved), ZoomSettings(intervals=(1,)), workers=1,
                 plants={"phasor": FMUFactory(fmu_path),
                         "detailed": ReferenceFactory(paper(), cfg.plant)})
    t = z.table
    assert (t["error_detailed"] == "").all()
    assert t["dp_max"].max() < 1e-5 and t["dmu_max"].max() < 1e-5
    np.testing.assert_allclose(t["unit_mu_peak_detailed"], t["unit_mu_peak_phasor"],
                               atol=1e-5)


def test_the_detailed_droop_follows_the_phasor_droop(zoomed):
    """The inner loops settle in milliseconds, the droop in seconds: after a ramped
    update the units' droop frequencies of both plants agree, and so do their
    settling times; the powers differ by the lines' losses."""
    t = zoomed.table
    assert (t["error_detailed"] == "").all()
    peak_p, peak_d = t["unit_mu_peak_phasor"], t["unit_mu_peak_detailed"]
    assert np.all(np.abs(peak_d - peak_p) <= 0.01 + 0.05 * peak_p)
    assert np.all(np.abs(t["settling_detailed"] - t["settling_phasor"]) <= 1.0)
    assert t["dp_end"].max() < 0.03  # the losses: ~1.7 % of a unit's power at 1 pu


def test_zoom_writes_a_new_folder_and_never_overwrites(saved, tmp_path, fmu_path):
    out = tmp_path / "z"
    text = zoom(saved, out, ZoomSettings(intervals=(2,), window=10.0), workers=1)
    assert "the first 10 s after each update" in text.lower()
    assert {p.name for p in out.iterdir()} == {
        "zoom.md", "zoom.json", "zoom_adaptive.csv", "zoom_adaptive.png", "zoom_adaptive.pdf",
        "zoom_adaptive_clean.png", "zoom_adaptive_clean.pdf"}
    before = (out / "zoom.md").read_text()
    line = one_error_line(droopmpc("zoom", str(saved), "--out", str(out), "--workers", "1"))
    assert "never overwrites results" in line
    assert (out / "zoom.md").read_text() == before


@pytest.mark.parametrize("args, message", [
    (("--intervals", "0"), "--intervals: 0 is not an update of the run; its updates are 1..4"),
    (("--intervals", "2,9"), "--intervals: 9 is not an update of the run"),
    (("--intervals", "3-1"), "the range '3-1' is empty"),
    (("--intervals", "a"), "'a' is not an interval number or a range a-b"),
    (("--window", "0"), "--window = 0.0 must lie in (0, 1800] s"),
    (("--window", "1801"), "--window = 1801.0 must lie in (0, 1800] s"),
    (("--T-ramp", "-1"), "--T-ramp = -1.0 must lie in [0, 1800] s"),
    (("--workers", "0"), "--workers = 0 must be an integer in [1, 1024]"),
])
def test_bad_options_are_refused_in_one_line_before_a_folder_exists(saved, tmp_path, args,
                                                                     message):
    out = tmp_path / "z"
    line = one_error_line(droopmpc("zoom", str(saved), "--out", str(out), *args))
    assert message in line, line
    assert not out.exists()


def test_a_folder_that_is_not_a_run_is_refused(tmp_path):
    line = one_error_line(droopmpc("zoom", str(tmp_path), "--out", str(tmp_path / "z")))
    assert "is not a run or study folder" in line
    assert not (tmp_path / "z").exists()


def test_an_update_with_a_unit_held_at_a_limit_is_flagged(saved):
    f = RunFolder(saved)
    steps = f.read_steps()
    plant = f.read_plant(len(steps))
    cfg = ExperimentConfig.from_run_folder(saved)
    L = 1800.0
    last = plant.index[plant["t"] == L * 2][0]  # the last sample before update 2
    plant.loc[last, "lim_soc_B"] = 1
    ws = windows(steps, plant, cfg.topology, (1, 2, 3), 60.0)
    assert [w.limited for w in ws] == [False, True, False]


def test_the_options_parse_and_check():
    assert parse_intervals("1,5-8,20") == (1, 5, 6, 7, 8, 20)
    cfg = ExperimentConfig()
    assert ZoomSettings(intervals=(3, 1, 3)).check(cfg, 5) == (1, 3)
    assert ZoomSettings().check(cfg, 5) == (1, 2, 3, 4)
    with pytest.raises(RunFolderError, match="an update needs at least 2"):
        ZoomSettings().check(cfg, 1)


@pytest.mark.slow
def test_a_four_unit_run_is_zoomed_like_the_papers(tmp_path):
    """Both plants are generated from the run's topology: two FCs and two batteries
    replay from the run's state, and their droop frequencies agree."""
    cfg = ExperimentConfig.from_toml(FOUR_UNITS).with_hours(1.5)
    run(cfg, "adaptive", tmp_path / "run")
    t = zoom_run(RunFolder(tmp_path / "run"), ZoomSettings(), workers=1).table
    assert list(t["k"]) == [1, 2] and (t["error_detailed"] == "").all()
    assert t["replay_dp"].max() < 1e-5 and t["replay_dmu"].max() < 1e-5
    peak_p, peak_d = t["unit_mu_peak_phasor"], t["unit_mu_peak_detailed"]
    assert np.all(np.abs(peak_d - peak_p) <= 0.01 + 0.05 * peak_p)


@pytest.mark.slow
def test_ctrl_c_of_a_zoom_on_workers_is_one_line_without_resume_advice(saved, tmp_path):
    """A terminal's Ctrl-C reaches the zoom and its Dask workers: one line, no worker
    tracebacks, and no advice to use --resume, which zoom does not have."""
    import contextlib
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "z"
    # 600-s windows: the replays take long enough to be interrupted at work
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "zoom", str(saved), "--out",
                             str(out), "--workers", "2", "--window", "600"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)

    def ignores_sigint(pid: int) -> bool:
        ign = next(ln for ln in Path(f"/proc/{pid}/status").read_text().splitlines()
                   if ln.startswith("SigIgn"))
        return bool(int(ign.split()[1], 16) & (1 << (signal.SIGINT - 1)))

    def workers() -> list[int]:
        found = []
        for d in Path("/proc").iterdir():
            with contextlib.suppress(OSError):
                if d.name.isdigit() and os.getsid(int(d.name)) == proc.pid and \
                        b"multiprocessing" in (d / "cmdline").read_bytes():
                    found.append(int(d.name))
        return found

    # at work: its workers running, and itself taking SIGINT again (it ignores the
    # signal while it starts its workers)
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None and not (
            len(workers()) >= 2 and not ignores_sigint(proc.pid)):
        time.sleep(0.02)
    time.sleep(2.0)  # the replays under way
    assert proc.poll() is None, "the zoom ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines == ["droopmpc: interrupted"], err
