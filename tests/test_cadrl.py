"""The TensorFlow-free checkpoint reader and the torch port of the cadrl_ros network."""

import shutil

import numpy as np
import pytest
import torch

from crowdnav.policies.cadrl import ACTIONS, load_ga3c_network
from crowdnav.tfbundle import BundleError, crc32c, read_bundle, read_index

REFERENCE = np.load(__import__("pathlib").Path(__file__).with_name("cadrl_tf_reference.npz"))
NAME = "network_01900000"


@pytest.fixture
def checkpoint(real_data_home, tmp_path):
    """A writable copy of the checkpoint, to corrupt."""
    for suffix in (".index", ".data-00000-of-00001"):
        source = real_data_home / "cadrl_ros" / f"{NAME}{suffix}"
        shutil.copyfile(source, tmp_path / f"{NAME}{suffix}")
    return tmp_path / NAME


def test_crc32c_known_answers():
    assert crc32c(b"") == 0
    assert crc32c(b"123456789") == 0xE3069283  # the standard check value
    assert crc32c(bytes(32)) == 0x8A9136AA  # RFC 3720, 32 zero bytes


def test_reads_the_39_tensors(real_data_home):
    tensors = read_bundle(real_data_home / "cadrl_ros" / NAME)
    assert len(tensors) == 39
    assert int(tensors["step:0"]) == 4688585
    assert tensors["rnn/lstm_cell/kernel:0"].shape == (71, 256)
    assert tensors["layer1/kernel:0"].shape == (68, 256)
    assert tensors["logits_p/bias:0"].dtype == np.float32


def test_altered_tensor_bytes_name_the_tensor(checkpoint):
    entry = read_index(checkpoint)["layer2/kernel:0"]
    data = checkpoint.with_name(f"{NAME}.data-00000-of-00001")
    raw = bytearray(data.read_bytes())
    raw[entry["offset"] + 100] ^= 0x01
    data.write_bytes(bytes(raw))
    with pytest.raises(BundleError, match=r"tensor 'layer2/kernel:0': checksum mismatch"):
        read_bundle(checkpoint)


def test_bytes_altered_after_a_good_read_are_still_caught(checkpoint):
    # A data file is checked once per process, known by its digest: the same file
    # read again after a change is checked anew.
    read_bundle(checkpoint)
    read_bundle(checkpoint)
    entry = read_index(checkpoint)["layer1/bias:0"]
    data = checkpoint.with_name(f"{NAME}.data-00000-of-00001")
    raw = bytearray(data.read_bytes())
    raw[entry["offset"]] ^= 0x80
    data.write_bytes(bytes(raw))
    with pytest.raises(BundleError, match=r"tensor 'layer1/bias:0': checksum mismatch"):
        read_bundle(checkpoint)


def test_truncated_data_file(checkpoint):
    data = checkpoint.with_name(f"{NAME}.data-00000-of-00001")
    data.write_bytes(data.read_bytes()[:-1000])
    with pytest.raises(BundleError, match=r"tensor '.*': .* ends before its \d+ bytes"):
        read_bundle(checkpoint)


def test_truncated_index_file(checkpoint):
    index = checkpoint.with_name(f"{NAME}.index")
    index.write_bytes(index.read_bytes()[:-7])
    with pytest.raises(BundleError, match="bad magic number"):
        read_bundle(checkpoint)
    index.write_bytes(b"tiny")
    with pytest.raises(BundleError, match="too short"):
        read_bundle(checkpoint)


def test_altered_index_block_names_the_block(checkpoint):
    index = checkpoint.with_name(f"{NAME}.index")
    raw = bytearray(index.read_bytes())
    raw[10] ^= 0x20  # inside the first data block
    index.write_bytes(bytes(raw))
    with pytest.raises(BundleError, match=r"data block at offset 0: block checksum mismatch"):
        read_bundle(checkpoint)


def test_missing_files(tmp_path):
    with pytest.raises(BundleError, match="no such checkpoint index"):
        read_bundle(tmp_path / "nothing")


def test_torch_port_reproduces_tensorflow(real_data_home):
    net = load_ga3c_network(real_data_home / "cadrl_ros" / NAME)
    with torch.no_grad():
        policy, value = net(REFERENCE["x"])
        lstm_h = net.lstm_output(REFERENCE["x"])
    np.testing.assert_allclose(policy.numpy(), REFERENCE["policy"], atol=1e-5, rtol=0)
    np.testing.assert_allclose(value.numpy(), REFERENCE["value"], atol=1e-5, rtol=0)
    np.testing.assert_allclose(lstm_h.numpy(), REFERENCE["lstm_h"], atol=1e-5, rtol=0)


def test_network_checks_its_input(real_data_home):
    net = load_ga3c_network(real_data_home / "cadrl_ros" / NAME)
    with pytest.raises(ValueError, match=r"shape \(n, 75\)"):
        net(np.zeros((2, 74)))
    bad = np.zeros((1, 75))
    bad[0, 0] = 11
    with pytest.raises(ValueError, match="count of other agents"):
        net(bad)
    nobody = np.zeros((1, 75))
    nobody[0, 1:5] = [3.0, 0.0, 1.0, 0.5]
    policy, _ = net(nobody)
    assert policy.shape == (1, len(ACTIONS)) and torch.allclose(policy.sum(), torch.tensor(1.0))


@pytest.fixture
def two_walker_scene(write_annotations):
    from crowdnav import grid
    from crowdnav.sim import Scene

    def line(x0, y0, dx):
        return "".join(f"{x0 + dx * t} {y0} {20 * t}\n" for t in range(60))

    files = {"000001.txt": line(915, 315, 0), "000002.txt": line(975, 315, 10),
             "000003.txt": line(1800, 1000, 0)}
    t = load_grand_central_(write_annotations(files))
    return Scene(t, np.ones(grid.SHAPE, bool))


def load_grand_central_(home):
    from crowdnav.data import load_grand_central

    return load_grand_central(home, min_length=1, cache=False)


def test_observation_follows_cadrl_ros(real_data_home, two_walker_scene):
    from crowdnav.policies.cadrl import SACADRLPolicy
    from crowdnav.sim import Episode, State

    policy = SACADRLPolicy(data_home=real_data_home, subgoal_distance=100, radius=0.5,
                           pedestrian_radius=0.5)
    episode = Episode(0, (10, 25), (10, 45), 20)  # goal straight ahead in +x
    policy.reset(two_walker_scene, episode, two_walker_scene.walkable)
    obs = policy.observation(State(1, (10, 25), (10, 45), 0))
    assert obs[0] == 2  # the one far down-right is beyond the 8-cell horizon
    np.testing.assert_allclose(obs[1:5], [20.0, 0.0, 1.0, 0.5])
    first, second = obs[5:12], obs[12:19]
    # Farthest first, the closest last: pedestrian 2 (7.3 cells ahead), then pedestrian 1.
    assert first[6] > second[6]
    np.testing.assert_allclose(second[:2], [5.0, 0.0])  # pedestrian 1, 5 cells ahead, on the axis
    np.testing.assert_allclose(second[2:4], [0.0, 0.0])  # standing
    np.testing.assert_allclose(first[2:4], [10 / 30, 0.0], atol=1e-9)  # walking +x
    np.testing.assert_allclose(second[4:7], [0.5, 1.0, 4.0])


def test_default_radii_are_cadrl_ros_s(real_data_home, two_walker_scene):
    """cadrl_node.py: robot radius 0.5 (veh_data) and PED_RADIUS 0.3, in the host
    field, the pedestrian fields and the gap of the observation."""
    from crowdnav.policies.cadrl import SACADRLPolicy
    from crowdnav.sim import Episode, State

    policy = SACADRLPolicy(data_home=real_data_home, subgoal_distance=100)
    episode = Episode(0, (10, 25), (10, 45), 20)
    policy.reset(two_walker_scene, episode, two_walker_scene.walkable)
    obs = policy.observation(State(1, (10, 25), (10, 45), 0))
    assert obs[4] == 0.5
    np.testing.assert_allclose(obs[12:19][4:7], [0.3, 0.8, 5.0 - 0.8])


def test_sacadrl_reaches_a_goal_across_an_empty_hall(real_data_home, write_annotations):
    from crowdnav import grid
    from crowdnav.policies.cadrl import SACADRLPolicy
    from crowdnav.sim import Episode, Scene, run_episode

    files = {"000001.txt": "".join(f"15 15 {20 * t}\n" for t in range(80))}
    scene = Scene(load_grand_central_(write_annotations(files)), np.ones(grid.SHAPE, bool))
    walls = np.ones(grid.SHAPE, bool)
    walls[5:15, 20] = False  # a wall between start and goal
    policy = SACADRLPolicy(data_home=real_data_home)
    record = run_episode(policy, scene, Episode(0, (10, 10), (10, 30), 20), walkable=walls,
                         trace=True)
    assert record["reached"] and record["steps"] < 60
    cells = np.array(record["robot_cells"])
    assert walls[cells[:, 0], cells[:, 1]].all()
    assert (grid.chebyshev(cells[1:], cells[:-1]) <= 1).all()


def test_without_pedestrians_keeps_the_hall_and_empties_it(two_walker_scene):
    empty = two_walker_scene.without_pedestrians()
    assert empty.n_steps == two_walker_scene.n_steps
    np.testing.assert_array_equal(empty.walkable, two_walker_scene.walkable)
    assert len(two_walker_scene.pedestrians(3)[0]) == 3
    for t in (0, 3, empty.n_steps - 1):
        ids, cells = empty.pedestrians(t)
        assert len(ids) == 0 and cells.shape == (0, 2)
        assert empty.history(t)[1].shape == (0, 5, 2)
        assert not empty.occupied(t).any()


def test_numpy_forward_matches_the_torch_network(real_data_home):
    from crowdnav.policies.cadrl import NumpyForward

    net = load_ga3c_network(real_data_home / "cadrl_ros" / NAME)
    fast = NumpyForward(net)
    with torch.no_grad():
        logits = net.logits_p(net.body(REFERENCE["x"])).numpy()
    ours = np.array([fast.logits(x) for x in REFERENCE["x"]])
    np.testing.assert_allclose(ours, logits, atol=1e-4, rtol=0)


def test_geometric_floor_on_the_open_grid():
    from crowdnav import grid
    from crowdnav.policies.cadrl import geometric_floor
    from crowdnav.sim import EpisodeSet

    start = np.array([[10, 10], [10, 10], [10, 10]])
    goal = np.array([[10, 30], [30, 30], [20, 30]])
    optimal = grid.chebyshev(start, goal)
    episodes = EpisodeSet(np.zeros(3, int), start, goal, optimal)
    floor = geometric_floor(episodes, np.ones(grid.SHAPE, bool))
    # Straight: the optimum; diagonal: 20 * sqrt(2) less the corner of the goal cell.
    assert floor[0] == 20 and floor[1] == int(np.ceil(20 * np.sqrt(2) - np.sqrt(0.5)))
    assert 20 < floor[2] < floor[1]
    walls = np.ones(grid.SHAPE, bool)
    walls[0:25, 20] = False  # the straight line is blocked: the floor goes round
    assert geometric_floor(episodes.head(1), walls)[0] > 20


def test_subgoals_follow_the_straight_line(real_data_home):
    from crowdnav import grid
    from crowdnav.policies.cadrl import SACADRLPolicy
    from crowdnav.sim import Episode

    policy = SACADRLPolicy(data_home=real_data_home)
    episode = Episode(0, (10, 10), (14, 30), 20)
    walkable = np.ones(grid.SHAPE, bool)
    policy.scene = None
    policy.reset(None, episode, walkable)
    path = np.array(policy._path((10, 10)))
    # Ties broken towards the goal: rows never leave the band between start and goal.
    assert ((path[:, 0] >= 10) & (path[:, 0] <= 14)).all()
    old = SACADRLPolicy(network=policy.network, tie_break="index")
    old.reset(None, episode, walkable)
    assert np.array(old._path((10, 10)))[:, 0].min() < 10  # the old rule climbs away first


@pytest.fixture(scope="module")
def held_out_empty(real_data_home):
    from crowdnav import experiment

    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 20, seed=0, data_home=real_data_home)
    return scene.without_pedestrians(), episodes


def test_empty_scene_contract(real_data_home, held_out_empty):
    """Nobody on the floor: every policy reaches every goal, the grid policies in the
    optimal steps, GA3C-CADRL within 2 points of its mapping's geometric floor."""
    from crowdnav.evaluate import evaluate, summarise
    from crowdnav.policies import DStarLitePolicy
    from crowdnav.policies.cadrl import SACADRLPolicy, geometric_floor
    from crowdnav.policies.grid_cadrl import GridNetwork, GridSACADRLPolicy

    empty, episodes = held_out_empty
    net = load_ga3c_network(real_data_home / "cadrl_ros" / NAME)
    for policy in (DStarLitePolicy(None), GridSACADRLPolicy(GridNetwork(net).eval())):
        s = summarise(evaluate(policy, empty, episodes))
        assert s["success rate"] == 1 and s["timeouts"] == 0 and s["delay (%)"] <= 1, s
    s = summarise(evaluate(SACADRLPolicy(network=net), empty, episodes))
    floor = geometric_floor(episodes, empty.walkable)
    floor_delay = (floor.sum() / episodes.optimal_steps.sum() - 1) * 100
    assert s["success rate"] == 1 and s["timeouts"] == 0, s
    assert floor_delay <= s["delay (%)"] <= floor_delay + 2, (s, floor_delay)
