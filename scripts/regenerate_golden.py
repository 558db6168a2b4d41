"""Rewrite the golden regression files in ``tests/golden/`` from today's code.

    python scripts/regenerate_golden.py

Only legitimate for a change that is meant to change results (a model fix, a
new solver default): run it, look at ``git diff --stat tests/golden`` and at
what moved, and explain the change of results in the commit message. A golden
test that fails for any other reason is a regression to fix, not to re-pin.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from golden_cases import write_all  # noqa: E402

if __name__ == "__main__":
    for path in write_all():
        print(path)
