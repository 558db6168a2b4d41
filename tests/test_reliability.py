"""Run folders never lose or mix data; every input is refused cleanly or honoured.

Real processes throughout: two concurrent writers, kill -9 of a study parent, SIGINT
and SIGTERM, a damaged checkpoint, a full disk (a small tmpfs), a folder that is
not ours, resume requests that differ from the run, and a 15-min MPC interval.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_inprocess import assert_refused_before_any_folder, one_error_line

from cosim.engine.folders import FORMAT
from cosim.engine.signals import stop_on_signals
from cosim.errors import Interrupted

pytestmark = pytest.mark.slow  # real processes throughout

CLI = [sys.executable, "-m", "cosim.cli"]
HOURS = "3"  # 6 MPC steps: the reference runs
LONG = "24"  # runs that must still be going when they are disturbed


def cli(*args, timeout=300, **kw):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout,
                          **kw)


def start(*args, **kw):
    return subprocess.Popen([*CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def wait_for(path: Path, key: str = "steps_done", at_least: int = 1, timeout: float = 120,
             proc=None) -> dict:
    deadline = time.time() + timeout
    while time.time() < deadline:
        with contextlib.suppress(OSError, json.JSONDecodeError):
            st = json.loads(path.read_text())
            if st.get(key, 0) >= at_least:
                return st
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"process ended early: {proc.stderr.read()}")
        time.sleep(0.01)
    raise AssertionError(f"{path} never reached {key} >= {at_least}")


def tables(folder: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    steps = pd.read_csv(folder / "steps.csv").drop(columns=["solve_time"])
    return steps, pd.read_csv(folder / "plant.csv.gz")


def assert_same_run(a: Path, b: Path) -> None:
    """Run b equals run a bit for bit over a's steps (b may be longer: a step's result
    does not depend on how many steps follow it), and b's steps are 0, 1, ... once."""
    sa, pa = tables(a)
    sb, pb = tables(b)
    assert list(sb["k"]) == list(range(len(sb)))
    pd.testing.assert_frame_equal(sa, sb.iloc[:len(sa)], check_exact=True)
    pd.testing.assert_frame_equal(pa, pb[pb["k"] < len(sa)], check_exact=True)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != ".lock"}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Uninterrupted runs to compare against (fixed and adaptive, 3 h)."""
    base = tmp_path_factory.mktemp("reference")
    for g in ("fixed", "adaptive"):
        res = cli("run", "--gains", g, "--hours", HOURS, "--out", str(base / g), "--quiet")
        assert res.returncode == 0, res.stderr
    return base


# -- 1. one writer, folders that are ours, complete means complete --------------------
def test_a_second_writer_is_refused_with_the_holders_pid(tmp_path, reference):
    out = tmp_path / "run"
    first = start("run", "--gains", "adaptive", "--hours", LONG, "--out", str(out), "--quiet")
    wait_for(out / "run.json", proc=first)
    others = [start("run", "--out", str(out), *args) for args in (
        ("--gains", "adaptive", "--hours", LONG), ("--resume",),
        ("--gains", "adaptive", "--restart"))]
    for p in others:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 2 and f"is in use by PID {first.pid}" in err, err
    assert first.poll() is None, "the first writer ended before the others were refused"
    first.send_signal(signal.SIGTERM)
    first.wait(timeout=60)
    res = cli("run", "--out", str(out), "--resume", "--hours", HOURS, "--quiet")
    if res.returncode == 2 and "is less than" in res.stderr:  # it got beyond 3 h
        res = cli("run", "--out", str(out), "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    assert_same_run(reference / "adaptive", out)


def test_kill9_of_a_study_parent_stops_its_workers_and_resume_completes(tmp_path, reference):
    out = tmp_path / "study"
    parent = start("study", "--hours", LONG, "--out", str(out), "--quiet")
    for g in ("adaptive", "fixed"):
        wait_for(out / g / "run.json", proc=parent)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    # every worker ends within seconds: its folder lock becomes free
    deadline = time.time() + 20
    for g in ("adaptive", "fixed"):
        with open(out / g / ".lock") as fh:
            while True:
                try:
                    fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    assert time.time() < deadline, f"the {g} worker outlived its parent"
                    time.sleep(0.1)
        assert json.loads((out / g / "run.json").read_text())["status"] in (
            "interrupted", "running")
    res = cli("study", "--hours", LONG, "--out", str(out), "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    for g in ("adaptive", "fixed"):
        assert_same_run(reference / g, out / g)


def test_a_folder_that_is_not_ours_is_never_written(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "fig3.png").write_bytes(b"my own figure")
    cfg = out / "config.toml"
    cfg.write_text("[run]\nhours = 1.0\n")
    before = snapshot(out)
    for args in (("run", "--gains", "fixed"), ("run", "--resume"), ("study",)):
        line = one_error_line(cli(*args, "--out", str(out), "--config", str(cfg)))
        assert "holds no droopmpc" in line
    assert snapshot(out) == before


def test_a_study_never_reuses_a_complete_run_for_another_request(tmp_path):
    out = tmp_path / "study"
    assert cli("study", "--hours", "0.5", "--out", str(out), "--quiet").returncode == 0
    table = (out / "table.md").read_bytes()
    line = one_error_line(cli("study", "--hours", "1", "--out", str(out), "--quiet"))
    assert "complete run for another request" in line and "[run] hours" in line
    cfg = tmp_path / "c.toml"
    cfg.write_text("[run]\nhours = 0.5\n[microgrid]\nchi_max = 2.0\n")
    line = one_error_line(cli("study", "--config", str(cfg), "--out", str(out), "--quiet"))
    assert "[microgrid] chi_max (run: 3.141, requested: 2.0)" in line
    assert (out / "table.md").read_bytes() == table
    # the same request reuses both runs; more hours with --resume extend them
    assert cli("study", "--hours", "0.5", "--out", str(out), "--quiet").returncode == 0
    res = cli("study", "--hours", "1", "--out", str(out), "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    for g in ("adaptive", "fixed"):
        steps = pd.read_csv(out / g / "steps.csv")
        assert list(steps["k"]) == [0, 1]
        assert json.loads((out / g / "run.json").read_text())["hours_history"] == [0.5, 1.0]


# -- 2. resume honours or refuses ------------------------------------------------------
@pytest.fixture()
def stopped(tmp_path, reference):
    """A fixed run killed with SIGKILL after at least 3 steps."""
    out = tmp_path / "stopped"
    ref = reference / "fixed"
    proc = start("run", "--gains", "fixed", "--hours", LONG, "--out", str(out), "--quiet")
    wait_for(out / "run.json", at_least=3, proc=proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert json.loads((out / "run.json").read_text())["status"] == "running"
    return out, ref


def test_resume_refuses_what_differs_and_changes_nothing(stopped, tmp_path):
    out, _ = stopped
    before = snapshot(out)
    # --gains: the option's other name
    line = one_error_line(cli("run", "--out", str(out), "--resume", "--gains", "adaptive"))
    assert "--configuration adaptive (the run's configuration is fixed)" in line
    assert "--restart" in line
    cfg = tmp_path / "other.toml"
    cfg.write_text("[microgrid]\nc_B = 0.2\n")
    line = one_error_line(cli("run", "--out", str(out), "--resume", "--config", str(cfg)))
    assert "unit B c_B (run: 0.1, requested: 0.2)" in line and "--restart" in line
    line = one_error_line(cli("run", "--out", str(out), "--resume", "--hours", "0.5"))
    assert "is less than the" in line
    line = one_error_line(cli("run", "--out", str(out), "--gains", "fixed"))
    assert "--resume" in line and "--restart" in line
    assert snapshot(out) == before
    # an edited config.toml in the folder is not silently used for the remaining steps
    text = (out / "config.toml").read_text()
    (out / "config.toml").write_text(text.replace("c_B = 0.1", "c_B = 0.5"))
    line = one_error_line(cli("run", "--out", str(out), "--resume"))
    assert "config.toml was changed after the run started" in line and "--restart" in line
    (out / "config.toml").write_text(text)
    # a plant build from other sources is refused (its saved state is of the old build)
    st = json.loads((out / "run.json").read_text())
    st["request"]["fmu_source_sha256"] = "0" * 64
    (out / "run.json").write_text(json.dumps(st))
    line = one_error_line(cli("run", "--out", str(out), "--resume"))
    assert "FMU sources changed" in line and "--restart" in line


def test_resume_with_more_hours_is_honoured_and_recorded(stopped, tmp_path):
    out, ref = stopped
    res = cli("run", "--out", str(out), "--resume", "--hours", "30", "--quiet")
    assert res.returncode == 0, res.stderr
    st = json.loads((out / "run.json").read_text())
    assert st["status"] == "complete" and st["steps"] == 60
    assert st["hours_history"] == [24.0, 30.0]
    assert "hours = 30.0" in (out / "config.toml").read_text()
    assert_same_run(ref, out)
    assert len(pd.read_csv(out / "steps.csv")) == 60


def test_damaged_checkpoints_are_refused_before_anything_is_cut(stopped):
    out, ref = stopped
    ck = out / "checkpoint" / "checkpoint.json"
    meta = json.loads(ck.read_text())
    cases = {
        "k_done": lambda: ck.write_text(json.dumps({**meta, "k_done": 99})),
        "bytes": lambda: ck.write_text(json.dumps({**meta, "steps_bytes": 10})),
        "cell": lambda: (out / "steps.csv").write_bytes(
            (out / "steps.csv").read_bytes().replace(b",optimal,", b",optimaX,", 1)),
        # the MPC plan's arrays cut short, or holding an object (never unpickled)
        "plan": lambda: (out / "checkpoint" / f"mpc_{meta['k_done']}.npz").write_bytes(
            (out / "checkpoint" / f"mpc_{meta['k_done']}.npz").read_bytes()[:100]),
        "object": lambda: np.savez(out / "checkpoint" / f"mpc_{meta['k_done']}.npz",
                                   shift=np.array([{"a": 1}], dtype=object)),
    }
    for name, damage in cases.items():
        good = snapshot(out)
        damage()
        before = snapshot(out)
        line = one_error_line(cli("run", "--out", str(out), "--resume"))
        assert "nothing was changed" in line, name
        assert snapshot(out) == before, name  # not one byte cut
        for rel, data in good.items():  # repair for the next case
            (out / rel).write_bytes(data)
    # a half-written row beyond the checkpoint (a kill mid-append) is dropped
    with open(out / "steps.csv", "ab") as fh:
        fh.write(b"3,1.5,0.29")
    res = cli("run", "--out", str(out), "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    assert_same_run(ref, out)


def test_a_run_killed_before_its_first_step_can_be_resumed(tmp_path, reference):
    out = tmp_path / "early"
    proc = start("run", "--gains", "fixed", "--hours", LONG, "--out", str(out), "--quiet")
    wait_for(out / "run.json", key="steps", at_least=1, proc=proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    res = cli("run", "--out", str(out), "--resume", "--quiet")
    if res.returncode == 2 and "already complete" in res.stderr:
        pytest.skip("the run finished before it could be killed")
    assert res.returncode == 0, res.stderr
    assert_same_run(reference / "fixed", out)


def test_restart_discards_an_incomplete_run_but_never_a_complete_one(stopped, reference):
    out, ref = stopped
    junk = out / "checkpoint" / "stale.tmp"
    junk.write_bytes(b"")
    res = cli("run", "--out", str(out), "--gains", "fixed", "--hours", HOURS, "--restart",
              "--quiet")
    assert res.returncode == 0, res.stderr
    assert_same_run(ref, out)
    assert len(pd.read_csv(out / "steps.csv")) == 6 and not junk.exists()
    line = one_error_line(cli("run", "--out", str(out), "--gains", "fixed", "--restart"))
    assert "never discards" in line


# -- 3. signals and environment faults -----------------------------------------------
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_the_run_and_resume_is_bit_identical(tmp_path, reference, sig, code):
    out = tmp_path / "sig"
    proc = start("run", "--gains", "adaptive", "--hours", LONG, "--out", str(out), "--quiet")
    wait_for(out / "run.json", at_least=2, proc=proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "CTRL-C" not in err
    st = json.loads((out / "run.json").read_text())
    assert st["status"] == "interrupted" and st["steps_done"] < 48
    res = cli("run", "--out", str(out), "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    assert_same_run(reference / "adaptive", out)
    steps = pd.read_csv(out / "steps.csv")
    assert set(steps["path"]) == {"optimal"}
    assert not steps["message"].astype(str).str.contains("interrupt").any()


def test_sigint_during_a_scip_solve_interrupts_the_run_not_the_solver():
    """With SCIP's own handler the solve ended early as 'userinterrupt' and the
    step was solved again as 'soft'; now the solve finishes and the run stops."""
    from exact import EXACT

    from controller import MicrogridParameters, MinmaxMPC
    from controller.instances import random_instance

    rng = np.random.default_rng(12345)
    hard = [random_instance(rng) for _ in range(43)][-1]  # about 1 s of SCIP here
    mpc = MinmaxMPC(MicrogridParameters(), gains="adaptive", settings=EXACT)
    t0 = time.perf_counter()
    assert mpc.solve(**hard).path == "optimal"
    solve_time = time.perf_counter() - t0
    # the signal must arrive while SCIP solves: when it was sent after the solve
    # ended (the machine's speed changed between the two solves), it is sent again
    # earlier, so the verdict is about SCIP and not about the machine
    for fraction in (5, 20, 100):
        mpc.reset()
        sent = []
        timer = threading.Timer(solve_time / fraction,
                                lambda sent=sent: (sent.append(time.perf_counter()),
                                                   os.kill(os.getpid(), signal.SIGINT)))
        with pytest.raises(Interrupted) as info, stop_on_signals() as stop:
            timer.start()
            d = mpc.solve(**hard)
            ended = time.perf_counter()
            timer.join()
            assert d.path == "optimal"  # SCIP did not catch the signal and stop early
            stop.check()  # the run stops at its next step boundary
        assert info.value.signum == signal.SIGINT
        if sent[0] < ended:
            break
    else:
        pytest.fail("the signal never arrived during the solve, not even at 1/100 of "
                    f"its measured {solve_time:.2f} s")


def _tmpfs(path: Path, size: str) -> None:
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")


def test_a_full_disk_fails_cleanly_and_resume_completes_once_there_is_room(tmp_path,
                                                                          reference):
    disk = tmp_path / "disk"
    disk.mkdir()
    _tmpfs(disk, "300k")
    try:
        out = disk / "run"
        res = cli("run", "--gains", "fixed", "--hours", LONG, "--out", str(out), "--quiet")
        line = one_error_line(res)
        assert "No space left on device" in line and "--resume" in line
        assert not list(out.rglob("*.tmp"))
        st = json.loads((out / "run.json").read_text())
        assert st["status"] in ("failed", "running") and st["steps_done"] < 48
        subprocess.run(["mount", "-o", "remount,size=50m", str(disk)], check=True)
        res = cli("run", "--out", str(out), "--resume", "--quiet")
        assert res.returncode == 0, res.stderr
        assert_same_run(reference / "fixed", out)
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


# -- 4. configuration and arguments: the exit status of a real process -----------------
# (what every refusal says is checked in-process in test_config.py)
@pytest.mark.parametrize("toml, message", [
    ("[run]\nhourz = 3\n", "unknown key(s) in [run]: hourz"),
    ("[plant]\nX_F = 30.0\n", "is outside the FMU's allowed range [0.001, 10]"),
])
def test_bad_configuration_is_refused_before_any_folder_exists(tmp_path, toml, message):
    assert_refused_before_any_folder(cli, tmp_path, toml, message)


def test_a_run_that_fell_back_says_so_on_stderr(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[run]\nhours = 1.0\n[solver]\ntime_limit = 1e-6\n")
    res = cli("run", "--gains", "fixed", "--out", str(tmp_path / "o"), "--config", str(cfg),
              "--quiet")
    assert res.returncode == 0, res.stderr
    assert "warning: fixed run: 2 of 2 steps were not solved to optimality" in res.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["paths"] == {"heuristic": 2} and m["infeasible_steps"] == 2
    assert m["fallback_steps"] == 2


def test_plot_and_validate_refuse_damaged_tables(tmp_path, reference):
    src = reference / "fixed"
    other = reference / "adaptive"
    damages = {
        "text cell": ("steps.csv", lambda b: b.replace(b"\n1,0.5,", b"\n1,zero,", 1),
                      "non-numeric value"),
        "cut last row": ("steps.csv", lambda b: b[: len(b) - 40], "damaged"),
        "mixed runs": ("steps.csv", lambda b: b + (other / "steps.csv").read_bytes()
                       .split(b"\n", 1)[1], "damaged"),
    }
    for name, (file, damage, msg) in damages.items():
        out = tmp_path / name.replace(" ", "_")
        shutil.copytree(src, out)
        (out / file).write_bytes(damage((out / file).read_bytes()))
        before = snapshot(out)
        for cmd in ("plot", "validate"):
            line = one_error_line(cli(cmd, str(out)))
            assert msg in line, (name, cmd, line)
        assert snapshot(out) == before, name


# -- 5. one MPC interval everywhere ------------------------------------------------------
def run_with(tmp_path: Path, run: str = "", rest: str = "") -> Path:
    """A 1-h fixed-gain run with more [run] keys and other sections; its folder."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[run]\nhours = 1.0\n" + run + rest)
    out = tmp_path / "o"
    res = cli("run", "--gains", "fixed", "--out", str(out), "--config", str(cfg), "--quiet")
    assert res.returncode == 0, res.stderr
    return out


def test_a_15_min_mpc_runs_at_15_min(tmp_path):
    out = run_with(tmp_path, rest="[microgrid]\ndT = 0.25\n")
    steps = pd.read_csv(out / "steps.csv")
    plant = pd.read_csv(out / "plant.csv.gz")
    assert list(steps["time_h"]) == [0.0, 0.25, 0.5, 0.75]
    ends = plant.groupby("k")["t"].max().to_numpy()
    assert list(ends) == [900.0, 1800.0, 2700.0, 3600.0]
    m = json.loads((out / "metrics.json").read_text())
    assert m["hours"] == 1.0
    assert m["fc_on_hours"] == pytest.approx(0.25 * steps["delta_F"].sum())
    # the SoC the MPC predicts one step ahead is 15 min of battery power away
    x_pred = steps["x_measured_B"] - 0.25 * steps["pred_p_B_high"]
    assert steps["pred_x_B_high"].to_numpy() == pytest.approx(x_pred.to_numpy(), abs=1e-6)


def test_fine_window_25_keeps_the_plant_clock_on_the_interval(tmp_path):
    plant = pd.read_csv(run_with(tmp_path, run="fine_window = 25.0\n") / "plant.csv.gz")
    assert list(plant.groupby("k")["t"].max()) == [1800.0, 3600.0]
    assert np.all(np.diff(plant["t"]) > 0)


@pytest.mark.parametrize("format_", [None, 1, FORMAT - 1, FORMAT + 1])
def test_a_folder_of_another_format_is_refused_untouched(tmp_path, reference, format_):
    """run.json without "format" (written with a pickled checkpoint), of an earlier
    format (other column names) or of a format this version does not know:
    --resume, --hours to extend it, plot and validate
    each refuse with one line naming both formats, and nothing in the folder
    changes."""
    import shutil

    out = tmp_path / "old"
    shutil.copytree(reference / "fixed", out)
    st = json.loads((out / "run.json").read_text())
    assert st["format"] == FORMAT
    if format_ is None:
        del st["format"]
    else:
        st["format"] = format_
    (out / "run.json").write_text(json.dumps(st))
    before = snapshot(out)
    found = 1 if format_ is None else format_
    for args in (("run", "--out", str(out), "--resume", "--quiet"),
                 ("run", "--out", str(out), "--resume", "--hours", "4", "--quiet"),
                 ("plot", str(out)), ("validate", str(out))):
        line = one_error_line(cli(*args))
        expect = f"is of folder format {found}; this droopmpc reads format {FORMAT} only"
        assert expect in line, args
    assert snapshot(out) == before


# -- 6. states that must not lie or dead-end -----------------------------------------
def test_a_run_whose_checkpoint_is_gone_is_refused_not_recomputed(tmp_path, reference):
    """Without checkpoint/ the plant's state at the last step is lost: --resume must
    refuse (it cut both tables to step 0 and recomputed them), naming --restart."""
    out = tmp_path / "run"
    shutil.copytree(reference / "fixed", out)
    shutil.rmtree(out / "checkpoint")
    before = snapshot(out)
    line = one_error_line(cli("run", "--out", str(out), "--resume", "--hours", "4",
                              "--quiet"))
    assert "has 6 steps but no checkpoint" in line and "--restart" in line
    assert snapshot(out) == before


def test_a_refused_study_request_leaves_the_complete_study_as_it_was(tmp_path):
    """study --hours 4 into a complete 1-h study is refused; study.json kept its
    status and hours (it said "failed", 4.0 after the refusal)."""
    out = tmp_path / "study"
    assert cli("study", "--hours", "1", "--out", str(out), "--quiet").returncode == 0
    before = snapshot(out)
    line = one_error_line(cli("study", "--hours", "4", "--out", str(out), "--quiet"))
    assert "holds a complete run for another request" in line
    assert snapshot(out) == before
