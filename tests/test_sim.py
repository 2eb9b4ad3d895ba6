"""Every rule of the simulation contract, on hand-built scenes."""

import numpy as np
import pandas as pd
import pytest

from crowdnav import grid
from crowdnav.data import load_grand_central
from crowdnav.sim import (
    Collisions,
    Episode,
    EpisodeSet,
    Scene,
    Simulator,
    classify_collisions,
    run_episode,
)

STAY, EAST, WEST = 0, 3, 7


def px(row, col):
    return f"{30 * col + 15} {30 * row + 15}"


@pytest.fixture
def scene_of(write_annotations):
    """A scene from {ped_id: [(step, row, col), ...]}, plus a far-away walker
    who keeps the recording 30 steps long."""

    def build(peds, walkable=None):
        files = {f"{pid:06d}.txt": "".join(f"{px(r, c)} {20 * t}\n" for t, r, c in points)
                 for pid, points in peds.items()}
        files["000999.txt"] = "".join(f"{px(35, 63)} {20 * t}\n" for t in range(30))
        t = load_grand_central(write_annotations(files), min_length=1, cache=False)
        return Scene(t, np.ones(grid.SHAPE, bool) if walkable is None else walkable)

    return build


def one_step(scene, action, start=(5, 5), goal=(5, 20), t=0):
    sim = Simulator(scene, Episode(t, start, goal, 15))
    return sim.step(action), sim


def test_sr_pedestrian_walks_into_the_standing_robot(scene_of):
    hits, _ = one_step(scene_of({1: [(0, 5, 4), (1, 5, 5)]}), STAY)
    assert hits == Collisions(SR=1)


def test_sp_robot_walks_into_a_standing_pedestrian(scene_of):
    hits, _ = one_step(scene_of({1: [(0, 5, 6), (1, 5, 6)]}), EAST)
    assert hits == Collisions(SP=1)


def test_mrp_both_move_into_one_cell(scene_of):
    hits, _ = one_step(scene_of({1: [(0, 4, 6), (1, 5, 6)]}), EAST)
    assert hits == Collisions(MRP=1)


def test_held_neither_moves(scene_of):
    hits, _ = one_step(scene_of({1: [(0, 5, 5), (1, 5, 5)]}), STAY)
    assert hits == Collisions(held=1)


def test_a_pedestrian_who_appears_counts_as_moving(scene_of):
    hits, _ = one_step(scene_of({1: [(1, 5, 5), (2, 5, 5)]}), STAY)
    assert hits == Collisions(SR=1)
    hits, _ = one_step(scene_of({1: [(1, 5, 6), (2, 5, 6)]}), EAST)
    assert hits == Collisions(MRP=1)


def test_swap_is_reported_though_no_cell_coincides(scene_of):
    hits, _ = one_step(scene_of({1: [(0, 5, 6), (1, 5, 5)]}), EAST)
    assert hits == Collisions(swaps=1)


def test_two_pedestrians_two_collisions(scene_of):
    hits, _ = one_step(scene_of({1: [(0, 5, 4), (1, 5, 5)], 2: [(0, 5, 5), (1, 5, 5)]}), STAY)
    assert hits == Collisions(SR=1, held=1)


def test_no_collision_when_cells_differ(scene_of):
    hits, _ = one_step(scene_of({1: [(0, 5, 7), (1, 5, 7)]}), EAST)
    assert hits == Collisions()


def test_episode_ends_at_the_goal(scene_of):
    sim = Simulator(scene_of({}), Episode(0, (5, 5), (5, 7), 2))
    sim.step(EAST)
    assert not sim.done
    sim.step(EAST)
    assert sim.done and sim.reached and not sim.timeout and sim.steps == 2
    with pytest.raises(RuntimeError, match="over"):
        sim.step(STAY)


def test_episode_ends_at_the_end_of_the_recording(scene_of):
    sim = Simulator(scene_of({}), Episode(27, (5, 5), (5, 20), 15))
    sim.step(EAST)
    sim.step(EAST)  # step 29 is the last
    assert sim.done and not sim.reached and not sim.timeout


def test_step_cap_is_a_timeout(scene_of):
    sim = Simulator(scene_of({}), Episode(0, (5, 5), (5, 20), 15), step_cap=3)
    for _ in range(3):
        sim.step(STAY)
    assert sim.done and sim.timeout and not sim.reached


def test_robot_never_enters_a_non_walkable_cell_or_leaves_the_grid(scene_of):
    walkable = np.ones(grid.SHAPE, bool)
    walkable[5, 6] = False
    sim = Simulator(scene_of({}, walkable), Episode(0, (5, 5), (5, 20), 16))
    sim.step(EAST)
    assert sim.robot == (5, 5) and sim.refused_moves == 1
    edge = Simulator(scene_of({}), Episode(0, (0, 0), (5, 5), 5))
    edge.step(WEST)
    assert edge.robot == (0, 0)
    with pytest.raises(ValueError, match="not a walkable cell"):
        Simulator(scene_of({}, walkable), Episode(0, (5, 6), (5, 20), 14))
    with pytest.raises(ValueError, match="action must be 0..8"):
        edge.step(9)


def test_move_to_maps_a_cell_to_its_action(scene_of):
    sim = Simulator(scene_of({}), Episode(0, (5, 5), (5, 20), 15))
    sim.move_to((4, 6))
    assert sim.robot == (4, 6)
    with pytest.raises(ValueError, match="more than one move"):
        sim.move_to((4, 8))


def test_classify_directly():
    ids = np.array([3, 8])
    before = np.array([[1, 1], [2, 2]])
    after = np.array([[1, 2], [2, 2]])
    assert classify_collisions((1, 2), (1, 2), ids, before, ids, after) == Collisions(SR=1)
    assert classify_collisions((2, 1), (2, 2), ids, before, ids, after) == Collisions(SP=1)


class Always:
    def __init__(self, action):
        self.action = action

    def reset(self, scene, episode, walkable, rng=None):
        pass

    def act(self, state):
        return self.action


def test_run_episode_record(scene_of):
    scene = scene_of({1: [(0, 5, 7), (1, 5, 7), (2, 5, 7)]})
    record = run_episode(Always(EAST), scene, Episode(0, (5, 5), (5, 9), 4), trace=True)
    assert record["reached"] and record["steps"] == 4 and record["SP"] == 1
    assert record["robot_cells"][:3] == [(5, 5), (5, 6), (5, 7)]


# ---------------------------------------------------------------- episode sets

def test_generated_episodes_follow_the_rules(scene_of):
    scene = scene_of({1: [(t, 10, 10) for t in range(30)]})
    a = EpisodeSet.generate(scene, 40, seed=7, window=(0, 20), min_distance=10)
    b = EpisodeSet.generate(scene, 40, seed=7, window=(0, 20), min_distance=10)
    assert len(a) == 40
    np.testing.assert_array_equal(a.start, b.start)
    assert not np.array_equal(a.start, EpisodeSet.generate(scene, 40, 8, (0, 20)).start)
    assert ((a.start_step >= 0) & (a.start_step < 20)).all()
    assert (grid.chebyshev(a.start, a.goal) >= 10).all()
    assert not ((a.start == [10, 10]).all(axis=1) | (a.goal == [10, 10]).all(axis=1)).any()
    np.testing.assert_array_equal(a.optimal_steps, grid.chebyshev(a.start, a.goal))


def test_episode_csv_round_trip(scene_of, tmp_path):
    scene = scene_of({})
    eps = EpisodeSet.generate(scene, 5, seed=3, window=(2, 9))
    again = EpisodeSet.load(eps.save(tmp_path / "eps.csv"))
    assert (again.seed, again.window, again.source) == (3, (2, 9), "generated")
    for field in ("start_step", "start", "goal", "optimal_steps"):
        np.testing.assert_array_equal(getattr(again, field), getattr(eps, field))
    (tmp_path / "bad.csv").write_text("a,b\n")
    with pytest.raises(ValueError, match="not a crowdnav episode file"):
        EpisodeSet.load(tmp_path / "bad.csv")


def test_authors_episodes(real_data_home, grand_central):
    scene = Scene(grand_central)
    eps = EpisodeSet.from_authors(real_data_home, scene)
    assert len(eps) == 975 and eps.open_grid and eps.seed is None
    assert eps.notes["optimal steps = Chebyshev distance"] == 975
    assert eps.notes["endpoints off the walkable mask"] == 5
    assert eps.start_step.min() == 2 and eps.start_step.max() == 1998


def test_summary_delay_is_the_paper_formula():
    from crowdnav.evaluate import summarise

    records = pd.DataFrame({
        "steps": [12, 30, 50], "optimal_steps": [10, 20, 40], "reached": [True, True, False],
        "timeout": [False, False, True], "end_of_recording": [False] * 3,
        "SR": [1, 0, 0], "SP": [0, 0, 0], "MRP": [0, 2, 0], "held": [0, 0, 1], "swaps": [0, 0, 0],
    })
    s = summarise(records)
    assert s["delay (%)"] == pytest.approx((42 / 30 - 1) * 100)
    assert s["mean delay per episode (%)"] == pytest.approx((20 + 50) / 2)
    assert s["success rate"] == pytest.approx(2 / 3) and s["timeouts"] == 1
    assert (s["SR"], s["MRP"], s["held"]) == (1, 2, 1)
