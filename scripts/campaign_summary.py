"""Print a finished campaign's summary from its runs' metrics, with this checkout's
summary code (the campaign's own summary.md is left as it is).

A campaign made at an older commit keeps the summary of that commit; when the
summary gains a row or a rule (the end state valued, the worst events), this
prints what today's code makes of the same runs, without re-running them or
checking them against today's FMU sources (``droopmpc campaign --resume`` does
that, and refuses runs of another FMU build):

    python scripts/campaign_summary.py CAMPAIGN_FOLDER > summary-today.md

``--pair A B`` (repeatable) adds, per window, A − B of energy and reliability
with bootstrap intervals (cosim.analyses.windows.pairs_markdown): the tables of
docs/results/controllers.md come from

    python scripts/campaign_summary.py FOLDER --pair adaptive rule --pair scenario adaptive
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cosim.analyses.windows import Outcome, pairs_markdown, summary_markdown
from cosim.engine.folders import RunFolder
from cosim.studies.campaign import CampaignFolder, stored_config, tasks


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--pair", nargs=2, action="append", default=[], metavar=("A", "B"),
                    help="add per window A - B with bootstrap intervals")
    args = ap.parse_args(argv)
    folder = CampaignFolder(args.folder)
    st = folder.status()
    if st is None:
        print(f"campaign_summary: error: {args.folder} holds no campaign", file=sys.stderr)
        return 2
    cfg = stored_config(folder, st)
    outcomes = []
    for t in tasks(cfg):
        run = RunFolder(folder.path / t.folder)
        done = (run.status() or {}).get("status") == "complete"
        metrics = (json.loads((run.path / "metrics.json").read_text()) if done else None)
        outcomes.append(Outcome(t, {"status": "complete" if done else "missing",
                                    "metrics": metrics, "error": None}))
    for a, b in args.pair:
        if a not in cfg.campaign.configurations or b not in cfg.campaign.configurations:
            print(f"campaign_summary: error: --pair {a} {b}: the campaign's configurations "
                  f"are {', '.join(cfg.campaign.configurations)}", file=sys.stderr)
            return 2
    print(summary_markdown(outcomes, cfg), end="")
    if args.pair:
        print("\n## Pairs: mean per-window difference (95 % bootstrap interval)\n")
        print(pairs_markdown(outcomes, cfg, [tuple(p) for p in args.pair]), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
