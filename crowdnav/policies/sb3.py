"""stable-baselines3 plumbing shared by the RL robots (Grid-SA-CADRL, ego-grid).

Each robot module builds its PPO model with :func:`make_vec_env` and
:func:`make_model`, around a :class:`gymnasium.Wrapper` of
:class:`~crowdnav.env.CrowdNavEnv` that turns the simulator into what its
network sees and does; :func:`tally` counts, for a training log, the
collisions the robot caused and suffered.
"""

from __future__ import annotations

from crowdnav.env import CrowdNavEnv

__all__ = ["make_model", "make_vec_env", "renamed", "tally"]


def renamed(info: dict) -> dict:
    """``info`` with ``episode`` as ``episode_index``: stable-baselines3 reads
    ``info["episode"]`` as its Monitor's episode statistics."""
    info = dict(info)
    info["episode_index"] = info.pop("episode")
    return info


def make_vec_env(scene, episodes, settings, wrap, seed: int):
    """``settings.n_envs`` copies of ``CrowdNavEnv`` on ``episodes``, each wrapped by
    ``wrap(env)``, stepped in one process and seeded with ``seed``.

    ``settings`` is a :class:`~crowdnav.policies.grid_cadrl.PPOSettings` (the
    reward and step cap are read from it)."""
    # stable-baselines3 imports torch (seconds): only for training.
    from stable_baselines3.common.vec_env import DummyVecEnv

    if episodes.walkable_for(scene) is not scene.walkable:
        raise ValueError("train on walled episodes (open_grid=False)")
    weights = dict(settings.reward)

    def build():
        env = CrowdNavEnv(scene, episodes, n_observed=1, step_cap=settings.step_cap,
                          reward_goal=weights["goal"], reward_caused=weights["caused"],
                          reward_suffered=weights["suffered"], reward_step=weights["step"])
        return wrap(env)

    vec = DummyVecEnv([build] * int(settings.n_envs))
    vec.seed(seed)
    return vec


def make_model(policy_class, vec, settings, seed: int):
    """stable-baselines3's PPO (Schulman et al. 2017) with ``settings``' schedule,
    on the CPU, with a logger that writes nothing (the default one makes a new
    ``SB3-<time>`` folder under the temporary directory on every run)."""
    # stable-baselines3 imports torch (seconds): only for training.
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    model = PPO(policy_class, vec, learning_rate=settings.lr, n_steps=settings.n_steps,
                batch_size=settings.rollout_batch, n_epochs=settings.n_epochs,
                gamma=settings.gamma, gae_lambda=settings.lam, clip_range=settings.clip,
                ent_coef=settings.entropy, seed=seed, device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    if getattr(settings, "lr_decay_steps", 0):
        # stable-baselines3 schedules by the progress of one learn() call; the
        # trainer calls learn() once per segment, so decay by the steps taken.
        model.lr_schedule = lambda _: settings.learning_rate(model.num_timesteps)
    return model


def tally(infos, dones) -> tuple[int, int, int]:
    """Collisions the robot caused (SP, MRP, swaps) and suffered (SR, held), and
    episodes finished, over one vectorised step's ``infos`` and ``dones``."""
    caused = suffered = finished = 0
    for info, done in zip(infos, dones):
        c = info["step_collisions"]
        caused += c["SP"] + c["MRP"] + c["swaps"]
        suffered += c["SR"] + c["held"]
        finished += bool(done)
    return caused, suffered, finished
