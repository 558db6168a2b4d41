"""Run the README's test command (``.ci/run``) the way a user's machine would.

    python scripts/suite_anywhere.py                  # fresh clone, system Python, idle
    python scripts/suite_anywhere.py --venv           # ... inside a fresh virtual env
    python scripts/suite_anywhere.py --venv --load 2  # ... with 2 cores kept busy

The checkout's HEAD is cloned into a temporary folder (so nothing of this
working tree is used), optionally a fresh venv is made and put first on PATH
as ``. v/bin/activate`` would, and ``bash .ci/run`` runs there while ``--load``
CPU-bound processes compete for the cores. The burners are stopped however the
run ends. Prints the wall time and exits with the suite's status, so the verdict
of the suite under load is the verdict of this script.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BURN = "while True:\n    pass\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--venv", action="store_true", help="run inside a fresh virtual env")
    ap.add_argument("--load", type=int, default=0, metavar="N",
                    help="CPU-bound processes to run beside the suite (default 0)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = ap.parse_args(argv)
    if not 0 <= args.load <= 64:
        ap.error(f"--load = {args.load} is outside the allowed range [0, 64]")
    base = Path(tempfile.mkdtemp(prefix="suite-anywhere-"))
    clone = base / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["CI"] = "true"
    if args.venv:
        venv = base / "v"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        env["VIRTUAL_ENV"] = str(venv)
        env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    burners = [subprocess.Popen([sys.executable, "-c", BURN], start_new_session=True)
               for _ in range(args.load)]
    t0 = time.perf_counter()
    try:
        rc = subprocess.run(["bash", ".ci/run"], cwd=clone, env=env,
                            stdin=subprocess.DEVNULL).returncode
    finally:
        for p in burners:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        if not args.keep:
            shutil.rmtree(base, ignore_errors=True)
    where = "a fresh venv" if args.venv else "the running Python"
    print(f"suite_anywhere: .ci/run in a fresh clone of HEAD, {where}, {args.load} "
          f"CPU-bound process(es) beside it: exit {rc}, {time.perf_counter() - t0:.0f} s "
          f"on {os.cpu_count()} cores")
    return rc


if __name__ == "__main__":
    sys.exit(main())
