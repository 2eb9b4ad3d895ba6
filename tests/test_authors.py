"""The authors' protocol (crowdnav.authors): their results.npy regenerated
episode by episode, and the robot rules on tiny hand-made scenes."""

import os
import time
from pathlib import Path

import numpy as np
import pytest

from crowdnav import authors

FIXTURE = Path(__file__).with_name("authors_obstacle_grid.txt")


# --------------------------------------------------------------------------
# the obstacle grid


def test_obstacle_grid_equals_the_recovered_fixture():
    expected = np.array([[ch == "#" for ch in line] for line in FIXTURE.read_text().split()])
    grid = authors.obstacle_grid()
    assert grid.shape == (36, 64) and grid.dtype == bool
    np.testing.assert_array_equal(grid, expected)


def test_obstacle_grid_derives_from_the_authors_frames(real_data_home):
    folder = real_data_home / "paper-episodes" / "authors-grid"
    if not (folder / "frame_painted.jpg").is_file():
        pytest.skip(f"the authors' frames are not in {folder} (not part of `crowdnav fetch`)")
    from PIL import Image

    painted, original = (np.asarray(Image.open(folder / name).convert("RGB"))
                         for name in ("frame_painted.jpg", "frame_original.jpg"))
    np.testing.assert_array_equal(authors.derive_obstacle_grid(painted, original),
                                  authors.obstacle_grid())


def test_derive_obstacle_grid_finds_painted_cells():
    rng = np.random.default_rng(3)
    original = rng.integers(0, 256, size=(60, 90)).astype(float)
    painted = original.copy()
    painted[30:60, 30:60] = 128
    grid = authors.derive_obstacle_grid(painted, original)
    assert grid.shape == (2, 3)
    assert grid.tolist() == [[False, False, False], [False, True, False]]


# --------------------------------------------------------------------------
# the robot rules


def test_ring_order_is_the_authors():
    assert authors.ring((5, 5), 1) == [(4, 4), (5, 4), (6, 4), (4, 6), (5, 6), (6, 6),
                                       (4, 5), (6, 5)]
    ring2 = authors.ring((0, 0), 2)
    assert len(ring2) == 16 == len(set(ring2))
    assert all(max(abs(r), abs(c)) == 2 for r, c in ring2)


def _crowd(*points):
    """(step, row, col[, ped]) points."""
    return authors.Crowd.from_points(list(points))


def test_cuddly_blocks_neighbours_occupied_now_and_next_and_draws_eight():
    crowd = _crowd((3, 4, 4), (4, 5, 6), (4, 9, 9), (3, 7, 7))  # (9, 9), (7, 7): not neighbours
    rs = np.random.RandomState(1)
    blocked = authors.bully_obstacles(crowd, (5, 5), 3, p=1.0, rs=rs)
    assert blocked == [(4, 4), (5, 6)]
    reference = np.random.RandomState(1)
    reference.random_sample(8)
    assert rs.random_sample() == reference.random_sample()


def test_bully_keeps_each_next_step_obstacle_with_probability_p():
    around = authors.ring((5, 5), 1)
    crowd = _crowd(*[(4, r, c) for r, c in around])  # every neighbour occupied next step
    draws = np.random.RandomState(7).random_sample(8)
    blocked = authors.bully_obstacles(crowd, (5, 5), 3, p=0.5, rs=np.random.RandomState(7))
    assert blocked == [c for c, d in zip(around, draws) if d <= 0.5]
    assert 0 < len(blocked) < 8
    assert authors.bully_obstacles(crowd, (5, 5), 3, p=0.0, rs=np.random.RandomState(7)) == []


def test_dummy_inflates_near_pedestrians_only():
    # A pedestrian next to the robot: it and its 8 neighbours.
    near = authors.dummy_obstacles(_crowd((0, 4, 5)), (5, 5), 0)
    assert near[0] == (4, 5) and set(near[1:]) == set(authors.ring((4, 5), 1))
    # Two cells away: the robot's neighbours next to it.
    two = authors.dummy_obstacles(_crowd((0, 3, 5)), (5, 5), 0)
    assert set(two) == {(4, 4), (4, 5), (4, 6)}
    # Three cells away, or at another step: nothing.
    assert authors.dummy_obstacles(_crowd((0, 2, 5)), (5, 5), 0) == []
    assert authors.dummy_obstacles(_crowd((1, 4, 5)), (5, 5), 0) == []


def test_unblocking_gives_cost_zero_so_a_static_obstacle_becomes_free():
    wall = [(-1, 1), (0, 1), (1, 1)]
    planner = authors.AuthorsDStar((0, 0), (0, 2))
    planner.block_new(wall)
    assert planner.replan()
    assert not set(planner.path) & set(wall) and len(planner.path) == 5
    planner.update_cell((0, 1), 0)  # what the loop does to last step's obstacles
    assert planner.replan()
    assert planner.path == [(0, 0), (0, 1), (0, 2)]
    assert planner.g((0, 1)) == 0  # leaving a cost-0 cell is free


def test_block_new_matches_update_cell():
    cells = [(2, 3), (3, 3), (4, 3), (0, 0), (9, 9)]  # (0, 0) is the start: ignored
    a, b = authors.AuthorsDStar((0, 0), (6, 6)), authors.AuthorsDStar((0, 0), (6, 6))
    a.block_new(cells)
    for c in cells:
        b.update_cell(c, -1)
    assert a.info == b.info and a.open_hash == b.open_hash
    assert [(e.k1, e.k2, e.cell) for e in a.heap] == [(e.k1, e.k2, e.cell) for e in b.heap]


def _episode(crowd, start, goal, obstacles, static=(), t0=0):
    return authors.run_episode(crowd, list(static), t0, start, goal, obstacles,
                               np.random.RandomState(0))


def test_open_grid_goes_straight_and_counts_no_collision():
    out = _episode(_crowd(), (0, 0), (3, 5), authors.dummy_obstacles)
    assert out["steps"] == 5 and out["collisions"] == 0
    assert out["trajectory"][0] == (0, 0) and out["trajectory"][-1] == (3, 5)


def test_step_cap_stops_an_episode_after_that_many_steps_and_says_so():
    free = _episode(_crowd(), (0, 0), (3, 5), authors.dummy_obstacles)
    assert free["timeout"] is False  # uncapped, as the authors ran
    for cap, timeout in ((3, True), (5, False), (50, False)):
        out = authors.run_episode(_crowd(), [], 0, (0, 0), (3, 5), authors.dummy_obstacles,
                                  np.random.RandomState(0), step_cap=cap)
        assert out["timeout"] is timeout and out["steps"] == min(cap, 5)
        assert out["trajectory"] == free["trajectory"][:min(cap, 5) + 1]
    # A goal walled in: every search fails, the robot waits; uncapped it would
    # wait for ever.
    wall = authors.ring((0, 5), 1)
    out = authors.run_episode(_crowd(), wall, 0, (0, 0), (0, 5), authors.dummy_obstacles,
                              np.random.RandomState(0), max_expansions=50, step_cap=4)
    assert out["timeout"] and out["steps"] == 4 and out["trajectory"] == [(0, 0)] * 5


def test_no_path_is_the_longest_wait_without_a_path():
    # Pedestrians stand on all eight neighbours for steps 0-2: the dummy robot
    # blocks them and their neighbours, no search finds a path, it waits
    # three steps, then walks the four cells to its goal.
    crowd = _crowd(*[(t, *c) for t in range(3) for c in authors.ring((5, 5), 1)])
    out = authors.run_episode(crowd, [], 0, (5, 5), (5, 9), authors.dummy_obstacles,
                              np.random.RandomState(0), max_expansions=50)
    assert out["steps"] == 7 and out["no_path"] == 3 and not out["timeout"]
    assert out["trajectory"] == [(5, 5)] * 4 + [(5, 6), (5, 7), (5, 8), (5, 9)]
    assert _episode(_crowd(), (0, 0), (3, 5), authors.dummy_obstacles)["no_path"] == 0


def test_collision_is_counted_at_the_top_of_a_step_on_an_occupied_cell():
    # A pedestrian steps into (0, 1) at step 1; the bully with p = 0 ignores
    # next-step obstacles, walks in, and the collision is counted at step 1.
    crowd = _crowd((0, 5, 5, 0), (1, 0, 1, 0), (2, 5, 5, 0))
    bully0 = lambda crowd, cell, t, rs: authors.bully_obstacles(crowd, cell, t, 0.0, rs)  # noqa: E731
    out = _episode(crowd, (0, 0), (0, 2), bully0)
    assert out["trajectory"][:2] == [(0, 0), (0, 1)] and out["collisions"] == 1
    split = authors.split_collisions(crowd, 0, out["trajectory"])
    assert split["MRP"] == 1 and sum(split[k] for k in ("SR", "SP", "held", "at start")) == 0
    # The cuddly robot sees it coming and does not collide.
    out = _episode(crowd, (0, 0), (0, 2), authors.obstacle_rule("cuddly", 1.0))
    assert out["collisions"] == 0 and (0, 1) not in out["trajectory"][1:2]


def test_an_occupied_start_is_a_collision_at_the_first_step():
    crowd = _crowd((0, 0, 0, 0))
    out = _episode(crowd, (0, 0), (0, 3), authors.obstacle_rule("cuddly", 1.0))
    assert out["collisions"] == 1
    assert authors.split_collisions(crowd, 0, out["trajectory"])["at start"] == 1


def test_unknown_robot_and_row_are_rejected():
    with pytest.raises(ValueError, match="robot kind"):
        authors.replay_robot("brave")
    with pytest.raises(ValueError, match="unknown row"):
        authors.replay("bully 0.5")


# --------------------------------------------------------------------------
# the published rows, regenerated


@pytest.fixture(scope="module")
def published(real_data_home):
    return authors.published(real_data_home)


def test_published_is_the_authors_results(published):
    assert published.shape == (975, 14)
    assert list(published.columns.levels[0]) == sorted(authors.ROWS)
    cuddly = published["cuddly"]
    assert cuddly["collisions"].sum() == 22
    gen = authors.episodes()
    delay = cuddly["steps"].sum() / gen["optimal_steps"].sum() - 1
    assert round(delay * 100, 2) == 1.43


@pytest.mark.parametrize("row", authors.ROWS)
def test_replay_equals_published_on_every_episode(row, published, real_data_home):
    t0 = time.perf_counter()
    replayed = authors.replay(row, real_data_home)
    seconds = time.perf_counter() - t0
    assert list(replayed.index) == list(range(975))
    np.testing.assert_array_equal(replayed["steps"], published[row, "steps"])
    np.testing.assert_array_equal(replayed["collisions"], published[row, "collisions"])
    split = replayed[["at start", "SR", "SP", "MRP", "held"]].sum(axis=1)
    np.testing.assert_array_equal(split, replayed["collisions"])
    if os.environ.get("CROWDNAV_REPORT_TIMES"):
        print(f"{row}: {seconds:.1f} s")


def test_the_975_episodes_are_the_generators_candidates_that_passed_its_planner_filter(
        real_data_home):
    candidates = authors.generator_candidates(real_data_home)
    assert len(candidates) == authors.GENERATOR_TRIALS
    kept = candidates["published"].to_numpy()
    # Every published episode is a candidate, once, and in the authors' order.
    np.testing.assert_array_equal(kept[kept >= 0], np.arange(975))
    published = authors.episodes(real_data_home).to_numpy()
    np.testing.assert_array_equal(candidates[kept >= 0].iloc[:, :6].to_numpy(), published)
    # The last candidate was the authors' last accepted episode.
    assert kept[-1] == 974


def _drive_planner(cls, rng_seed: int):
    """One planner through random cell changes, starts and replans: what each replan
    returned, its path and k_m, or the cycle it raised."""
    rng = np.random.default_rng(rng_seed)

    def cell():
        return tuple(int(v) for v in rng.integers(-2, 22, 2))

    start, goal = cell(), cell()
    planner = cls(start, goal, int(rng.choice([50, 300, 2000])))
    planner.block_new([cell() for _ in range(30)])
    out = []
    for _ in range(12):
        for _ in range(int(rng.integers(0, 6))):
            planner.update_cell(cell(), float(rng.choice([-1, 0, 1, -1])))
        try:
            out.append((planner.replan(), list(planner.path), planner.k_m))
        except authors.PathCycleError as err:
            out.append(("cycle", str(err), list(planner.path)))
        start = (start[0] + int(rng.integers(-1, 2)), start[1] + int(rng.integers(-1, 2)))
        planner.update_start(start)
    out.append([(planner.g((r, c)), planner.rhs((r, c))) for r in range(-3, 23)
                for c in range(-3, 23)])
    return out


def test_the_compiled_planner_searches_and_extracts_as_the_readable_one():
    from crowdnav.authors.dstar import AuthorsDStar
    from crowdnav.authors.dstar_compiled import CompiledAuthorsDStar

    for seed in range(60):
        assert _drive_planner(CompiledAuthorsDStar, seed) == _drive_planner(AuthorsDStar, seed), \
            seed
