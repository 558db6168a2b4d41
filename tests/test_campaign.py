"""Campaigns: real Dask schedulers and workers, a worker killed mid-task, failures
recorded without stopping the others, idempotent re-runs, and the summary's
statistics against closed forms."""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_inprocess import droopmpc, one_error_line

from cosim.analyses.windows import Outcome, Task, bootstrap_ci, summary_markdown
from cosim.config import ExperimentConfig
from cosim.studies.campaign import campaign, tasks

CLI = [sys.executable, "-m", "cosim.cli"]


def cli(*args, timeout=600):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


def write_config(path: Path, hours: float = 3.0, windows: int = 2,
                 configurations=("adaptive", "fixed"), extra: str = "") -> Path:
    confs = ", ".join(f'"{c}"' for c in configurations)
    path.write_text(f'[campaign]\nstart = "2012-05-16 06:00"\nwindows = {windows}\n'
                    f"window_hours = {hours}\nstride_hours = 30.0\n"
                    f"configurations = [{confs}]\n{extra}")
    return path


def tables(folder: Path) -> tuple[pd.DataFrame, bytes]:
    return (pd.read_csv(folder / "steps.csv").drop(columns=["solve_time"]),
            (folder / "plant.csv.gz").read_bytes())


def assert_same_run(a: Path, b: Path) -> None:
    sa, pa = tables(a)
    sb, pb = tables(b)
    pd.testing.assert_frame_equal(sa, sb, check_exact=True)
    assert pa == pb, f"{a} and {b}: plant tables differ"


@contextlib.contextmanager
def dask_cluster(tmp: Path, workers: int = 2):
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, each in its own
    process group (so a test can kill a worker with everything it started)."""
    sched_file = tmp / "scheduler.json"
    procs = []

    def spawn(*args):
        p = subprocess.Popen(["dask", *args], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
        procs.append(p)
        return p

    try:
        scheduler = spawn("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--scheduler-file", str(sched_file))
        # the scheduler creates its file before it writes it: on a busy machine a read
        # can see it empty, so wait for a complete one
        deadline, address = time.time() + 60, None
        while address is None and time.time() < deadline:
            with contextlib.suppress(OSError, ValueError, KeyError):
                address = json.loads(sched_file.read_text())["address"]
            if address is None:
                time.sleep(0.1)
        assert address is not None, f"the Dask scheduler wrote no {sched_file} in 60 s"
        ws = [spawn("worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                    "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1")
              for _ in range(workers)]
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(workers, timeout=60)
        yield address, ws, scheduler
    finally:
        for p in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.mark.slow
def test_a_campaign_on_a_real_scheduler_is_the_runs_it_names_and_idempotent(tmp_path):
    """2 windows x 2 configurations through --scheduler; a task equals `droopmpc run`
    at the window start; --resume recomputes nothing and rewrites no byte."""
    cfg_file = write_config(tmp_path / "c.toml")
    out = tmp_path / "camp"
    with dask_cluster(tmp_path) as (address, _, _):
        res = cli("campaign", "--out", str(out), "--config", str(cfg_file),
                  "--scheduler", address, "--quiet")
        assert res.returncode == 0, res.stderr
        win = pd.read_csv(out / "windows.csv")
        assert list(win["configuration"]) == ["adaptive", "adaptive", "fixed", "fixed"]
        assert list(win["window_start"]) == ["2012-05-16 06:00", "2012-05-17 12:00"] * 2
        assert (win["status"] == "complete").all()
        # every key of a task's metrics.json is a column, with its value
        m = json.loads((out / win["folder"][1] / "metrics.json").read_text())
        assert win["pv_energy_puh"][1] == m["pv_energy_puh"]
        assert win["limit_violation_detail.p_F.count"][1] == m["limit_violation_detail"][
            "p_F"]["count"]
        assert win["paths.optimal"][1] == m["paths"]["optimal"]
        for name in ("summary.md", "campaign.png"):
            assert (out / name).stat().st_size > 0
        before = {p: p.stat().st_mtime_ns for p in out.rglob("*.csv*")}
        res = cli("campaign", "--out", str(out), "--resume", "--scheduler", address,
                  "--quiet")
        assert res.returncode == 0, res.stderr
        assert {p: p.stat().st_mtime_ns for p in out.rglob("*.csv*")} == before
    # the second window's adaptive task is the run droopmpc run makes at that start
    run_cfg = tmp_path / "run.toml"
    run_cfg.write_text('[data]\nstart = "2012-05-17 12:00"\n')
    res = cli("run", "--configuration", "adaptive", "--hours", "3", "--config", str(run_cfg),
              "--out", str(tmp_path / "single"), "--quiet")
    assert res.returncode == 0, res.stderr
    assert_same_run(tmp_path / "single", out / "runs/adaptive/20120517T1200")
    # and plot and validate read the task folders like any run; a task's figure is
    # drawn when asked
    task = out / "runs/adaptive/20120517T1200"
    assert cli("validate", str(task)).returncode == 0
    assert cli("plot", str(out)).returncode == 0
    assert not (task / "fig3.png").exists()
    assert cli("plot", str(task)).returncode == 0
    assert (task / "fig3.png").stat().st_size > 10000


@pytest.mark.slow
def test_a_worker_killed_mid_task_costs_nothing_but_time(tmp_path):
    """kill -9 of the worker process that runs a task past its second checkpoint:
    the scheduler gives the task to a worker again, which resumes the run folder
    from its checkpoint, and every task equals the same run made without a kill."""
    from distributed import Client

    # a day per window: long enough to be caught mid-run, and every task is run
    # again below as the reference
    cfg_file = write_config(tmp_path / "c.toml", hours=24.0)
    out = tmp_path / "camp"
    with dask_cluster(tmp_path) as (address, _, _), Client(address, timeout="30s") as client:
        pids = client.run(os.getpid)  # worker address -> its process
        proc = subprocess.Popen([*CLI, "campaign", "--out", str(out), "--config",
                                 str(cfg_file), "--scheduler", address, "--quiet"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline, victim = time.time() + 300, None
        while time.time() < deadline and victim is None:
            for f in out.glob("runs/*/*/run.json"):
                with contextlib.suppress(OSError, json.JSONDecodeError):
                    st = json.loads(f.read_text())
                    if st.get("status") == "running" and 2 <= st.get("steps_done", 0) <= 40:
                        name = f"droopmpc-{f.parent.parent.name}-{f.parent.name}-"
                        for addr, keys in client.processing().items():
                            if any(str(k).startswith(name) for k in keys):
                                victim = (f.parent, addr)
            time.sleep(0.02)
        assert victim is not None, "no task was seen running on a worker"
        folder, addr = victim
        os.kill(pids[addr], signal.SIGKILL)
        _, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err
    win = pd.read_csv(out / "windows.csv")
    assert (win["status"] == "complete").all() and len(win) == 4
    resumed = json.loads((folder / "run.json").read_text()).get("resumed_at")
    assert resumed and resumed[0] >= 2, resumed  # continued from a checkpoint
    cfg = ExperimentConfig.from_toml(cfg_file)
    from cosim.studies.campaign import task_config
    from cosim.studies.closed_loop import run

    for t in tasks(cfg):
        ref = tmp_path / "ref" / t.folder
        run(task_config(cfg, t.start), t.configuration, ref)
        assert_same_run(ref, out / t.folder)


@pytest.mark.slow
def test_ctrl_c_stops_the_campaign_and_its_workers_and_resume_finishes_it(tmp_path):
    """SIGINT while tasks run on the local cluster: exit 130, the campaign marked
    interrupted, no worker left writing (the folders' locks are free at once);
    --resume continues the runs from their checkpoints and completes."""
    # 96 steps per window: stopped after its second, long before its end, and
    # resumed to the end below
    cfg_file = write_config(tmp_path / "c.toml", hours=48.0, windows=1)
    out = tmp_path / "camp"
    proc = subprocess.Popen([*CLI, "campaign", "--out", str(out), "--config", str(cfg_file),
                             "--workers", "2", "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline, busy = time.time() + 300, None
    while time.time() < deadline and busy is None:
        for f in out.glob("runs/*/*/run.json"):
            with contextlib.suppress(OSError, json.JSONDecodeError):
                st = json.loads(f.read_text())
                if st.get("status") == "running" and st.get("steps_done", 0) >= 2:
                    busy = f.parent
        time.sleep(0.02)
    assert busy is not None, "no task was seen running"
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted by signal 2; continue with --resume" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert json.loads((out / "campaign.json").read_text())["status"] == "interrupted"
    st = json.loads((busy / "run.json").read_text())
    assert st["status"] == "running" and st["steps_done"] < 96  # stopped mid-run
    time.sleep(1.0)
    assert json.loads((busy / "run.json").read_text())["steps_done"] == st["steps_done"]
    with open(busy / ".lock", "a+") as fh:  # nobody holds it any more
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fh, fcntl.LOCK_UN)
    k_done = json.loads((busy / "checkpoint" / "checkpoint.json").read_text())["k_done"]
    res = cli("campaign", "--out", str(out), "--resume", "--workers", "2", "--quiet")
    assert res.returncode == 0, res.stderr
    win = pd.read_csv(out / "windows.csv")
    assert (win["status"] == "complete").all() and len(win) == 2
    # resumed from the last durable step: the checkpoint, which the master writes
    # before it counts the step in run.json, so a worker stopped between the two
    # writes leaves run.json one step behind (seen once on a fresh clone: 116 / 115)
    assert json.loads((busy / "run.json").read_text())["resumed_at"] == [k_done]
    assert st["steps_done"] <= k_done <= st["steps_done"] + 1


@pytest.mark.slow
def test_a_failed_task_is_recorded_and_rerun_by_resume(tmp_path):
    """A task whose folder another process holds fails with that reason in
    windows.csv; the others complete; --resume runs only that one."""
    one = ExperimentConfig.from_toml(write_config(tmp_path / "a.toml", windows=1,
                                                  configurations=("fixed",)))
    two = ExperimentConfig.from_toml(write_config(tmp_path / "b.toml", windows=2,
                                                  configurations=("fixed",)))
    out = tmp_path / "camp"
    campaign(one, out, workers=1, quiet=True)
    done = out / "runs/fixed/20120516T0600/steps.csv"
    mtime = done.stat().st_mtime_ns
    blocked = out / "runs/fixed/20120517T1200"
    blocked.mkdir(parents=True)
    with open(blocked / ".lock", "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fh.write("4242")
        fh.flush()
        first = campaign(two, out, workers=1, quiet=True, resume=True)
    status = {o.task.stamp: o.result["status"] for o in first}
    assert status == {"20120516T0600": "complete", "20120517T1200": "failed"}
    win = pd.read_csv(out / "windows.csv", keep_default_na=False)
    assert "is in use by PID 4242" in win.loc[1, "error"] and win.loc[1, "status"] == "failed"
    assert win.loc[1, "pv_energy_puh"] == ""
    st = json.loads((out / "campaign.json").read_text())
    assert st["status"] == "complete_with_failures" and st["failed"] == 1
    res = cli("campaign", "--out", str(out), "--resume", "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    win = pd.read_csv(out / "windows.csv")
    assert list(win["status"]) == ["complete", "complete"]
    assert done.stat().st_mtime_ns == mtime  # the complete task was never recomputed
    assert json.loads((out / "campaign.json").read_text())["status"] == "complete"


@pytest.mark.slow
def test_a_failed_task_makes_the_cli_exit_1_naming_it(tmp_path):
    cfg = write_config(tmp_path / "a.toml", windows=1, configurations=("fixed",))
    out = tmp_path / "camp"
    assert cli("campaign", "--out", str(out), "--config", str(cfg), "--workers", "1",
               "--quiet").returncode == 0
    cfg2 = write_config(tmp_path / "b.toml", windows=2, configurations=("fixed",))
    blocked = out / "runs/fixed/20120517T1200"
    blocked.mkdir(parents=True)
    with open(blocked / ".lock", "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        res = cli("campaign", "--out", str(out), "--config", str(cfg2), "--resume",
                  "--workers", "1", "--quiet")
    assert res.returncode == 1
    assert "1 of 2 tasks failed (first: runs/fixed/20120517T1200: " in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.slow
@pytest.mark.parametrize("extra, message", [
    ("[forecast]\nseed = 7\n", "[forecast] seed (campaign: 1, requested: 7)"),
    ("", None),
])
def test_a_resumed_campaign_may_add_windows_but_not_change_what_a_task_is(tmp_path, extra,
                                                                        message):
    out = tmp_path / "camp"
    cfg = ExperimentConfig.from_toml(write_config(tmp_path / "a.toml", windows=1,
                                                  configurations=("fixed",)))
    campaign(cfg, out, workers=1, quiet=True)
    before = (out / "windows.csv").read_bytes()
    bigger = write_config(tmp_path / "b.toml", windows=2, configurations=("fixed",),
                          extra=extra)
    res = cli("campaign", "--out", str(out), "--config", str(bigger), "--resume",
              "--workers", "1", "--quiet")
    if message:
        assert message in one_error_line(res)
        assert (out / "windows.csv").read_bytes() == before
        assert not (out / "runs/fixed/20120517T1200").exists()
    else:
        assert res.returncode == 0, res.stderr
        assert len(pd.read_csv(out / "windows.csv")) == 2


@pytest.mark.parametrize("toml, args, message", [
    ("[campaign]\nwindows = 0\n", (), "[campaign] windows = 0 is outside the allowed "
                                     "range [1, 10000]"),
    ('[campaign]\nconfigurations = ["adaptive", "robust"]\n', (),
     "[campaign] configurations has unknown 'robust'"),
    ('[campaign]\nconfigurations = "fixed"\n', (), "configurations must be a list of strings"),
    ("[campaign]\nwindow_hours = 0.75\n", (), "window_hours = 0.75 must be a whole number "
                                             "of MPC intervals"),
    ("[campaign]\nstride_hours = 0.001\n", (), "stride_hours = 0.001 must be a whole "
                                              "number of minutes"),
    ('[campaign]\nstart = "2031-01-01 00:00"\nwindows = 1\nwindow_hours = 1.0\n', (),
     "2031"),
    ("[campaign]\nwindwos = 3\n", (), "unknown key(s) in [campaign]: windwos"),
    ("", ("--workers", "0"), "--workers = 0 must be an integer in [1, 1024]"),
    ("", ("--scheduler", "localhost"), "--scheduler = 'localhost' must be an address"),
    ("", ("--scheduler", "tcp://127.0.0.1:1", "--workers", "2"),
     "--workers sizes the local cluster"),
    ("", ("--resume",), "holds no campaign to resume"),
])
def test_bad_campaign_input_is_one_line_before_anything_is_written(tmp_path, toml, args,
                                                                  message):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    out = tmp_path / "camp"
    res = droopmpc("campaign", "--out", str(out), "--config", str(cfg), *args, "--quiet")
    assert message in one_error_line(res)
    assert not out.exists()


@pytest.mark.slow
def test_an_unreachable_scheduler_is_one_line(tmp_path):
    cfg = write_config(tmp_path / "c.toml", windows=1, configurations=("fixed",))
    res = cli("campaign", "--out", str(tmp_path / "camp"), "--config", str(cfg),
              "--scheduler", "tcp://127.0.0.1:9", "--quiet")
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in one_error_line(res)


# -- the summary's statistics -----------------------------------------------------------
def test_the_bootstrap_interval_matches_the_normal_closed_form_and_is_seeded():
    """For the mean of n = 400 draws the percentile bootstrap interval is close to
    mean +- 1.96 s / sqrt(n); the same seed gives the same interval."""
    d = np.random.default_rng(3).normal(0.4, 2.0, 400)
    lo, hi = bootstrap_ci(d, seed=5)
    half = 1.96 * d.std(ddof=1) / math.sqrt(len(d))
    assert abs((hi - lo) / 2 - half) / half < 0.08
    assert abs((hi + lo) / 2 - d.mean()) < 0.1 * half
    assert bootstrap_ci(d, seed=5) == (lo, hi) and bootstrap_ci(d, seed=6) != (lo, hi)
    assert all(math.isnan(v) for v in bootstrap_ci(d[:1], seed=5))


def test_the_summary_totals_and_differences_are_those_of_the_windows():
    cfg = ExperimentConfig.from_dict({"campaign": {"windows": 3,
                                                   "configurations": ["adaptive", "fixed"]}})
    rng = np.random.default_rng(0)
    keys = ("pv_energy_puh", "fc_energy_puh", "pv_available_puh", "shed_energy_puh",
            "fc_starts", "fallback_steps", "limit_violations", "frequency_band_violation_s",
            "frequency_band_violation_transient_s", "fc_startup_s", "solve_time_mean_s",
            "tie_break_failed_steps", "frequency_extreme_rad_s", "soc_final")
    metrics = {(c, i): {k: float(rng.uniform(1, 10)) for k in keys}
               for c in ("adaptive", "fixed") for i in range(3)}
    for m in metrics.values():
        m["limit_violation_detail"] = {"p_F": {"count": 1, "max_excess": 0.01}}
    for i in range(3):  # the same window has the same available PV in every configuration
        metrics[("adaptive", i)]["pv_available_puh"] = metrics[("fixed", i)]["pv_available_puh"]
    outcomes = [Outcome(t, {"status": "complete", "metrics": metrics[(t.configuration, i % 3)]})
                for i, t in enumerate(tasks(cfg))]
    outcomes[2] = Outcome(outcomes[2].task, {"status": "failed", "metrics": None,
                                             "error": "x"})
    text = summary_markdown(outcomes, cfg)
    fixed_pv = sum(metrics[("fixed", i)]["pv_energy_puh"] for i in range(3))
    assert f"| PV energy (pu h) | {metrics[('adaptive', 0)]['pv_energy_puh'] + metrics[('adaptive', 1)]['pv_energy_puh']:.2f} | {fixed_pv:.2f} |" in text  # noqa: E501
    assert "5 of 6 tasks complete, 1 failed" in text
    d = [metrics[("adaptive", i)]["fc_energy_puh"] - metrics[("fixed", i)]["fc_energy_puh"]
         for i in (0, 1)]  # window 2 failed for adaptive: paired over the other two
    row = next(ln for ln in text.splitlines() if ln.startswith("| adaptive | 2 |"))
    assert f"{np.mean(d):+.3f} [" in row
    # the end state valued: what the batteries end below x_0 = 0.3 pu h counts as FC
    # energy, so a difference of end states moves the FC difference by as much
    soc = [metrics[("adaptive", i)]["soc_final"] - metrics[("fixed", i)]["soc_final"]
           for i in (0, 1)]
    cells = [c.strip() for c in row.split("|")[1:-1]]
    assert cells[4].startswith(f"{np.mean(soc):+.3f} [")
    assert cells[5].startswith(f"{np.mean(d) - np.mean(soc):+.3f} [")
    valued = sum(metrics[("fixed", i)]["fc_energy_puh"] + 0.3
                 - metrics[("fixed", i)]["soc_final"] for i in range(3))
    assert "| FC energy, end state valued (pu h) | " in text and f"| {valued:.2f} |" in text
    assert isinstance(Task("fixed", pd.Timestamp("2012-01-01")).folder, str)


def test_the_pairs_table_is_the_paired_difference_of_the_windows():
    """A − B per window of each metric, over the windows both completed; a constant
    difference has its interval at the constant, a pair missing a window drops it."""
    cfg = ExperimentConfig.from_dict({"campaign": {
        "windows": 4, "configurations": ["adaptive", "rule"]}})
    rng = np.random.default_rng(1)
    keys = ("pv_energy_puh", "fc_energy_puh", "shed_energy_puh", "limit_violations",
            "frequency_band_violation_s", "frequency_extreme_rad_s", "soc_final",
            "pv_available_puh")
    base = [{k: float(rng.uniform(1, 10)) for k in keys} for _ in range(4)]
    outcomes = []
    for t in tasks(cfg):
        i = cfg.campaign.window_starts().index(t.start)
        m = dict(base[i])
        if t.configuration == "adaptive":
            m.update(pv_energy_puh=m["pv_energy_puh"] + 2.0, soc_final=m["soc_final"] - 0.5,
                     limit_violations=m["limit_violations"] + 10 * i)
        outcomes.append(Outcome(t, {"status": "complete", "metrics": m}))
    outcomes[3] = Outcome(outcomes[3].task, {"status": "failed", "metrics": None, "error": "x"})
    from cosim.analyses.windows import pairs_markdown

    row = pairs_markdown(outcomes, cfg, [("adaptive", "rule")]).splitlines()[2]
    cells = [c.strip() for c in row.split("|")[1:-1]]
    assert cells[:2] == ["adaptive − rule", "3"]
    assert cells[2] == "+2.00 [+2.00, +2.00]"
    assert cells[3] == "+0.50 [+0.50, +0.50]"  # 0.5 pu h less stored is 0.5 more FC
    assert cells[5].startswith("+10 [")  # 0, 10, 20 over the three complete windows


@pytest.mark.slow
def test_a_full_disk_a_lost_metrics_file_and_a_cut_table_on_resume(tmp_path, monkeypatch):
    """One task, three things that happen to a finished campaign:

    - the disk fills as the summary is written: one line (it was an OSError
      traceback), campaign.json says failed (it stayed "running"), the finished
      run is kept, and --resume writes the outputs once there is room;
    - a complete task's metrics.json is deleted: --resume writes it again from the
      tables (it said "already complete" forever);
    - its plant.csv.gz is cut: --resume is refused in one line naming the file, as
      validate refuses it, with nothing changed."""
    import errno

    from cosim.engine import folders
    from cosim.errors import RunFolderError
    from cosim.studies import campaign as campaign_module

    cfg = ExperimentConfig.from_toml(write_config(tmp_path / "a.toml", hours=1.0, windows=1,
                                                  configurations=("fixed",)))
    out = tmp_path / "camp"
    task = out / "runs/fixed/20120516T0600"
    real = folders.atomic_write

    def full(path, data):
        if Path(path).name == "summary.md":
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)

    monkeypatch.setattr(campaign_module, "atomic_write", full)
    with pytest.raises(RunFolderError, match="No space left on device .*every finished "
                                             "run is kept"):
        campaign(cfg, out, workers=1, quiet=True)
    assert json.loads((out / "campaign.json").read_text())["status"] == "failed"
    steps = (task / "steps.csv").read_bytes()
    monkeypatch.setattr(campaign_module, "atomic_write", real)
    campaign(cfg, out, workers=1, quiet=True, resume=True)
    assert json.loads((out / "campaign.json").read_text())["status"] == "complete"
    assert (out / "summary.md").is_file() and (task / "steps.csv").read_bytes() == steps

    metrics = (task / "metrics.json").read_bytes()
    (task / "metrics.json").unlink()
    res = cli("campaign", "--out", str(out), "--resume", "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    assert (task / "metrics.json").read_bytes() == metrics

    plant = task / "plant.csv.gz"
    plant.write_bytes(plant.read_bytes()[:-100])
    before = {p: p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()
              and p.name != ".lock"}
    line = one_error_line(cli("campaign", "--out", str(out), "--resume", "--workers", "1",
                              "--quiet"))
    assert "plant.csv.gz" in line and "move" in line, line
    assert {p: p.read_bytes() for p in before} == before


@pytest.mark.slow
def test_a_killed_scheduler_is_one_line_and_finished_tasks_stay_finished(tmp_path):
    """kill -9 of the Dask scheduler once a task has finished: the campaign stops with
    one line and no traceback, the finished task's run is kept complete, and
    --resume on a local cluster runs only the rest."""
    cfg_file = write_config(tmp_path / "c.toml", hours=1.0, windows=3,
                            configurations=("fixed",))
    out = tmp_path / "camp"
    with dask_cluster(tmp_path, workers=1) as (address, _, scheduler):
        proc = subprocess.Popen([*CLI, "campaign", "--out", str(out), "--config",
                                 str(cfg_file), "--scheduler", address, "--quiet"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        first = out / "runs/fixed/20120516T0600/run.json"
        deadline = time.time() + 240
        while time.time() < deadline:
            with contextlib.suppress(OSError, ValueError):
                if json.loads(first.read_text())["status"] == "complete":
                    break
            time.sleep(0.2)
        os.killpg(scheduler.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=180)
    assert proc.returncode == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "lost the Dask scheduler" in lines[0], err
    steps = (out / "runs/fixed/20120516T0600/steps.csv").stat().st_mtime_ns
    res = cli("campaign", "--out", str(out), "--resume", "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    assert (pd.read_csv(out / "windows.csv")["status"] == "complete").all()
    assert (out / "runs/fixed/20120516T0600/steps.csv").stat().st_mtime_ns == steps
