"""The cadrl_ros network in PyTorch (paper, section IV-B).

The paper's "pre-trained SA-CADRL network" is the cadrl_ros checkpoint
``network_01900000``, which is in fact **GA3C-CADRL** (Everett, Chen, How,
"Motion planning among dynamic, decision-making agents with deep
reinforcement learning", IROS 2018): an LSTM reads the other agents one by
one, so their number can vary, where SA-CADRL (Chen et al., IROS 2017) had a
fixed-size input.  :func:`load_ga3c_network` rebuilds it from the checkpoint
read by :func:`crowdnav.tfbundle.read_bundle`, with no TensorFlow.

The input is cadrl_ros's 75-value observation::

    [count of other agents,
     host: distance to goal, heading to goal, preferred speed, radius,
     10 x other agent: px, py, vx, vy, radius, combined radius, gap]

normalised by cadrl_ros's fixed mean and scale vectors; only the first
``count`` agent blocks enter the LSTM (TensorFlow's ``sequence_length``).
The LSTM's last output, concatenated with the host block, goes through
``layer1``, ``layer2`` and ``fullyconnected1`` (256 units each, ReLU) to an
11-way policy, ``(softmax + 1e-4) / (1 + 11e-4)``, and a value.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from crowdnav.tfbundle import read_bundle

__all__ = [
    "ACTIONS",
    "GA3CNetwork",
    "HOST_SIZE",
    "INPUT_MEAN",
    "INPUT_SIZE",
    "INPUT_STD",
    "N_OTHER",
    "NumpyForward",
    "load_ga3c_network",
]

N_OTHER = 10
HOST_SIZE = 4
OTHER_SIZE = 7
INPUT_SIZE = 1 + HOST_SIZE + N_OTHER * OTHER_SIZE
HIDDEN = 64
MIN_POLICY = 1e-4

# cadrl_ros network.py, Config: host (dist, heading, v_pref, radius) and other
# (px, py, vx, vy, radius, combined radius, gap) normalisation; the count is
# passed through.
INPUT_MEAN = np.hstack([[0.0], [0.0, 0.0, 1.0, 0.5], np.tile([0.0, 0, 0, 0, 0.5, 0, 1], N_OTHER)])
INPUT_STD = np.hstack([[1.0], [5.0, 3.14, 1.0, 1.0], np.tile([5.0, 5, 1, 1, 1, 5, 1], N_OTHER)])

ACTIONS = np.array(
    [(1.0, h) for h in np.linspace(-np.pi / 6, np.pi / 6, 5)]
    + [(0.5, h) for h in (-np.pi / 6, 0.0, np.pi / 6)]
    + [(0.0, h) for h in (-np.pi / 6, 0.0, np.pi / 6)]
)
"""The 11 actions of cadrl_ros: (fraction of the preferred speed, heading change in rad)."""


class GA3CNetwork(nn.Module):
    """GA3C-CADRL's policy/value network; weights from :func:`load_ga3c_network`.

    ``forward(x)`` takes ``(n, 75)`` observations and returns ``(policy (n,
    11), value (n,))``; :meth:`lstm_output` gives the LSTM's summary of the
    other agents, ``(n, 64)``.
    """

    def __init__(self, n_actions: int = len(ACTIONS)):
        super().__init__()
        self.register_buffer("mean", torch.tensor(INPUT_MEAN, dtype=torch.float32))
        self.register_buffer("std", torch.tensor(INPUT_STD, dtype=torch.float32))
        self.lstm = nn.LSTM(OTHER_SIZE, HIDDEN, batch_first=True)
        self.layer1 = nn.Linear(HOST_SIZE + HIDDEN, 256)
        self.layer2 = nn.Linear(256, 256)
        self.fullyconnected1 = nn.Linear(256, 256)
        self.logits_p = nn.Linear(256, n_actions)
        self.logits_v = nn.Linear(256, 1)

    def _check(self, x) -> torch.Tensor:
        x = torch.as_tensor(x, dtype=torch.float32)
        if x.ndim != 2 or x.shape[1] != INPUT_SIZE:
            raise ValueError(
                f"observations must have shape (n, {INPUT_SIZE}), got {tuple(x.shape)}")
        count = x[:, 0]
        if ((count < 0) | (count > N_OTHER) | (count != count.round())).any():
            raise ValueError(f"the first value is the count of other agents, 0..{N_OTHER}")
        return x

    def lstm_output(self, x) -> torch.Tensor:
        x = self._check(x)
        normalised = (x - self.mean) / self.std
        others = normalised[:, 1 + HOST_SIZE :].reshape(-1, N_OTHER, OTHER_SIZE)
        outputs, _ = self.lstm(others)
        count = x[:, 0].long()
        # The LSTM runs left to right, so its output after agent count-1 has
        # not seen the padding behind it: it is TensorFlow's final state for
        # sequence_length=count (zeros when there is nobody).
        last = outputs[torch.arange(len(x)), (count - 1).clamp(min=0)]
        return last * (count > 0).unsqueeze(1)

    def body(self, x) -> torch.Tensor:
        """The 256-unit features before the heads (``fullyconnected1``)."""
        x = self._check(x)
        host = ((x - self.mean) / self.std)[:, 1 : 1 + HOST_SIZE]
        h = torch.cat([host, self.lstm_output(x)], dim=1)
        h = torch.relu(self.layer1(h))
        h = torch.relu(self.layer2(h))
        return torch.relu(self.fullyconnected1(h))

    def forward(self, x):
        features = self.body(x)
        n_actions = self.logits_p.out_features
        policy = (torch.softmax(self.logits_p(features), dim=1) + MIN_POLICY) / (
            1.0 + MIN_POLICY * n_actions)
        return policy, self.logits_v(features).squeeze(1)


class NumpyForward:
    """A frozen copy of a :class:`GA3CNetwork`'s weights that evaluates one observation
    in NumPy.

    Driving the robot asks the network for one observation at a time,
    several times per grid step; there torch's per-call overhead is most of
    the cost, and this is several times faster with the same numbers (to
    float32 rounding; a test compares them).  The LSTM runs over the first
    ``count`` agents only, which is TensorFlow's ``sequence_length``.
    """

    def __init__(self, network: GA3CNetwork, head=None):
        def a(t):
            return t.detach().cpu().numpy().astype(np.float64)

        self.mean, self.std = a(network.mean), a(network.std)
        lstm = network.lstm
        self.w_ih, self.w_hh = a(lstm.weight_ih_l0).T, a(lstm.weight_hh_l0).T
        self.b = a(lstm.bias_ih_l0) + a(lstm.bias_hh_l0)
        self.layers = [(a(m.weight).T, a(m.bias)) for m in
                       (network.layer1, network.layer2, network.fullyconnected1)]
        head = network.logits_p if head is None else head
        self.head = (a(head.weight).T, a(head.bias))

    def features(self, x) -> np.ndarray:
        """``GA3CNetwork.body`` of one observation ``(75,)``: ``(256,)``."""
        z = (np.asarray(x, np.float64) - self.mean) / self.std
        count = int(round(float(x[0])))
        h = np.zeros(HIDDEN)
        c = np.zeros(HIDDEN)
        others = z[1 + HOST_SIZE :].reshape(N_OTHER, OTHER_SIZE)
        for k in range(count):
            gates = others[k] @ self.w_ih + h @ self.w_hh + self.b
            sig = _sigmoid(gates)
            g = np.tanh(gates[2 * HIDDEN : 3 * HIDDEN])
            c = sig[HIDDEN : 2 * HIDDEN] * c + sig[:HIDDEN] * g
            h = sig[3 * HIDDEN :] * np.tanh(c)
        out = np.concatenate([z[1 : 1 + HOST_SIZE], h])
        for w, b in self.layers:
            out = np.maximum(out @ w + b, 0.0)
        return out

    def logits(self, x) -> np.ndarray:
        w, b = self.head
        return self.features(x) @ w + b


def _sigmoid(v):
    return 1.0 / (1.0 + np.exp(-v))


def _tf_lstm_to_torch(kernel: np.ndarray, bias: np.ndarray, n_inputs: int, forget_bias=1.0):
    """TensorFlow's LSTMCell weights as PyTorch's.

    TensorFlow multiplies ``[inputs, h]`` by one ``(inputs + hidden, 4
    hidden)`` kernel with gate blocks ordered ``i, j, f, o`` (``j`` the
    candidate) and adds ``forget_bias`` to ``f``; PyTorch keeps separate
    ``(4 hidden, inputs)`` and ``(4 hidden, hidden)`` matrices with gates
    ``i, f, g, o``.
    """
    i, j, f, o = np.split(kernel, 4, axis=1)
    bi, bj, bf, bo = np.split(bias, 4)
    reordered = np.concatenate([i, f, j, o], axis=1)
    weight_ih = reordered[:n_inputs].T
    weight_hh = reordered[n_inputs:].T
    bias_ih = np.concatenate([bi, bf + forget_bias, bj, bo])
    return weight_ih, weight_hh, bias_ih, np.zeros_like(bias_ih)


def load_ga3c_network(prefix) -> GA3CNetwork:
    """The cadrl_ros checkpoint ``prefix`` (e.g. ``get_data_home()/cadrl_ros/network_01900000``)
    as a :class:`GA3CNetwork` in evaluation mode."""
    tensors = read_bundle(prefix)
    net = GA3CNetwork()

    def t(name):
        return torch.tensor(tensors[f"{name}:0"], dtype=torch.float32)

    w_ih, w_hh, b_ih, b_hh = _tf_lstm_to_torch(
        tensors["rnn/lstm_cell/kernel:0"], tensors["rnn/lstm_cell/bias:0"], OTHER_SIZE)
    with torch.no_grad():
        net.lstm.weight_ih_l0.copy_(torch.tensor(w_ih))
        net.lstm.weight_hh_l0.copy_(torch.tensor(w_hh))
        net.lstm.bias_ih_l0.copy_(torch.tensor(b_ih))
        net.lstm.bias_hh_l0.copy_(torch.tensor(b_hh))
        for layer in ("layer1", "layer2", "fullyconnected1", "logits_p", "logits_v"):
            module = getattr(net, layer)
            module.weight.copy_(t(f"{layer}/kernel").T)  # TF dense kernels are (in, out)
            module.bias.copy_(t(f"{layer}/bias"))
    return net.eval()


# ---------------------------------------------------------------------- the policy
