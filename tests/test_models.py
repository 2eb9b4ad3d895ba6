"""The pinned models of ``models/`` load with today's code and give the numbers that
their MANIFEST recorded when they were trained.

The check of each model is small (a few validation scenes or episodes), so a code
change that silently alters a model -- its encoding, its network, its observation or
its action mapping -- fails here in seconds.  Tolerances: the losses and logits agree
to about 1e-7 between one and two torch threads on the same processor, and to the
same order between processors; the tolerances below leave three orders of
magnitude to spare, far below any change that matters.
"""

import numpy as np
import pytest

from crowdnav import experiment
from crowdnav.pinned import pinned_behavior_cnn
from crowdnav.training import behavior_cnn as cnn_training
from crowdnav.training import manifest, ppo

ENTRIES = manifest.read_manifest()
CNNS = sorted(n for n, e in ENTRIES.items() if e["kind"] == "behavior-cnn")
GRIDS = sorted(n for n, e in ENTRIES.items() if e["kind"] == "grid-sacadrl")
ROBOTS = sorted(n for n, e in ENTRIES.items() if e["kind"] in ppo.ROBOTS)
LOSS_RTOL = 1e-4


def test_every_learned_model_is_pinned():
    assert {"behavior_cnn_random_split", "behavior_cnn_time_split"} <= set(CNNS)
    for kind in ppo.ROBOTS:
        prefix = kind.replace("-", "_")
        seeds = sorted({e["seed"] for e in ENTRIES.values() if e["kind"] == kind})
        assert len(seeds) >= 3, f"{kind} is pinned for three seeds"
        for seed in seeds:
            assert {f"{prefix}_seed{seed}", f"{prefix}_seed{seed}_1000"} <= set(ENTRIES)
    for name, item in ENTRIES.items():
        manifest.verify_file(name)  # sha256 as recorded
        assert {"command", "seed", "data_digest", "crowdnav_commit", "wall_seconds",
                "processor_seconds", "stopped", "validation", "check"} <= set(item), name


@pytest.mark.parametrize("name", CNNS)
def test_pinned_behavior_cnn_gives_its_recorded_loss(name, real_data_home):
    from crowdnav.predictors.behavior_cnn import BehaviorCNN

    item = ENTRIES[name]
    # The split's seed: the seed itself for the models trained before split_seed.
    split_seed = item["settings"].get("split_seed", item["seed"])
    val, digest = cnn_training.protocol_windows(item["protocol"], real_data_home,
                                                split_seed, parts=("val",))
    assert digest == item["data_digest"]
    # The model reproduction loads for its protocol, or a further seed beside it.
    reproduced = name == "behavior_cnn_" + item["protocol"].replace(" ", "_")
    model = (pinned_behavior_cnn(item["protocol"]) if reproduced
             else BehaviorCNN.load(manifest.verify_file(name)))
    check = cnn_training.check_numbers(model, val)
    assert check["validation_steps"] == item["check"]["validation_steps"]
    assert check["loss"] == pytest.approx(item["check"]["loss"], rel=LOSS_RTOL)


@pytest.fixture(scope="module")
def scene(real_data_home):
    return experiment.load_scene(real_data_home)


@pytest.mark.parametrize("name", ROBOTS)
def test_pinned_rl_robot_drives_as_recorded(name, scene, real_data_home):
    item = ENTRIES[name]
    config = ppo.PPOTraining(
        seed=item["seed"], robot=item["kind"], n_validation=item["settings"]["n_validation"],
        validation_seed=item["settings"]["validation_seed"])
    sample = ppo.validation_episodes(scene, config, real_data_home,
                                               n=item["check"]["episodes"])
    policy = ppo.ROBOTS[item["kind"]].code.POLICY.load(manifest.verify_file(name))
    check = ppo.check_numbers(policy, scene, sample, item["settings"]["ppo"]["step_cap"])
    np.testing.assert_allclose(check["first_logits"], item["check"]["first_logits"],
                               atol=item["check"]["logits_atol"])
    assert check["steps"] == item["check"]["steps"]
    assert check["caused"] == item["check"]["caused"]
