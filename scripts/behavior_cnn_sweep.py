"""Behavior-CNN at several learning rates for a few epochs, to choose its rate.

Each run is ``crowdnav train behavior-cnn``'s training (every other setting is
:class:`crowdnav.training.behavior_cnn.BehaviorCNNTraining`'s default) capped
at ``--epochs`` epochs.  The caps are not part of a run's checkpoint key, so
the chosen rate's run is where ``crowdnav train behavior-cnn`` resumes, and an
interrupted sweep resumes run by run.  The logs go, one row per epoch, into
``models/tuning/behavior_cnn_learning_rates.csv``, and their summary into the
table of ``docs/training.md`` that cites it for the rate ``crowdnav train
behavior-cnn`` uses (``--table`` rewrites only that table, from the CSV).

    python scripts/behavior_cnn_sweep.py --protocol "time split" --lr 3e-4 1e-3 3e-3
    python scripts/behavior_cnn_sweep.py --table
"""

import argparse
import re
import tempfile
from pathlib import Path

import pandas as pd

from crowdnav import cache
from crowdnav.training import behavior_cnn as training

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "models" / "tuning" / "behavior_cnn_learning_rates.csv"
DOCS = ROOT / "docs" / "training.md"
MARKS = ("<!-- behavior-cnn sweep table: scripts/behavior_cnn_sweep.py --table -->",
         "<!-- end of the behavior-cnn sweep table -->")


def markdown_table(runs: pd.DataFrame) -> str:
    """One row per protocol and rate: its best epoch and loss, its last, its processor time;
    the lowest loss of each protocol in bold."""
    lines = ["| protocol | learning rate | epochs | best validation loss (epoch) | "
             "at the last epoch | processor min |", "|---|---:|---:|---:|---:|---:|"]
    for (protocol, lr), run in runs.groupby(["protocol", "lr"], sort=True):
        best = run.loc[run["validation loss"].idxmin()]
        lowest = runs.loc[runs["protocol"] == protocol, "validation loss"].min()
        loss = f"{best['validation loss']:.4e} ({int(best['epoch'])})"
        lines.append(f"| {protocol} | {lr:g} | {len(run)} | "
                     f"{f'**{loss}**' if best['validation loss'] == lowest else loss} | "
                     f"{run['validation loss'].iloc[-1]:.4e} | "
                     f"{run['processor seconds'].iloc[-1] / 60:.1f} |")
    return "\n".join(lines)


def write_docs_table(runs: pd.DataFrame) -> None:
    """The table between :data:`MARKS` in ``docs/training.md``, from the sweep's log."""
    text = DOCS.read_text()
    pattern = re.compile(re.escape(MARKS[0]) + ".*?" + re.escape(MARKS[1]), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOCS}: no sweep table between {MARKS[0]!r} and {MARKS[1]!r}")
    table = f"{MARKS[0]}\n{markdown_table(runs)}\n{MARKS[1]}"
    cache.write_text(DOCS, pattern.sub(lambda _: table, text))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", choices=training.PROTOCOLS, default="time split")
    parser.add_argument("--lr", type=float, nargs="+")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--table", action="store_true",
                        help="only rewrite the table of docs/training.md from the CSV")
    args = parser.parse_args(argv)
    path = TABLE
    if args.table:
        write_docs_table(pd.read_csv(path))
        print(f"wrote the table of {DOCS}")
        return 0
    if not args.lr:
        parser.error("--lr is required for a sweep")
    done = pd.read_csv(path) if path.exists() else pd.DataFrame()
    for lr in args.lr:
        config = training.BehaviorCNNTraining(protocol=args.protocol, lr=lr, seed=args.seed,
                                              max_epochs=args.epochs)
        with tempfile.TemporaryDirectory() as scratch:
            item = training.train_behavior_cnn(config, out_dir=scratch, progress=False)
            log = pd.read_csv(Path(scratch) / item["log"])
        log = log.assign(protocol=args.protocol, lr=lr, seed=args.seed,
                         stopped=item["stopped"]["reason"])
        if not done.empty:
            done = done[~((done["protocol"] == args.protocol) & (done["lr"] == lr)
                          & (done["seed"] == args.seed))]
        done = pd.concat([done, log], ignore_index=True)
        cache.write_text(path, done.to_csv(index=False))  # after every run: a partial sweep counts
        best = log["validation loss"].min()
        print(f"lr {lr:g}: {len(log)} epochs, best validation loss {best:.6g} "
              f"({item['stopped']['reason']}, {item['processor_seconds']:.0f} processor-s)",
              flush=True)
    write_docs_table(done)
    print(f"wrote {path} and the table of {DOCS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
