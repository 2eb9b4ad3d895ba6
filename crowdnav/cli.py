"""The ``crowdnav`` command: ``fetch``, ``train``, ``reproduce``, ``evaluate``, ``book``."""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
from pathlib import Path

from crowdnav import book, cache, experiment, fetch, models, parallel, pinned, reproduce
from crowdnav.cache import atomic_write, check_writable_dir, check_writable_file
from crowdnav.data import DataError, get_data_home
from crowdnav.evaluate import evaluate, summarise, summary_line
from crowdnav.experiment import PREDICTORS
from crowdnav.parallel import BACKENDS
from crowdnav.policies import DStarLitePolicy, Policy
from crowdnav.predictors.base import ExtensionError
from crowdnav.training import behavior_cnn as cnn_training
from crowdnav.training import manifest, ppo


class UsageError(ValueError):
    """A command line that cannot be run as given (exit status 2)."""


def _count(text: str) -> int:
    """argparse type of ``--n``: a whole number, 0 or more."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {n}")
    return n


def _jobs(text: str) -> int:
    """argparse type of ``--n-jobs``: 1 or more, or -1 for every core."""
    n = _whole(text)
    if n == 0 or n < -1:
        raise argparse.ArgumentTypeError(f"must be 1 or more, or -1 for all cores, got {n}")
    return n


def _hours(text: str) -> float:
    """argparse type of ``--max-hours``: a finite number of hours above 0 (a cap
    of nan or inf would never stop the training; 0 would stop it before it began)."""
    try:
        hours = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of hours, got {text!r}") from None
    if not math.isfinite(hours) or hours <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number of hours above 0, "
                                         f"got {text!r}")
    return hours


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def _note(command: str, message: str) -> None:
    """One line on stderr about an option that has no effect."""
    print(f"crowdnav {command}: note: {message}", file=sys.stderr)


def _fetch(args) -> int:
    home = get_data_home(args.data_home)
    if home.exists() and not home.is_dir():
        raise UsageError(f"--data-home {home} is a file, not a folder")
    fetch._resolve(args.names)  # an unknown (misspelt) name is an error, not nothing
    if args.check:
        if args.force:
            _note("fetch", "--force is ignored: --check only verifies what is there")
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


def _train(args) -> int:
    manifest.current_commit()  # the code this command loaded, before the checkout moves on
    if args.pin and args.out:
        raise UsageError("--pin copies into models/ what was trained into the model cache; "
                         "it takes no --out")
    out = Path(args.out) if args.out else manifest.trained_dir()
    check_writable_dir(out, "--out")  # now, not after hours of training
    if args.pin:
        check_writable_dir(manifest.default_models_dir(), "--pin")
    if args.resume_anyway:  # seen by the seeds' worker processes too
        os.environ[cache.RESUME_ANYWAY] = "1"

    if args.name == "behavior-cnn":
        given = [f"--{k.replace('_', '-')}" for k in ("seeds", "backend", "scheduler")
                 if getattr(args, k) is not None]
        if given or args.n_jobs != 1:
            raise UsageError(f"{', '.join(given) or '--n-jobs'} applies to the RL robots only, "
                             "not to behavior-cnn (its protocols train one after the other)")
        protocols = args.protocol or list(cnn_training.PROTOCOLS)
        caps = {} if args.max_hours is None else {"max_hours": args.max_hours}
        for protocol in protocols:
            config = cnn_training.BehaviorCNNTraining(
                protocol=protocol, seed=0 if args.seed is None else args.seed, **caps)
            try:
                item = cnn_training.train_behavior_cnn(config, args.data_home, out,
                                                       progress=not args.quiet,
                                                       force=args.force)
            except KeyboardInterrupt:
                print(f"crowdnav train: interrupted; {config.name}'s last finished epoch is "
                      "saved in the model cache: run the same command to resume",
                      file=sys.stderr)
                return 130
            print(_trained_line(config.name, item))
            _pinned(args, out, [config.name])
        return 0
    given = [f"--{k}" for k in ("protocol", "seed") if getattr(args, k) is not None]
    if given:
        raise UsageError(f"{', '.join(given)} applies to behavior-cnn only, not to "
                         f"{args.name} (whose seeds are --seeds)")
    seeds = args.seeds or [0, 1, 2]
    try:
        items = ppo.train_seeds(seeds, data_home=args.data_home, out_dir=out,
                                          max_hours=args.max_hours, n_jobs=args.n_jobs,
                                          progress=not args.quiet, robot=args.name,
                                          backend=args.backend, scheduler=args.scheduler,
                                          force=args.force)
    except KeyboardInterrupt:
        print("crowdnav train: interrupted; each seed's last validation is saved in the model "
              "cache: run the same command to resume", file=sys.stderr)
        return 130
    for name, item in items.items():
        print(_trained_line(name, item))
    _pinned(args, out, list(items))
    return 0


def _pinned(args, out: Path, names: list) -> None:
    """``--pin``: copy the models just trained into the model cache into models/."""
    if not args.pin:
        return
    target = manifest.pin(names, out, force=args.force)
    print(f"pinned {', '.join(names)} into {target.parent} (commit models/ with git)")


def _trained_line(name: str, item: dict) -> str:
    stopped = item["stopped"]
    where = f"epoch {stopped['epoch']}" if "epoch" in stopped else \
        f"{stopped['episodes']} episodes"
    state = "converged" if stopped["converged"] else f"NOT converged ({stopped['reason']})"
    return (f"{name}: {state} at {where}, "
            f"{item['processor_seconds'] / 60:.1f} processor-min; wrote {item['file']}")


def _reproduce(args) -> int:
    try:
        results = reproduce.run(
            only=args.only,
            smoke=args.smoke,
            seed=args.seed,
            n_jobs=args.n_jobs,
            output_dir=args.output,
            figures_dir=args.figures,
            html_dir=args.html,
            data_home=args.data_home,
            fetch_missing=not args.no_fetch,
            backend=args.backend,
            scheduler=args.scheduler,
            extra=args.extra,
            retrain=args.retrain,
        )
    except reproduce.NotebookFailed as err:
        print(f"crowdnav reproduce: {err}", file=sys.stderr)
        return 1
    total = sum(r.seconds for r in results)
    print(f"done: {reproduce.plural(len(results), 'notebook', 'notebooks')} in {total:.0f} s")
    return 0


def _evaluate(args) -> int:
    if args.policy not in ("dstar", "sacadrl", *RL_ROBOTS) and ":" not in args.policy:
        raise ValueError(f"unknown policy {args.policy!r}; known: dstar, sacadrl, "
                         f"{', '.join(RL_ROBOTS)}, or module:ClassName")
    if args.policy != "dstar":
        # These shape D* Lite only; silently ignoring them would report a run
        # the user did not ask for.
        given = [f"--{k}" for k in ("predictor", "horizon", "radius")
                 if getattr(args, k) is not None]
        if given:
            verb = "applies" if len(given) == 1 else "apply"
            raise UsageError(f"{', '.join(given)} {verb} only to --policy dstar, "
                             f"not to --policy {args.policy}")
    args.predictor = "perfect" if args.predictor is None else args.predictor
    args.horizon = 5 if args.horizon is None else args.horizon
    if not 1 <= args.horizon <= 5:
        raise UsageError(f"--horizon must be 1..5 (steps of prediction), got {args.horizon}")
    if args.n == 0 and args.episodes == "held-out":
        raise UsageError("--n must be at least 1 for held-out episodes (0 means all only for "
                         "--episodes authors)")
    if args.model and not (args.policy in RL_ROBOTS or (
            args.policy == "dstar" and args.predictor in ("random-forest", "behavior-cnn"))):
        what = f"--predictor {args.predictor}" if args.policy == "dstar" else \
            f"--policy {args.policy}"
        _note("evaluate", f"--model is ignored: {what} loads no model (only --predictor "
              "random-forest, behavior-cnn and the RL robots' --policy do)")
    if args.episodes not in ("held-out", "authors") and args.n != 1000:
        _note("evaluate", "--n is ignored: an episode file is run whole")
    if args.out:  # now, not after the whole evaluation
        check_writable_file(args.out, "--out")
    if args.trust_model:
        if not args.model:
            raise UsageError("--trust-model trusts the file --model names; give --model")
        cache.trust_file(args.model)  # this process only: a joblib file from elsewhere
    config = parallel.use(args.backend, args.scheduler)
    scene = experiment.load_scene(args.data_home)
    if not args.no_verify:  # the pinned data, checked where it is used
        used = (["paper-episodes"] if args.episodes == "authors" else []) + (
            ["cadrl_ros"] if args.policy in ("sacadrl", "grid-sacadrl") else [])
        fetch.verify_used(used, args.data_home, annotations=scene.trajectories.digest)
    episodes = experiment.episodes_by_name(args.episodes, scene, args.n, args.seed, args.data_home,
                                           progress=not args.quiet)
    if ":" in args.policy:
        policy = experiment.load_extension(args.policy)
        if not isinstance(policy, Policy):
            raise ValueError(f"{args.policy} is a predictor, not a policy; pass it as --predictor")
    elif args.policy == "sacadrl":
        # Imported here: it loads torch (seconds), which no other command needs.
        from crowdnav.policies.cadrl import SACADRLPolicy

        policy = SACADRLPolicy(data_home=args.data_home)
    elif args.policy == "residual-rf":
        policy = _residual_robot(args)
    elif args.policy in RL_ROBOTS:
        robot = ppo.ROBOTS[args.policy].code
        # The pinned lowest seed's preferred run (sha256 checked), or weights of the
        # user's; those of another format are refused, not run under this name.
        path = Path(args.model) if args.model else manifest.verify_file(
            _lowest_seed(pinned.robot_seeds(args.policy), args.policy))
        policy = models.load_model(robot.POLICY.load, path, robot.POLICY.name, "04",
                                   given=bool(args.model))
    else:
        predictor = experiment.make_predictor(args.predictor, scene, args.data_home,
                                              Path(args.model) if args.model else None,
                                              args.radius)
        policy = DStarLitePolicy(predictor, horizon=args.horizon)
    with config:
        records = evaluate(policy, scene, episodes, n_jobs=args.n_jobs, seed=args.seed,
                           progress=not args.quiet)
    horizon = f" (horizon {args.horizon})" if args.policy == "dstar" else ""
    print(f"{policy.name}{horizon} on {episodes}")
    print(summary_line(summarise(records)))
    if args.out:
        with atomic_write(args.out) as tmp:
            records.to_csv(tmp, index=False)
        print(f"records: {args.out}")
    return 0


def _residual_robot(args):
    """The residual robot over D* Lite + RandomForest: ``--model``'s weights or the
    lowest pinned seed's (sha256 checked), seeing the time split's forest."""
    # Imported here: torch (seconds to import), which no other command needs.
    from crowdnav.training.forecasts import load_robot

    if args.model:
        path = Path(args.model)
    else:
        path = manifest.verify_file(_lowest_seed(pinned.residual_seeds(), "residual-rf"))
    return models.load_model(lambda p: load_robot(p, args.data_home), path, "residual-rf", "04",
                             given=bool(args.model))


def _lowest_seed(seeds: dict, robot: str) -> str:
    """The MANIFEST name of the lowest pinned seed of ``seeds`` (seed -> name)."""
    if not seeds:
        raise manifest.ModelFileError(
            f"models/MANIFEST lists no {robot} robot: train it with `python -m "
            f"crowdnav.training.screen {robot} --rule --out models/`")
    return seeds[min(seeds)]


RL_ROBOTS = ("grid-sacadrl", "ego-grid", "residual-rf")
"""The RL robots ``--policy`` names, pinned in ``models/``."""


def _add_backend(parser) -> None:
    parser.add_argument("--backend", choices=BACKENDS, default=None,
                        help="where parallel episodes run: loky (local processes, the "
                        "default) or dask (a Dask cluster, with --scheduler)")
    parser.add_argument("--scheduler", help="the Dask scheduler's address, e.g. "
                        "tcp://10.0.0.1:8786")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="crowdnav",
        description="Reproduce 'A comparative evaluation of machine learning methods for "
        "robot navigation through human crowds'.",
    )
    data_help = "data home (default: $CROWDNAV_DATA, else data/)"
    parser.add_argument("--data-home", help=data_help)
    trace_help = "on an error, the whole stack, not one line"
    parser.add_argument("--traceback", action="store_true", help=trace_help)
    # Also after the subcommand (`crowdnav reproduce --data-home X`); SUPPRESS
    # keeps a subcommand that was not given the option from resetting it.
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--data-home", default=argparse.SUPPRESS, help=data_help)
    common.add_argument("--traceback", action="store_true", default=argparse.SUPPRESS,
                        help=trace_help)
    sub = parser.add_subparsers(dest="command", required=True)

    f = sub.add_parser("fetch", parents=[common], help="download and verify the pinned data sets")
    f.add_argument("names", nargs="*",
                   help="grand-central, cadrl_ros, paper-episodes (default: all)")
    f.add_argument("--force", action="store_true",
                   help="replace a data set folder that fails verification")
    f.add_argument("--check", action="store_true", help="only verify what is there")
    f.add_argument("--quiet", action="store_true", help="no progress output")
    f.set_defaults(func=_fetch)

    t = sub.add_parser("train", parents=[common],
                       help="train a learned model to its stopping rule (into the model "
                       "cache; --out models/ or --pin to replace the pinned models)")
    t.add_argument("name", choices=["behavior-cnn", "grid-sacadrl", "ego-grid"],
                   help="behavior-cnn (both protocols), grid-sacadrl (the paper's RL robot), "
                   "ego-grid (an RL robot over the occupancy grid, not in the paper)")
    t.add_argument("--protocol", nargs="+", choices=["random split", "time split"],
                   help="behavior-cnn: which protocols (default both)")
    t.add_argument("--seed", type=int, help="behavior-cnn: the seed (default 0)")
    t.add_argument("--seeds", type=int, nargs="+", help="RL robots: seeds (default 0 1 2)")
    t.add_argument("--n-jobs", type=int, default=1,
                   help="RL robots: seeds trained side by side, one process each")
    t.add_argument("--max-hours", type=_hours,
                   help="the cap, in processor hours per model (default: the training's)")
    t.add_argument("--out", help="where the weights, logs and MANIFEST go (default: trained/ "
                   "in the model cache; give models/ to replace the pinned models)")
    t.add_argument("--pin", action="store_true", help="then copy the trained models (weights, "
                   "logs, MANIFEST entries) from the model cache into models/")
    t.add_argument("--force", action="store_true", help="replace a converged model of the "
                   "target folder with one that is not converged (refused otherwise)")
    t.add_argument("--resume-anyway", action="store_true", help="resume a checkpoint written "
                   "by other crowdnav code (by default training then starts afresh)")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_backend(t)
    t.set_defaults(func=_train)

    r = sub.add_parser("reproduce", parents=[common],
                       help="run the notebooks end to end with papermill")
    r.add_argument("--smoke", action="store_true", help="the fast configuration (minutes)")
    r.add_argument("--only", nargs="+", metavar="NN", help="notebook prefixes, e.g. 01 03")
    r.add_argument("--seed", type=_count, default=0)
    r.add_argument("--n-jobs", type=_jobs, default=os.cpu_count() or 1,
                   help="parallel workers where a notebook uses them (default: all cores)")
    r.add_argument("--output", help="folder for executed notebooks (default build/notebooks)")
    r.add_argument("--figures", help="folder for figures and tables (default figures/, "
                   "or build/smoke/figures with --smoke)")
    r.add_argument("--html", help="folder for the HTML copies of the executed notebooks "
                   "(default build/html, or build/smoke/html with --smoke)")
    r.add_argument("--no-fetch", action="store_true",
                   help="run on the data home as it is: neither fetch nor verify")
    r.add_argument("--retrain", action="store_true",
                   help="train Behavior-CNN and Grid-SA-CADRL again at the run's budget (into "
                   "the model cache) instead of loading the pinned models of models/")
    r.add_argument("--extra", nargs="+", metavar="MODULE:CLASS", default=[],
                   help="predictors or policies of your own, added to notebook 05's tables")
    _add_backend(r)
    r.set_defaults(func=_reproduce)

    e = sub.add_parser("evaluate", parents=[common],
                       help="run a policy over an episode set and summarise it")
    e.add_argument("--policy", default="dstar",
                   help="dstar: D* Lite with --predictor; sacadrl: the cadrl_ros "
                   "GA3C-CADRL checkpoint (the paper's 'SA-CADRL'); grid-sacadrl: its "
                   "trained grid variant; ego-grid: the RL robot beyond the paper; "
                   "residual-rf: PPO's corrections to D* Lite + RandomForest (these three: "
                   "the lowest pinned seed of models/); or module:ClassName, a Policy of "
                   "your own")
    e.add_argument("--predictor",
                   help=f"{', '.join(PREDICTORS)}, or module:ClassName, a Predictor of your own "
                   "(default perfect; --policy dstar only)")
    e.add_argument("--horizon", type=int, help="steps of prediction used (1..5, default 5)")
    e.add_argument("--radius", type=int, help="Baseline block radius (default 1)")
    e.add_argument("--model", help="a saved model for --predictor random-forest or "
                   "behavior-cnn, or --policy grid-sacadrl, ego-grid or residual-rf (default: "
                   "notebook 03's forest, the pinned models of models/)")
    e.add_argument("--trust-model", action="store_true", help="load a --model joblib file "
                   "(a random forest) that neither this machine wrote nor models/MANIFEST "
                   "lists: loading it runs any code it holds, so only for a file you trust")
    e.add_argument("--episodes", default="held-out",
                   help="'held-out' (generated in the test window), 'authors', or a CSV file")
    e.add_argument("--n", type=_count, default=1000, help="episodes (held-out: generated; "
                   "authors: the first n, 0 for all)")
    e.add_argument("--seed", type=_count, default=0)
    e.add_argument("--n-jobs", type=_jobs, default=1)
    e.add_argument("--out", help="write the per-episode records as CSV")
    e.add_argument("--no-verify", action="store_true",
                   help="run on the data home as it is: do not check the pinned digests")
    e.add_argument("--quiet", action="store_true")
    _add_backend(e)
    e.set_defaults(func=_evaluate)
    _add_book(sub)
    return parser


def _book(args) -> int:
    site = book.build(args.notebooks, args.output, quiet=not args.verbose)
    print(f"the book: {site / 'index.html'} (opens offline: python -m webbrowser "
          f"{site / 'index.html'})")
    return 0


def _add_book(sub) -> None:
    b = sub.add_parser("book", help="build the executed notebooks, glossary and exercises "
                       "into one offline site (Jupyter Book)")
    b.add_argument("--notebooks", help="folder of executed notebooks (default docs/notebooks, "
                   "the full run; e.g. build/smoke/notebooks after a smoke run)")
    b.add_argument("--output", help="folder for the site (default build/book)")
    b.add_argument("--verbose", action="store_true", help="print Sphinx's log")
    b.set_defaults(func=_book)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, a CI runner) turned into an exception, so that
    ``finally`` blocks run and a run's background jobs end with it.  A
    KeyboardInterrupt, so that everything that cleans up after Ctrl-C (joblib,
    papermill's kernels) cleans up after it too."""


def _terminate(signum, frame):
    reproduce.stop_kernels()
    raise Terminated(signum)


def _os_error(err: OSError) -> str:
    """An operating system's refusal as one line naming the file."""
    names = [str(n) for n in (err.filename, err.filename2) if n is not None]
    what = err.strerror or str(err)
    return f"{' -> '.join(names)}: {what}" if names else what


def _interrupt(signum, frame):
    reproduce.stop_kernels()
    raise KeyboardInterrupt


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    previous = {}
    handlers = {getattr(signal, "SIGTERM", None): _terminate, signal.SIGINT: _interrupt,
                getattr(signal, "SIGHUP", None): _terminate}  # a closed terminal, as SIGTERM
    for signum, handler in handlers.items():
        if signum is None or signal.getsignal(signum) is signal.SIG_IGN:
            continue  # no SIGTERM here, or a caller (nohup, a shell's &) ignores it
        try:
            previous[signum] = signal.signal(signum, handler)
        except ValueError:  # not the main thread: leave signals to the caller
            break
    try:
        return args.func(args)
    except (DataError, ValueError, FileNotFoundError, ConnectionError, ExtensionError) as err:
        if getattr(args, "traceback", False):
            raise
        print(f"crowdnav {args.command}: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # a full disk, a read-only folder, a loop of links
        print(f"crowdnav {args.command}: {_os_error(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        # asyncio would log the notebook's cancelled cell at exit, a traceback
        # after the line that says what happened.
        logging.getLogger("asyncio").setLevel(logging.CRITICAL)
        if isinstance(err, Terminated):
            signum = signal.Signals(err.args[0] if err.args else signal.SIGTERM)
            print(f"crowdnav {args.command}: stopped ({signum.name})", file=sys.stderr)
            return 128 + signum
        print(f"crowdnav {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


if __name__ == "__main__":
    sys.exit(main())
