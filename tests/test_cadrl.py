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

    policy = SACADRLPolicy(data_home=real_data_home, subgoal_distance=100)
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
