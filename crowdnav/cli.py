"""The ``crowdnav`` command: ``fetch``, ``reproduce``."""

from __future__ import annotations

import argparse
import sys

from crowdnav.data import DataError


def _fetch(args) -> int:
    from crowdnav import fetch

    if args.check:
        bad = 0
        for name, problems in fetch.status(args.data_home).items():
            if args.names and name not in args.names:
                continue
            print(f"{name}: {'ok' if not problems else problems[0]}")
            bad += bool(problems)
        return 1 if bad else 0
    for folder in fetch.fetch(args.names, args.data_home, force=args.force,
                              progress=not args.quiet):
        print(f"{folder.name}: verified in {folder}")
    return 0


def _reproduce(args) -> int:
    from crowdnav import reproduce

    try:
        results = reproduce.run(
            only=args.only,
            smoke=args.smoke,
            seed=args.seed,
            n_jobs=args.n_jobs,
            output_dir=args.output,
            figures_dir=args.figures,
            data_home=args.data_home,
            fetch_missing=not args.no_fetch,
        )
    except reproduce.NotebookFailed as err:
        print(f"crowdnav reproduce: {err}", file=sys.stderr)
        return 1
    total = sum(r.seconds for r in results)
    print(f"done: {len(results)} notebooks in {total:.0f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="crowdnav",
        description="Reproduce 'A comparative evaluation of machine learning methods for "
        "robot navigation through human crowds'.",
    )
    parser.add_argument("--data-home", help="data home (default: $CROWDNAV_DATA, else data/)")
    sub = parser.add_subparsers(dest="command", required=True)

    f = sub.add_parser("fetch", help="download and verify the pinned data sets")
    f.add_argument("names", nargs="*",
                   help="grand-central, cadrl_ros, paper-episodes (default: all)")
    f.add_argument("--force", action="store_true",
                   help="replace a data set folder that fails verification")
    f.add_argument("--check", action="store_true", help="only verify what is there")
    f.add_argument("--quiet", action="store_true", help="no progress output")
    f.set_defaults(func=_fetch)

    r = sub.add_parser("reproduce", help="run the notebooks end to end with papermill")
    r.add_argument("--smoke", action="store_true", help="the fast configuration (minutes)")
    r.add_argument("--only", nargs="+", metavar="NN", help="notebook prefixes, e.g. 01 03")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--n-jobs", type=int, default=1,
                   help="parallel workers where a notebook uses them")
    r.add_argument("--output", help="folder for executed notebooks (default build/notebooks)")
    r.add_argument("--figures", help="folder for figures and tables (default figures/, "
                   "or build/smoke/figures with --smoke)")
    r.add_argument("--no-fetch", action="store_true", help="fail instead of fetching missing data")
    r.set_defaults(func=_reproduce)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (DataError, ValueError, FileNotFoundError) as err:
        print(f"crowdnav {args.command}: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
