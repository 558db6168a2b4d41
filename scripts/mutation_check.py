"""Mutation check of Problem 1, the steady-state sharing and the metrics (outside CI).

    pip install mutmut && python scripts/mutation_check.py

mutmut (configured in pyproject.toml, [tool.mutmut]) mutates
controller/problem.py, plant/steady_state.py and cosim/analyses/metrics.py one change at
a time in a copy under mutants/, and runs the tests that cover each changed
function. A mutant that no test notices "survived". This script runs it and
prints the score per file and the surviving mutants; `mutmut show NAME` shows
one. Expect about an hour on 2 cores.
"""

from __future__ import annotations

import collections
import subprocess
import sys


def main() -> int:
    subprocess.run([sys.executable, "-m", "mutmut", "run"], check=False)
    res = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"],
                         capture_output=True, text=True)
    by_file: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    survivors = []
    for line in res.stdout.splitlines():
        name, _, status = line.strip().rpartition(": ")
        if not name:
            continue
        module = name.split(".x")[0].split("__")[0].rstrip(".")
        by_file[module][status] += 1
        if status == "survived":
            survivors.append(name)
    for module, counts in sorted(by_file.items()):
        total = sum(counts.values())
        killed = counts.get("killed", 0)
        print(f"{module}: {killed}/{total} killed ({killed / max(total, 1):.0%}), "
              + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    print(f"\n{len(survivors)} surviving mutants:")
    for name in survivors:
        print(" ", name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
