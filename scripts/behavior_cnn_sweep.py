"""Behavior-CNN at several learning rates for a few epochs, to choose its rate.

Each run is ``crowdnav train behavior-cnn``'s training (every other setting is
:class:`crowdnav.training.behavior_cnn.BehaviorCNNTraining`'s default) capped
at ``--epochs`` epochs.  The caps are not part of a run's checkpoint key, so
the chosen rate's run is where ``crowdnav train behavior-cnn`` resumes, and an
interrupted sweep resumes run by run.  The logs go, one row per epoch, into
``models/tuning/behavior_cnn_learning_rates.csv``, which ``docs/training.md``
cites for the rate that ``crowdnav train behavior-cnn`` uses.

    python scripts/behavior_cnn_sweep.py --protocol "time split" --lr 3e-4 1e-3 3e-3
"""

import argparse
import tempfile
from pathlib import Path

import pandas as pd

from crowdnav import cache
from crowdnav.training import behavior_cnn as training


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", choices=training.PROTOCOLS, default="time split")
    parser.add_argument("--lr", type=float, nargs="+", required=True)
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    path = Path(__file__).resolve().parents[1] / "models" / "tuning" / \
        "behavior_cnn_learning_rates.csv"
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
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
