"""Helpers shared by test modules (imported as ``tests.helpers``)."""

import pandas as pd


def fake_grid_sacadrl_training(monkeypatch, log: dict) -> list:
    """Replace Grid-SA-CADRL's PPO training by untrained policies with the metadata a
    training gives them and the log ``log``: it stands in for minutes of PPO where
    what matters is what is saved, loaded and checked.  Returns the list of the
    episode budgets it was asked to train, in order."""
    from crowdnav.policies import grid_cadrl  # torch: imported only by the tests that need it
    from crowdnav.policies.cadrl import GA3CNetwork

    trained = []

    def fake_training(scene, training, prefix, n_episodes, snapshots, seed, **kwargs):
        trained.append(n_episodes)
        policies = {}
        for n in (*snapshots, n_episodes):
            policies[n] = grid_cadrl.GridSACADRLPolicy(grid_cadrl.GridNetwork(GA3CNetwork()))
            policies[n].metadata = {"seed": seed, "episodes_seed": seed + 1,
                                    "validation_seed": seed + 2,
                                    "format": grid_cadrl.MODEL_FORMAT,
                                    "algorithm": "PPO (stable-baselines3)", "n_episodes": n,
                                    **kwargs["settings"].metadata()}
        return policies, pd.DataFrame({"episodes": [n_episodes], **log})

    monkeypatch.setattr(grid_cadrl, "train_grid_sacadrl", fake_training)
    return trained


def tiny_grid_settings() -> dict:
    """Grid-SA-CADRL's training settings at their smallest (seconds, not hours):
    two environments of 16 steps, a pool of 12 episodes, the paired stopping
    rule with 200 resamples."""
    from crowdnav.policies.grid_cadrl import PPOSettings
    from crowdnav.training.stopping import PairedStop
    from crowdnav.training.validation import DenseValidation

    return dict(ppo=PPOSettings(n_envs=2, n_steps=16, batch_size=16, n_epochs=1, step_cap=20),
                n_pool=12, n_validation=4, validate_every=4, paper_budget=4, seed=1,
                dense=DenseValidation(n=6, step_cap=20),
                stopping=PairedStop(min_steps=100, n_resamples=200))


def refused(argv, capsys, status=2):
    """Run the command ``crowdnav ARGV``; return its stderr's last line, asserting
    the exit status and that no traceback was printed."""
    from crowdnav import cli

    try:
        code = cli.main(argv)
    except SystemExit as exit_:  # argparse's own usage errors
        code = exit_.code
    err = capsys.readouterr().err.strip()
    assert code == status, err
    assert "Traceback" not in err, err
    return err.splitlines()[-1]
