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

from crowdnav import grid
from crowdnav.policies.base import Policy, action_towards
from crowdnav.tfbundle import read_bundle

__all__ = [
    "ACTIONS",
    "GA3CNetwork",
    "INPUT_MEAN",
    "INPUT_STD",
    "SACADRLPolicy",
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
    """The cadrl_ros checkpoint ``prefix`` (e.g. ``data_home()/cadrl_ros/network_01900000``)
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

def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


class SACADRLPolicy(Policy):
    """The cadrl_ros network driving the robot on the grid (paper, section IV-B, Fig. 6).

    The paper calls it "SA-CADRL (checkpoint)"; the checkpoint is GA3C-CADRL
    (Everett et al. 2018).  The robot keeps a continuous position and
    heading in cell units; each step the network picks one of its 11
    actions (a fraction of the preferred speed and a heading change), the
    robot moves that far, and the move is mapped to the cell it ends in --
    a move that stays inside the cell is a stationary step (Fig. 6).  A move
    into a non-walkable cell is not taken; the robot turns in place towards
    its sub-goal instead (the network cannot see walls).

    Units: one cell is the network's metre and one step its second, so the
    preferred speed of 1 cell per step is the paper's "preferred speed set
    to match the grid cell size".  The constants:

    * ``radius = 0.5`` and ``pedestrian_radius = 0.5`` cells: two agents in
      neighbouring cells just touch, so the network's notion of contact is
      the grid's;
    * ``sensing_horizon = 8`` cells: cadrl_ros's 8 (metres);
    * ``subgoal_distance = 8`` cells: the network was trained on goals a
      few metres away (its distance-to-goal input is scaled by 5), so a
      farther goal is replaced by a cell at most ``subgoal_distance`` steps
      along the shortest walkable path and in straight sight of the robot,
      which also steers it around walls it cannot see.

    Observation (cadrl_ros ``agent.observe``): the host frame's x axis
    points at the (sub)goal; other agents within the horizon, at most 10,
    ordered farthest first so the closest comes last; a pedestrian's
    velocity is its last step.

    Parameters
    ----------
    network : GA3CNetwork, optional
        Default: loaded from the data home's ``cadrl_ros/network_01900000``.
    """

    name = "SA-CADRL (GA3C-CADRL checkpoint)"

    def __init__(self, network=None, data_home=None, radius: float = 0.5,
                 pedestrian_radius: float = 0.5, pref_speed: float = 1.0,
                 sensing_horizon: float = 8.0, subgoal_distance: int = 8):
        if network is None:
            from crowdnav.data import data_home as locate

            network = load_ga3c_network(locate(data_home) / "cadrl_ros" / "network_01900000")
        self.network = network.eval()
        self.radius, self.pedestrian_radius = float(radius), float(pedestrian_radius)
        self.pref_speed, self.sensing_horizon = float(pref_speed), float(sensing_horizon)
        self.subgoal_distance = int(subgoal_distance)

    def reset(self, scene, episode, walkable, rng=None) -> None:
        from crowdnav.planning.reference import distances_to

        super().reset(scene, episode, walkable, rng)
        self._to_goal = distances_to(self.walkable, episode.goal)
        self.cell = tuple(episode.start)
        self.position = _centre(self.cell)
        goal = self.subgoal(self.cell)
        d = goal - self.position
        self.heading = float(np.arctan2(d[1], d[0])) if d.any() else 0.0
        self.positions = [self.position.copy()]  # one per step, beside the robot's cells

    def steps_to_goal(self, cell) -> float:
        """Shortest walkable path from ``cell`` to the goal, in steps (no pedestrians)."""
        return float(self._to_goal[tuple(cell)])

    def subgoal(self, cell) -> np.ndarray:
        """The (sub)goal in continuous cell units ``(x, y)``: the farthest cell,
        at most ``subgoal_distance`` steps along the shortest walkable path,
        that the robot can see in a straight line of walkable cells."""
        start = cell = tuple(cell)
        best = cell
        for _ in range(self.subgoal_distance):
            if self._to_goal[cell] <= 0 or not np.isfinite(self._to_goal[cell]):
                break
            options = [tuple(c) for c in grid.neighbours(cell, self.walkable)]
            cell = min(options, key=lambda c: (self._to_goal[c], c))
            line = grid.rasterise_segment(start, cell)
            if not self.walkable[line[:, 0], line[:, 1]].all():
                break
            best = cell
        return _centre(best)

    def observation(self, state) -> np.ndarray:
        """cadrl_ros's 75-value observation of the robot and the pedestrians at ``state.t``."""
        goal = self.subgoal(state.robot)
        to_goal = goal - self.position
        distance = float(np.hypot(*to_goal))
        parallel = to_goal / distance if distance > 1e-8 else np.array([1.0, 0.0])
        orthogonal = np.array([-parallel[1], parallel[0]])
        obs = np.zeros(INPUT_SIZE)
        obs[1:5] = (distance, _wrap(self.heading - np.arctan2(parallel[1], parallel[0])),
                    self.pref_speed, self.radius)
        _, past = self.scene.history(state.t)
        if len(past):
            position = past[:, -1] / 30.0  # px -> cell units, (x, y)
            velocity = (past[:, -1] - past[:, -2]) / 30.0
            relative = position - self.position
            centres = np.hypot(relative[:, 0], relative[:, 1])
            gap = centres - self.radius - self.pedestrian_radius
            seen = np.flatnonzero(centres <= self.sensing_horizon)
            # Farthest first, the closest last: keep the 10 closest.
            seen = seen[np.argsort(-gap[seen], kind="stable")][-N_OTHER:]
            block = np.column_stack([
                relative[seen] @ parallel, relative[seen] @ orthogonal,
                velocity[seen] @ parallel, velocity[seen] @ orthogonal,
                np.full(len(seen), self.pedestrian_radius),
                np.full(len(seen), self.radius + self.pedestrian_radius), gap[seen],
            ])
            obs[0] = len(seen)
            obs[1 + HOST_SIZE : 1 + HOST_SIZE + block.size] = block.ravel()
        return obs

    def act(self, state) -> int:
        action = self._act(state)
        self.positions.append(self.position.copy())
        return action

    def _act(self, state) -> int:
        if tuple(state.robot) != self.cell:  # the simulator refused the last move
            self.cell = tuple(state.robot)
            self.position = _centre(self.cell)
        with torch.no_grad():
            policy, _ = self.network(self.observation(state)[None])
        speed, turn = ACTIONS[int(torch.argmax(policy[0]))]
        heading = float(_wrap(self.heading + turn))
        moved = self.position + speed * self.pref_speed * np.array([np.cos(heading),
                                                                    np.sin(heading)])
        cell = _cell_of(moved)
        self.heading = heading
        if cell != self.cell and not self.walkable[cell]:
            # The network cannot see walls: the move is not taken and the
            # robot turns in place towards its sub-goal, which it can see.
            d = self.subgoal(self.cell) - self.position
            self.heading = float(np.arctan2(d[1], d[0])) if d.any() else heading
            return 0
        self.position = moved
        previous, self.cell = self.cell, cell
        return action_towards(previous, cell) if cell != previous else 0


def _centre(cell) -> np.ndarray:
    return np.array([cell[1] + 0.5, cell[0] + 0.5])


def _cell_of(position) -> tuple[int, int]:
    col = int(np.clip(np.floor(position[0]), 0, grid.N_COLS - 1))
    row = int(np.clip(np.floor(position[1]), 0, grid.N_ROWS - 1))
    return (row, col)

