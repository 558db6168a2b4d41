"""Command line interface ``droopmpc``."""

from __future__ import annotations

import argparse
import sys


class UserError(Exception):
    """A problem the user can fix; printed as one line, exit status 2."""


def _build_fmu(args: argparse.Namespace) -> int:
    from plant.build import build_fmu

    path = build_fmu(force=args.force)
    print(path)
    return 0


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="droopmpc", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build-fmu", help="build the plant FMU from fmu/ and print its path")
    b.add_argument("--force", action="store_true", help="rebuild even if the cache is fresh")
    b.set_defaults(func=_build_fmu)
    s = sub.add_parser("study", help="run the fixed-vs-adaptive study")
    s.add_argument("--out", default="results")
    s.set_defaults(func=lambda a: print("droopmpc study: not yet available") or 1)
    return p


def main(argv: list[str] | None = None) -> int:
    from plant.build import PlantBuildError

    args = make_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (UserError, PlantBuildError) as exc:
        print(f"droopmpc: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
