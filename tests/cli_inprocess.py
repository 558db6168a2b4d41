"""The droopmpc command line called in this process, answering like a finished subprocess.

Starting an interpreter costs about two seconds; checking what a refusal says does not
need one. The exit status and the absence of a traceback in a real process are checked
by a few subprocess tests kept beside these (``slow``).
"""

from __future__ import annotations

import io
import subprocess
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from cosim.cli import main


def droopmpc(*args: str) -> subprocess.CompletedProcess:
    """``droopmpc ARGS`` in-process: its exit status, standard output and error."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse refuses an argument this way
            code = exc.code if isinstance(exc.code, int) else 2
    return subprocess.CompletedProcess(["droopmpc", *args], code, out.getvalue(),
                                       err.getvalue())


def one_error_line(res: subprocess.CompletedProcess) -> str:
    """The CLI refused with exit 2 and exactly one error line, no traceback."""
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("droopmpc: error: "), res.stderr
    return lines[0]


def assert_refused_before_any_folder(runner: Callable[..., subprocess.CompletedProcess],
                                     tmp_path: Path, toml: str, message: str) -> None:
    """``droopmpc run`` and ``study`` with the configuration ``toml``, through ``runner``
    (in-process or a real process), each refuse it in one line holding ``message``
    and create no output folder."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    out = tmp_path / "out"
    for cmd in (("run", "--configuration", "fixed"), ("study",)):
        line = one_error_line(runner(*cmd, "--out", str(out), "--config", str(cfg)))
        assert message in line
        assert not out.exists()
