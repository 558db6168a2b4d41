"""Solver settings for tests whose verdict must not depend on the machine's speed.

SCIP runs on one thread with a fixed random seed, so its search is the same on a
fast machine and on a busy one; only a time limit can make the outcome differ.
The tests that compare optima therefore use a limit their instances never come
near (the slowest, the paper's bilinear form on three units, takes about 4 s on
an idle 2-core machine) and treat reaching it as a failure that says so, never
as an instance to leave out of a count. Where a test needs a solve cut short, it
uses a work limit (nodes, solutions), which is the same on every machine.
"""

from __future__ import annotations

from controller import SolverSettings

NEVER_REACHED = 600.0  # s
EXACT = SolverSettings(time_limit=NEVER_REACHED, warm_start=False)


def assert_optimal(*decisions) -> None:
    for d in decisions:
        assert d.path != "time_limit", (
            f"a solve reached the {NEVER_REACHED:g}-s time limit that this test's instances "
            f"never come near: the instance or the solver changed ({d.message})")
        assert d.path == "optimal", (d.path, d.message)
