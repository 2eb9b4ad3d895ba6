"""crowdnav.anatomy's rows are the simulator's collisions, one by one: their
counts by type equal the episode record's, and the 3x3 block's MRP
collisions are all with pedestrians it could not have blocked."""

import numpy as np
import pytest

from crowdnav import anatomy, experiment, sim
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import Baseline


@pytest.fixture(scope="module")
def scene(real_data_home):
    return experiment.load_scene(real_data_home)


def test_the_rows_count_what_the_simulator_counts(scene, real_data_home):
    episodes = experiment.held_out_episodes(scene, 4, seed=0, data_home=real_data_home)
    for policy in (DStarLitePolicy(None), DStarLitePolicy(Baseline())):
        for k in range(len(episodes)):
            record = sim.run_episode(policy, scene, episodes[k], trace=True)
            rows = anatomy.collision_rows(scene, episodes[k].start_step, record["robot_cells"], k)
            counts = rows["type"].value_counts()
            for kind in ("SR", "SP", "MRP", "held"):
                assert counts.get(kind, 0) == record[kind], (policy, k, kind)
            moves = rows["pedestrian move (cells)"]
            assert ((moves[rows["type"] == "SP"] == 0).all()
                    and (moves[rows["type"] == "held"] == 0).all())


def test_the_3x3_block_is_hit_only_by_fast_or_new_pedestrians(scene, real_data_home):
    episodes = experiment.held_out_episodes(scene, 6, seed=0, data_home=real_data_home)
    rows = []
    for k in range(len(episodes)):
        record = sim.run_episode(DStarLitePolicy(Baseline()), scene, episodes[k], trace=True)
        rows.append(anatomy.collision_rows(scene, episodes[k].start_step,
                                           record["robot_cells"], k))
    mrp = np.concatenate([r.loc[r["type"] == "MRP", "pedestrian move (cells)"] for r in rows])
    assert len(mrp) and not (mrp < 2).any()  # NaN (just appeared) or two cells or more


def test_stay_share_and_bad_input():
    assert anatomy.stay_share([(0, 0), (0, 0), (0, 1), (0, 1)]) == pytest.approx(2 / 3)
    assert anatomy.stay_share([(0, 0)]) == 0.0
    with pytest.raises(ValueError, match="robot_cells"):
        anatomy.collision_rows(None, 0, [1, 2, 3])
