"""The droopmpc command line called in this process, answering like a finished subprocess.

Starting an interpreter costs about two seconds; checking what a refusal says does not
need one. The exit status and the absence of a traceback in a real process are checked
by a few subprocess tests kept beside these (``slow``).
"""

from __future__ import annotations

import io
import subprocess
from contextlib import redirect_stderr, redirect_stdout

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
