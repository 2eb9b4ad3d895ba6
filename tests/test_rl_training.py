"""The forecast robots' training: out-of-fold blocks, the imitation warm start, and
PPO settings that leave the pinned robots' keys as they were."""

import dataclasses
import functools
import json

import numpy as np
import pandas as pd
import pytest

from crowdnav import pinned
from crowdnav.evaluate import evaluate
from crowdnav.frontier import planner_points
from crowdnav.plotting import style
from crowdnav.plotting.training import frontier
from crowdnav.policies import DStarLitePolicy
from crowdnav.policies.ego_grid import EgoGridNetwork
from crowdnav.policies.ego_vec import EgoVecEnv
from crowdnav.policies.forecast_grid import FORECAST_CHANNELS
from crowdnav.policies.grid_cadrl import PPOSettings
from crowdnav.predictors import ConstantVelocity
from crowdnav.predictors.precomputed import precompute, steps_for
from crowdnav.sim import EpisodeSet, Scene, Simulator
from crowdnav.training import forecast_robots, manifest, ppo, screen
from crowdnav.training.forecasts import load_robot, outside_block
from crowdnav.training.imitation import Cloning, behaviour_clone, demonstrations
from crowdnav.training.validation import DenseValidation


@pytest.fixture(scope="module")
def scene(grand_central):
    return Scene(grand_central)


def test_out_of_fold_forests_never_see_their_block(grand_central):
    lo, hi = 1000, 2000
    kept = grand_central.subset(np.flatnonzero(outside_block(grand_central, lo, hi)))
    steps = kept.step
    assert len(kept) > 0 and not ((steps >= lo) & (steps < hi)).any()
    # Everyone who never enters the block is kept.
    inside = (grand_central.step >= lo) & (grand_central.step < hi)
    touching = np.unique(grand_central.row_trajectory[inside])
    assert len(kept) == len(grand_central) - len(touching)


def test_demonstrations_are_the_planners_moves_and_cloning_learns_them(scene):
    pool = EpisodeSet.generate(scene, 20, seed=2, window=(3000, 3300))
    settings = PPOSettings(step_cap=40)
    table = precompute(ConstantVelocity(), scene, steps_for(pool, scene, 40))
    cloning = Cloning(n_steps=1200, n_envs=4, epochs=3, batch_size=64, lr=3e-3)
    windows, moves = demonstrations(scene, pool, table, settings, cloning, FORECAST_CHANNELS)
    assert windows.shape == (1200, FORECAST_CHANNELS, 11, 11) and len(moves) == 1200
    # The first moves of the first robot are D* Lite's own on the episode it drew.
    env = EgoVecEnv(scene, pool, 4, 40, None, settings.progress_term(), forecasts=table,
                    planners=lambda: DStarLitePolicy(table), seed=0)
    env.reset()
    episode = pool[int(env.episode_index[0])]
    planner = DStarLitePolicy(table)
    sim = Simulator(scene, episode, scene.walkable, 40)
    planner.reset(scene, episode, scene.walkable)
    for k in range(5):
        action = planner.act(sim.state())
        assert moves[4 * k] == action
        sim.step(action)
    network = EgoGridNetwork(channels=FORECAST_CHANNELS)
    log = behaviour_clone(network, windows, moves, cloning)
    assert log[-1]["loss"] < log[0]["loss"] and log[-1]["agreement"] > 0.8


def test_new_settings_leave_the_pinned_keys_alone():
    # Fields added for the forecast robots are recorded only away from their defaults.
    assert "lr_decay_steps" not in PPOSettings().metadata()
    config = ppo.default_config("ego-grid")
    assert not {"max_steps", "label", "warm_start"} & set(config.key())
    assert "lr_decay_steps" not in config.key()["ppo"]
    # The shaping's form changed the reward of every robot trained since: it is
    # always in the key, so no new run resumes a checkpoint of the old form.
    assert "shaping_form" not in PPOSettings._SINCE
    assert config.key()["ppo"]["shaping_form"] == "potential"
    field = screen.config("residual-rf", max_steps=1000)
    assert field.ppo.metadata()["lr_decay_steps"] == 1000
    # A screening run is stopped by its step cap, never by the stopping rule:
    # not even on its last row, which may pass the cap by one step of each
    # environment (5000 steps of 16 environments end at 5008).
    assert field.stopping.min_steps >= field.max_steps + field.ppo.n_envs
    assert screen.config("grid-sacadrl", max_steps=5000).stopping.min_steps > 5008
    assert field.name == "residual_rf_screen_seed0"
    # Under the rule, the rule's own floor applies and the cap sits above it.
    ruled = screen.config("residual-rf", seed=1, max_steps=2_150_000, rule=True)
    assert ruled.stopping.min_steps == 2_000_000 < ruled.max_steps
    assert ruled.name == "residual_rf_rule_seed1"
    assert ruled.key() != screen.config("residual-rf", seed=1, max_steps=2_150_000).key()
    with pytest.raises(ValueError, match="floor"):
        screen.config("residual-rf", max_steps=1000, rule=True)
    sparse = screen.config("residual-rf", seed=1, max_steps=2_000_000, rule=True,
                           validate_every=10_000)
    assert sparse.validate_every == 10_000 and sparse.key() != ruled.key()


def test_learning_rate_falls_linearly_to_its_floor():
    settings = PPOSettings(lr=3e-4, lr_final=3e-5, lr_decay_steps=1000)
    assert settings.learning_rate(0) == pytest.approx(3e-4)
    assert settings.learning_rate(500) == pytest.approx(1.65e-4)
    assert settings.learning_rate(5000) == pytest.approx(3e-5)
    assert PPOSettings(lr=1e-4).learning_rate(10**6) == 1e-4


def test_warm_start_needs_a_forecast_robot():
    with pytest.raises(ValueError, match="warm start"):
        ppo.PPOTraining(robot="ego-grid", warm_start="bc")
    with pytest.raises(ValueError, match="warm_start"):
        ppo.PPOTraining(robot="residual-cv", warm_start="dagger")


def test_planner_frontier_has_a_point_per_predictor_and_horizon(scene):
    episodes = EpisodeSet.generate(scene, 8, seed=5, window=(4000, 4300))
    points = planner_points(scene, episodes, {"none": None, "ConstantVelocity":
                                              ConstantVelocity()}, horizons=(1, 3, 5))
    assert list(points["predictor"]) == ["none", "ConstantVelocity", "ConstantVelocity",
                                         "ConstantVelocity"]
    assert list(points["horizon"].fillna(0)) == [0, 1, 3, 5]
    # Ignoring pedestrians never waits: its delay is the lowest.
    assert points["delay (%)"].iloc[0] == points["delay (%)"].min() == 0
    fig, ax = style.subplots()
    frontier(ax, points)
    # One curve per predictor with horizons; the point without one (ignoring pedestrians)
    # is drawn to scale or, far above the rest, written at the top edge with its value.
    curves = [line for line in ax.lines if line.get_label().startswith("D* Lite + ")]
    assert len(curves) == 1 and len(curves[0].get_xdata()) == 3
    top = ax.get_ylim()[1]
    blind = points[points["horizon"].isna()].iloc[0]
    assert blind["MRP"] <= top or any("off the axis" in t.get_text() for t in ax.texts)


def test_a_forecast_robot_trains_to_its_step_cap_from_a_clone(real_data_home, tmp_path,
                                                              monkeypatch):
    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "cache"))
    # A clone of a few hundred expert steps: the run, not the clone, is what is tested.
    monkeypatch.setattr(forecast_robots, "Cloning",
                        functools.partial(forecast_robots.Cloning, n_steps=256, epochs=1))
    settings = dataclasses.replace(screen.FIELD_PPO, n_envs=2, n_steps=64, batch_size=64,
                                   n_epochs=1)
    config = dataclasses.replace(screen.config("ego-forecast-cv-bc", max_steps=256),
                                 ppo=dataclasses.replace(settings, lr_decay_steps=256),
                                 n_validation=3, validate_every=4,
                                 dense=DenseValidation(n=4))
    items = ppo.train_seed(config, real_data_home, tmp_path / "models", progress=False,
                           command="python -m crowdnav.training.screen ego-forecast-cv-bc")
    (name, item), = items.items()
    assert name == "ego_forecast_cv_screen_bc_seed0"
    assert item["stopped"]["reason"] == "step cap" and not item["stopped"]["converged"]
    assert item["command"].startswith("python -m crowdnav.training.screen")
    assert item["warm_start"]["log"][0]["epoch"] == 1
    assert set(item["warm_start"]["prior validation"]) >= {"MRP", "delay (%)"}
    log = pd.read_csv(tmp_path / "models" / item["log"])
    assert log["timesteps"].iloc[-1] >= 256
    policy = load_robot(tmp_path / "models" / item["file"], real_data_home)
    assert policy.predictor.name == "ConstantVelocity"


FORECAST_ENTRIES = sorted(n for n, e in manifest.read_manifest().items()
                          if e["kind"] in ppo.FORECAST_ROBOTS)


@pytest.mark.parametrize("name", FORECAST_ENTRIES)
def test_committed_forecast_robot_drives_as_recorded(name, scene, real_data_home):
    # As tests/test_models.py checks the pinned robots: a few validation episodes and
    # the first logits, with the robot seeing its test-time predictor.
    item = manifest.read_manifest()[name]
    config = ppo.PPOTraining(robot=item["kind"], n_validation=item["settings"]["n_validation"],
                             validation_seed=item["settings"]["validation_seed"])
    sample = ppo.validation_episodes(scene, config, real_data_home, n=item["check"]["episodes"])
    policy = load_robot(manifest.verify_file(name), real_data_home)
    check = ppo.check_numbers(policy, scene, sample, item["settings"]["ppo"]["step_cap"])
    np.testing.assert_allclose(check["first_logits"], item["check"]["first_logits"],
                               atol=item["check"]["logits_atol"])
    assert check["steps"] == item["check"]["steps"]
    assert check["caused"] == item["check"]["caused"]


def test_paired_difference_of_a_robot_with_itself_is_zero(scene):
    from crowdnav.training.held_out import paired_difference

    episodes = EpisodeSet.generate(scene, 10, seed=5, window=(4000, 4300))
    records = evaluate(DStarLitePolicy(ConstantVelocity()), scene, episodes)
    blind = evaluate(DStarLitePolicy(None), scene, episodes)
    same = paired_difference(records, records, n_resamples=200)
    assert all(v == 0 for v in same.values())
    other = paired_difference(blind, records, n_resamples=200)
    # Ignoring pedestrians never waits: it is never slower than planning around them.
    assert other["delay (%) difference high"] <= 0


def test_residual_seeds_prefer_the_rule_over_the_screen_and_skip_other_designs(tmp_path):
    def entry(kind, seed, label):
        return {"kind": kind, "seed": seed, "settings": {"label": label}}

    models = {"residual_rf_screen_seed0": entry("residual-rf", 0, "screen"),
              "residual_rf_screen_caused1_seed0": entry("residual-rf", 0, "screen_caused1"),
              "residual_rf_screen_seed2": entry("residual-rf", 2, "screen"),
              "residual_rf_rule_seed2": entry("residual-rf", 2, "rule"),
              "residual_rf_rule_seed1": entry("residual-rf", 1, "rule"),
              "residual_cv_rule_seed1": entry("residual-cv", 1, "rule"),
              "ego_forecast_rf_rule_seed0": entry("ego-forecast-rf", 0, "rule")}
    (tmp_path / manifest.MANIFEST).write_text(json.dumps({"format": 2, "models": models}))
    assert pinned.residual_seeds(tmp_path) == {0: "residual_rf_screen_seed0",
                                               1: "residual_rf_rule_seed1",
                                               2: "residual_rf_rule_seed2"}
    assert pinned.residual_designs(tmp_path) == {"rule": [1, 2], "screen": [0, 2],
                                                 "screen_caused1": [0]}


def test_a_robot_trained_to_the_paired_rule_replaces_its_first_run_once_it_has_every_seed(
        tmp_path):
    """The seeds a table groups are trained alike: the run under the field's PPO
    settings replaces `crowdnav train`'s only when it has all its seeds, and then
    shows the paper-budget snapshots of the first run beside it."""
    import shutil

    entries = manifest.read_manifest()
    models = {}
    for name in ("ego_grid_seed0", "ego_grid_seed0_1000", "ego_grid_seed1",
                 "ego_grid_seed1_1000"):
        models[name] = entries[name]
        for key in ("file", "log"):
            shutil.copy(manifest.default_models_dir() / entries[name][key], tmp_path)

    def write():
        (tmp_path / manifest.MANIFEST).write_text(json.dumps({"format": 2, "models": models}))

    # Seed 1's run stands in for a rule run: the same weights and log, another name.
    models["ego_grid_rule_seed1"] = models["ego_grid_seed1"]
    write()
    assert pinned.robot_seeds("ego-grid", tmp_path) == {0: "ego_grid_seed0", 1: "ego_grid_seed1"}
    models["ego_grid_rule_seed0"] = models["ego_grid_seed0"]
    write()
    assert pinned.robot_seeds("ego-grid", tmp_path) == {0: "ego_grid_rule_seed0",
                                                        1: "ego_grid_rule_seed1"}
    robots = pinned.pinned_robots("ego-grid", tmp_path)
    rule, budget = robots.groups.values()
    assert [label.split(", seed ")[1] for label in rule + budget] == ["0", "1", "0", "1"]
    assert [robots.slugs[label] for label in rule] == ["Ego-grid-PPO-rule-seed0",
                                                       "Ego-grid-PPO-rule-seed1"]
    # Without `crowdnav train`'s run of a seed, no snapshot of it.
    del models["ego_grid_seed1"], models["ego_grid_seed1_1000"]
    write()
    assert len(pinned.pinned_robots("ego-grid", tmp_path).groups) == 2
    assert [label.split(", seed ")[1] for label in
            list(pinned.pinned_robots("ego-grid", tmp_path).groups.values())[1]] == ["0"]


def test_pinned_residual_robots_say_where_and_why_each_seed_stopped():
    robots = pinned.residual_robots(ConstantVelocity())
    names = pinned.residual_seeds()
    assert sorted(robots.logs) == sorted(names) and len(robots.policies) == len(names)
    for seed, stop in robots.stopped.items():
        item = manifest.read_manifest()[names[seed]]
        assert stop["steps"] == robots.logs[seed]["timesteps"].iloc[-1] >= 2_000_000
        assert stop["converged"] == item["stopped"]["converged"]
        assert stop["steps"] >= stop["kept at steps"]
        label = next(k for k in robots.policies if k.endswith(f"seed {seed}"))
        assert ("NOT converged" in label) != stop["converged"]
        # The label says where training stopped and which checkpoint was kept.
        assert f"stopped at {stop['steps'] / 1e6:.2f} M steps" in label
        assert f"kept its {stop['kept at steps'] / 1e6:.2f} M checkpoint" in label
        assert robots.policies[label].planner.predictor.name == "ConstantVelocity"


def test_cli_evaluates_the_pinned_residual_robot_as_the_library_does(real_data_home, tmp_path,
                                                                    capsys):
    from crowdnav import experiment
    from crowdnav.cli import main

    out = tmp_path / "records.csv"
    code = main(["evaluate", "--data-home", str(real_data_home), "--policy", "residual-rf",
                 "--n", "3", "--quiet", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert "Residual PPO over D* Lite + RandomForest" in capsys.readouterr().out
    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 3, seed=0, data_home=real_data_home)
    seeds = pinned.residual_seeds()
    robot = load_robot(manifest.verify_file(seeds[min(seeds)]), real_data_home)
    expected = evaluate(robot, scene, episodes)
    got = pd.read_csv(out)
    assert got["steps"].tolist() == expected["steps"].tolist()
    assert got["MRP"].tolist() == expected["MRP"].tolist()


def test_a_robot_against_the_planner_is_judged_by_the_paired_intervals(scene):
    from crowdnav.frontier import against_planner, goal_found

    episodes = EpisodeSet.generate(scene, 12, seed=5, window=(4000, 4300))
    planner = evaluate(DStarLitePolicy(ConstantVelocity()), scene, episodes)
    blind = evaluate(DStarLitePolicy(None), scene, episodes)
    table = against_planner({"itself": planner, "blind": blind}, planner, n_resamples=300)
    same = table.loc["itself"]
    # Against itself: no difference, so not fewer MRP, and the goal is not met.
    assert same["MRP difference"] == same["MRP low"] == same["MRP high"] == 0
    assert not same["fewer MRP"] and not same["goal met"] and same["no more delay shown"]
    other = table.loc["blind"]
    assert other["MRP"] == blind["MRP"].sum() and other["planner MRP"] == planner["MRP"].sum()
    assert other["MRP difference"] == blind["MRP"].sum() - planner["MRP"].sum()
    assert other["MRP low"] <= other["MRP difference"] <= other["MRP high"]
    # Ignoring pedestrians never waits: more delay is never shown against a planner that does.
    assert not other["more delay shown"]
    assert other["fewer MRP"] == (other["MRP high"] < 0)
    # The goal needs both halves shown: fewer MRP and a delay interval at or below zero
    # (one across zero only says the delays cannot be told apart).
    assert other["goal met"] == (other["fewer MRP"] and other["delay high"] <= 0)
    assert other["delay not told apart"] == (other["delay low"] <= 0 < other["delay high"])
    text = goal_found(table)
    assert " of 2" not in text  # the robots named, not counted
    assert ("so the goal is met" in text) == bool(table["goal met"].all())
    assert "itself: MRP +0 [+0, +0]" in text and "(the goal)" not in text


def test_relative_curves_start_at_the_untrained_robot_and_mark_stop_and_kept():
    from crowdnav.plotting.training import relative_curves

    log = pd.DataFrame({"timesteps": [0, 1_000_000, 2_000_000], "MRP": [200, 150, 160],
                        "SP": [10, 5, 4], "delay (%)": [8.0, 9.0, 9.5]})
    fig, axes = style.subplots(1, 3)
    relative_curves(axes, {3: log}, {3: {"steps": 2_000_000, "kept at steps": 1_000_000}},
                    floor=2_000_000)
    curve, stop, kept = axes[0].lines[:3]
    np.testing.assert_allclose(curve.get_ydata(), [1.0, 0.75, 0.8])
    np.testing.assert_allclose(axes[2].lines[0].get_ydata(), [0.0, 1.0, 1.5])
    assert list(stop.get_xdata()) == [2.0] and list(kept.get_xdata()) == [1.0]


def test_each_pinned_run_says_which_stopping_rule_stopped_it_from_its_settings():
    earlier = {"settings": {"min_episodes": 8000, "max_episodes": 60000, "n_validation": 300,
                            "validate_every": 1000}}
    paired = {"settings": {"max_steps": 2_000_000, "stopping": {"min_steps": 2_000_000}}}
    screen = {"settings": {"min_episodes": 10**9, "max_episodes": 10**9,
                           "max_steps": 2_000_000}}
    said = pinned.stopping_rule(earlier)
    assert said.startswith("the earlier, unpaired rule") and "from 8,000 episodes on" in said
    assert "the last checkpoint kept" in said and "paired stopping" not in said
    said = pinned.stopping_rule(paired)
    assert said.startswith("the paired stopping rule") and "the best checkpoint kept" in said
    assert "consulted once, at the cap" in said  # the cap is the rule's own floor
    longer = {"settings": {"max_steps": 5_000_000, "stopping": {"min_steps": 2_000_000}}}
    assert "consulted once" not in pinned.stopping_rule(longer)
    assert pinned.stopping_rule(screen).startswith("no stopping rule (a screening run")
    with pytest.raises(ValueError, match="names no stopping rule"):
        pinned.stopping_rule({"settings": {}, "file": "x.pt"})
    # The pinned Grid-SA-CADRL seeds were stopped by the earlier rule, whatever replaces them.
    entries = manifest.read_manifest(None)
    for name in pinned.robot_seeds("grid-sacadrl").values():
        expected = "paired" if "stopping" in entries[name]["settings"] else "earlier"
        assert pinned.stopping_rule(entries[name]).startswith(f"the {expected}")


def test_the_residual_runs_are_named_in_words_not_code_labels():
    assert pinned.design_words("rule") == "trained under the paired stopping rule"
    assert pinned.design_words("screen") == "a screening run to its step cap"
    assert pinned.design_words("screen_caused1") == (
        "a screening run to its step cap, a caused collision weighted -1")


def test_the_goal_sentence_names_the_seeds_and_their_delay():
    from crowdnav.frontier import goal_found

    def row(fewer, more, apart):
        return {"MRP difference": -10 if fewer else 5, "MRP low": -20 if fewer else -5,
                "MRP high": -1 if fewer else 15, "delay difference": 0.1, "delay low": -0.1,
                "delay high": 0.3, "fewer MRP": fewer, "more delay shown": more,
                "delay not told apart": apart, "no more delay shown": not (more or apart),
                "goal met": fewer and not (more or apart), "episodes": 1000}

    table = pd.DataFrame({f"Residual PPO, seed {k}": row(*flags) for k, flags in
                          enumerate([(True, False, True), (True, True, False),
                                     (False, False, True)])}).T
    text = goal_found(table)
    assert "Seeds 0 and 1 have fewer MRP; seed 1 with more delay, seed 0 with a delay that " \
           "cannot be told apart: none shows both" in text
    assert "so the goal is not met" in text and "of 3" not in text
    table.loc["Residual PPO, seed 1", ["more delay shown", "no more delay shown", "goal met"]] = (
        False, True, True)
    assert "only seed 1 shows both, so the goal is not met on every one" in goal_found(table)


def test_the_residual_csv_keeps_the_short_label_and_the_stopping_detail_apart():
    from crowdnav.frontier import csv_rows

    long = ("Residual PPO over D* Lite + RandomForest (not in the paper), NOT converged: "
            "stopped at 2.00 M steps, kept its 1.57 M checkpoint, seed 2")
    frame = pd.DataFrame({"policy": [long, "D* Lite + RandomForest"], "MRP": [400, 586]})
    stopped = {long: {"steps": 2_000_000, "kept at steps": 1_566_192, "reason": "step cap",
                      "trained under": "the paired stopping rule"}}
    rows = csv_rows(frame, stopped)
    assert rows["policy"].tolist() == ["Residual PPO, NOT converged, seed 2",
                                       "D* Lite + RandomForest"]
    assert rows.loc[0, "kept at steps"] == 1_566_192
    assert rows.loc[0, "stopping reason"] == "step cap"
    assert pd.isna(rows.loc[1, "stopped at steps"]) and rows["MRP"].tolist() == [400, 586]
