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
