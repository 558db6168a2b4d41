"""Every command checks its output path and its arguments before it works: one line
naming what is wrong, exit status 2, and nothing of the user's changed."""

from __future__ import annotations

import pytest
from cli_inprocess import droopmpc, one_error_line

WRITERS = [("run", "--configuration", "fixed", "--hours", "1"), ("study", "--hours", "1"),
           ("campaign",), ("ramps", "--quick"), ("sensitivity", "--quick")]


@pytest.mark.parametrize("cmd", WRITERS, ids=[c[0] for c in WRITERS])
def test_an_output_path_under_a_file_is_refused_before_any_work(tmp_path, cmd):
    blocker = tmp_path / "afile"
    blocker.write_text("mine")
    line = one_error_line(droopmpc(*cmd, "--out", str(blocker / "sub")))
    assert "cannot write to the output folder" in line or "not a folder" in line, line
    assert blocker.read_text() == "mine"


@pytest.mark.parametrize("cmd", [("ramps", "--quick"), ("sensitivity", "--quick")])
def test_a_sweep_never_overwrites_a_users_files(tmp_path, cmd):
    out = tmp_path / "D"
    out.mkdir()
    mine = out / ("ramps.json" if cmd[0] == "ramps" else "sensitivity.json")
    mine.write_text("my results")
    assert "never overwrites results" in one_error_line(droopmpc(*cmd, "--out", str(out)))
    assert mine.read_text() == "my results" and sorted(out.iterdir()) == [mine]


@pytest.mark.parametrize("cmd", ["ramps", "sensitivity", "campaign"])
@pytest.mark.parametrize("workers", ["0", "-1", "5000"])
def test_workers_outside_their_range_are_refused(tmp_path, cmd, workers):
    out = tmp_path / "o"
    line = one_error_line(droopmpc(cmd, "--quick", "--out", str(out), "--workers", workers)
                          if cmd != "campaign" else
                          droopmpc(cmd, "--out", str(out), "--workers", workers))
    assert f"--workers = {workers} must be an integer in [1, 1024]" in line
    assert not out.exists()


@pytest.mark.parametrize("address", ["tcp://127.0.0.1", "foo://127.0.0.1:8786", "localhost",
                                     "tcp://:8786", "tcp://127.0.0.1:99999"])
def test_a_scheduler_address_that_is_not_one_is_refused(tmp_path, address):
    out = tmp_path / "camp"
    line = one_error_line(droopmpc("campaign", "--out", str(out), "--scheduler", address))
    assert f"--scheduler = {address!r} must be an address such as tcp://host:8786" in line
    assert not out.exists()


@pytest.mark.parametrize("cmd", ["validate", "plot"])
def test_readers_of_a_folder_that_is_not_there_say_so(tmp_path, cmd):
    line = one_error_line(droopmpc(cmd, str(tmp_path / "nope")))
    assert str(tmp_path / "nope") in line
