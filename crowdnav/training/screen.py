"""Screening runs of the RL designs that see forecasts: one seed each, to a step cap.

``python -m crowdnav.training.screen DESIGN [--seed S] [--max-steps N]`` trains
one design of :data:`DESIGNS` with :func:`crowdnav.training.ppo.train_seed`
into the model cache, or ``--out DIR`` (weights, log, MANIFEST entry).  The
stopping rule (:mod:`crowdnav.training.stopping`) is held off (its floor of
steps is above the cap), so every screened design sees the same number of
environment steps and is stopped by the cap, reported as not converged; the
best checkpoint on the dense validation set is the one kept.

``--rule`` trains the design to the paired stopping rule instead (its floor
of 2 M steps, :class:`~crowdnav.training.stopping.PairedStop`), with
``--max-steps`` as the cap above it; the model is named ``..._rule_seedS``,
and its log records at every validation what the rule decided and why.

The PPO settings are those the field runs (Schulman et al. 2017's defaults as
stable-baselines3 and CrowdNav++ use them): 16 environments x 256 steps per
rollout, clip 0.2, 10 epochs of mini-batches of 512, the learning rate
falling linearly from 3e-4 to 3e-5 over the run, advantages normalised per
mini-batch.  Observations are in ``[-1, 1]`` already: no running
normalisation.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

from crowdnav.frontier import COLLISION_WEIGHTS
from crowdnav.policies.grid_cadrl import PPOSettings
from crowdnav.training import ppo
from crowdnav.training.stopping import PairedStop

__all__ = ["DESIGNS", "FIELD_PPO", "Design", "config", "main"]

SCREEN_STEPS = 2_000_000

FIELD_PPO = PPOSettings(n_envs=16, n_steps=256, batch_size=512, n_epochs=10, clip=0.2,
                        lr=3e-4, lr_final=3e-5, lr_decay_steps=SCREEN_STEPS)
"""The PPO settings of the screening runs (module docstring)."""


@dataclass(frozen=True)
class Design:
    """One screened design: the robot (its observation) and its PPO settings."""

    name: str
    robot: str
    warm_start: str | None = None
    caused: float | None = None
    """The caused-collision weight of the reward (None: the default, -0.5)."""
    ppo: PPOSettings = FIELD_PPO


DESIGNS = {d.name: d for d in (
    Design("ego-grid", "ego-grid"),
    Design("grid-sacadrl", "grid-sacadrl"),
    Design("ego-forecast-cv", "ego-forecast-cv"),
    Design("ego-forecast-rf", "ego-forecast-rf"),
    Design("residual-cv", "residual-cv"),
    Design("residual-rf", "residual-rf"),
    Design("ego-forecast-rf-bc", "ego-forecast-rf", warm_start="bc"),
    Design("ego-forecast-cv-bc", "ego-forecast-cv", warm_start="bc"),
    *(Design(f"residual-rf-caused{abs(w):g}", "residual-rf", caused=w)
      for w in COLLISION_WEIGHTS if w != -0.5),
)}
"""The designs screened: the two robots pinned before (the ego-grid robot, which
sees no forecast, and Grid-SA-CADRL), here under the field's PPO settings; the
forecast robots from their priors, and from a
behaviour-cloned warm start (:mod:`crowdnav.training.imitation`); and the
frontier's collision weights (:data:`crowdnav.frontier.COLLISION_WEIGHTS`)."""


VALIDATE_EVERY = 2500
"""Training episodes between two validations (about 70,000 steps)."""


def config(design: str, seed: int = 0, max_steps: int = SCREEN_STEPS, rule: bool = False,
           validate_every: int = VALIDATE_EVERY, **overrides) -> ppo.PPOTraining:
    """The training of one design: screened (to the step cap, the rule held
    off), or with ``rule`` to the paired stopping rule, ``max_steps`` its cap."""
    d = DESIGNS[design]
    # A run stops at the end of the environment step that reaches the cap, so
    # it may pass the cap by up to one step of every environment: the held-off
    # floor lies beyond that, or the rule could fire on a screening run's last row.
    held_off = PairedStop(min_steps=int(max_steps) + d.ppo.n_envs)
    stopping = PairedStop() if rule else held_off
    if rule and max_steps < stopping.min_steps:
        raise ValueError(f"--max-steps {max_steps} is below the stopping rule's floor of "
                         f"{stopping.min_steps} steps: the rule could never fire")
    settings = dataclasses.replace(d.ppo, lr_decay_steps=max_steps)
    if d.caused is not None:
        settings = settings.with_reward(caused=d.caused)
    return ppo.PPOTraining(**{
        "seed": seed, "robot": d.robot, "ppo": settings, "validate_every": validate_every,
        "stopping": stopping, "max_episodes": 10**9,
        "paper_budget": None,
        "max_steps": int(max_steps), "warm_start": d.warm_start,
        "label": ("rule" if rule else "screen") + ("_bc" if d.warm_start else "")
                 + ("" if d.caused is None else f"_caused{abs(d.caused):g}"), **overrides})


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m crowdnav.training.screen",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("design", choices=sorted(DESIGNS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-steps", type=int, default=SCREEN_STEPS)
    parser.add_argument("--validate-every", type=int, default=VALIDATE_EVERY,
                        help="training episodes between two validations on the dense set "
                        f"(default {VALIDATE_EVERY}; for the residual robot each costs about "
                        "half a processor-minute)")
    parser.add_argument("--rule", action="store_true",
                        help="train to the paired stopping rule, --max-steps its cap")
    parser.add_argument("--out", default=None, help="models folder (default: the model cache's, "
                        "crowdnav.training.manifest.trained_dir)")
    args = parser.parse_args(argv)
    command = (f"python -m crowdnav.training.screen {args.design} --seed {args.seed} "
               f"--max-steps {args.max_steps}" + (" --rule" if args.rule else "")
               + (f" --validate-every {args.validate_every}"
                  if args.validate_every != VALIDATE_EVERY else ""))
    items = ppo.train_seed(config(args.design, args.seed, args.max_steps, args.rule,
                                  args.validate_every),
                           out_dir=args.out,
                           progress=False, command=command)
    for name, item in items.items():
        print(name, item["stopped"], item["validation"])


if __name__ == "__main__":
    main()
