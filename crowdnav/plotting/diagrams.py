"""Explanatory diagrams of the paper's figures: the collision types (Fig. 8),
D* Lite's state, the networks (Figs. 4-6), continuous moves on the grid (Fig. 7)."""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Patch, Rectangle

from crowdnav import sim
from crowdnav.plotting.style import COLORS, subplots

__all__ = [
    "COLLISION_CASES",
    "collision_diagram",
    "collision_types",
    "continuous_to_grid",
    "dstar_legend",
    "dstar_state",
    "network_diagram",
]


def collision_diagram(ax, robot_before, robot_after, ped_before, ped_after, title: str = ""):
    """One panel of the paper's Fig. 8: robot (red) and pedestrian (blue) at
    ``t`` (hollow) and ``t+1`` (filled) on a small patch of grid cells."""
    cells = np.array([robot_before, robot_after] + [c for c in (ped_before, ped_after) if c])
    r0, c0 = cells.min(axis=0) - 1
    r1, c1 = cells.max(axis=0) + 1
    for r in range(r0, r1 + 2):
        ax.plot([c0, c1 + 1], [r, r], color="0.8", lw=0.8)
    for c in range(c0, c1 + 2):
        ax.plot([c, c], [r0, r1 + 1], color="0.8", lw=0.8)
    for before, after, color, inset in ((robot_before, robot_after, COLORS["robot"], 0.12),
                                        (ped_before, ped_after, COLORS["pedestrian"], 0.26)):
        size = 1 - 2 * inset
        if before:
            ax.add_patch(Rectangle((before[1] + inset, before[0] + inset), size, size,
                                   fill=False, ec=color, lw=2, ls="--"))
        ax.add_patch(Rectangle((after[1] + inset, after[0] + inset), size, size,
                               fc=color, alpha=0.8))
        if before and tuple(before) != tuple(after):
            ax.add_patch(FancyArrowPatch((before[1] + 0.5, before[0] + 0.5),
                                         (after[1] + 0.5, after[0] + 0.5),
                                         arrowstyle="->", mutation_scale=12, color=color))
    ax.set_xlim(c0, c1 + 1)
    ax.set_ylim(r1 + 1, r0)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title(title)
    return ax


COLLISION_CASES = {
    # name: (robot at t, robot at t+1, pedestrian at t, pedestrian at t+1), (row, col)
    "SR": ((1, 1), (1, 1), (1, 0), (1, 1)),
    "SP": ((1, 1), (1, 2), (1, 2), (1, 2)),
    "MRP": ((1, 1), (1, 2), (0, 2), (1, 2)),
    "held": ((1, 1), (1, 1), (1, 1), (1, 1)),
    "swaps": ((1, 1), (1, 2), (1, 2), (1, 1)),
}
"""One configuration per collision type of :func:`crowdnav.sim.classify_collisions`."""

COLLISION_WORDS = {
    "SR": "robot stays,\npedestrian steps in",
    "SP": "robot steps onto\na standing pedestrian",
    "MRP": "both move\ninto one cell",
    "held": "both stay\nin one cell",
    "swaps": "they trade cells\n(none shared at t+1)",
}
"""What happens in each panel of :func:`collision_types`, in words."""


def collision_types(cases: dict | None = None):
    """The paper's Fig. 8 with crowdnav's two additions: one panel per
    collision type, each titled by what :func:`crowdnav.sim.classify_collisions`
    returns for it, so that the figure cannot drift from the simulator.

    Parameters
    ----------
    cases : dict, optional
        ``{label: (robot_before, robot_after, ped_before, ped_after)}``;
        default :data:`COLLISION_CASES`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    cases = COLLISION_CASES if cases is None else cases
    fig, axes = subplots(1, len(cases), figsize=(2.7 * len(cases), 3.2))
    for ax, (name, (rb, ra, pb, pa)) in zip(np.atleast_1d(axes), cases.items()):
        hits = sim.classify_collisions(rb, ra, np.array([1]), np.array([pb]), np.array([1]),
                                       np.array([pa]))
        found = [k for k, v in hits._asdict().items() if v] or ["nothing"]
        # The situation in words; the simulator's verdict under it, so that the
        # figure cannot drift from crowdnav.sim.
        collision_diagram(ax, rb, ra, pb, pa, title=f"{COLLISION_WORDS.get(name, name)}\n"
                                                    f"sim: {', '.join(found)}")
    handles = [Patch(fc=COLORS["robot"], alpha=0.8, label="robot at t+1"),
               Patch(fill=False, ec=COLORS["robot"], ls="--", lw=2, label="robot at t"),
               Patch(fc=COLORS["pedestrian"], alpha=0.8, label="pedestrian at t+1"),
               Patch(fill=False, ec=COLORS["pedestrian"], ls="--", lw=2, label="pedestrian at t"),
               Line2D([], [], color="0.3", marker=">", label="move from t to t+1")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8,
               bbox_to_anchor=(0.5, -0.04))
    return fig


def dstar_state(ax, state: dict, walkable, start, goal, path=(), blocked=(), changed=(),
                title: str = "", robot=None):
    """One moment of a D* Lite search on a small grid: each cell shows ``g``
    (top) and ``rhs`` (bottom), the cells in the queue are shaded, the
    blocked cells crossed, the repaired cells outlined and the path drawn
    (:func:`dstar_legend` explains the marks).

    Parameters
    ----------
    ax : matplotlib Axes
    state : dict
        :meth:`crowdnav.planning.DStarLite.state`.
    walkable : ndarray of bool
    start, goal : (int, int)
    path, blocked, changed : sequences of (int, int)
    robot : (int, int), optional
        Where the robot stands now, when it has left ``start`` (marked R).
    """
    walkable = np.asarray(walkable, bool)
    rows, cols = walkable.shape
    fmt = lambda v: "∞" if not np.isfinite(v) else f"{v:g}"  # noqa: E731
    for r in range(rows):
        for c in range(cols):
            if not walkable[r, c]:
                ax.add_patch(Rectangle((c, r), 1, 1, color=COLORS["obstacle"]))
                continue
            if (r, c) in state["queue"]:
                ax.add_patch(Rectangle((c, r), 1, 1, color=COLORS["prediction"], alpha=0.3))
            ax.text(c + 0.5, r + 0.32, fmt(state["g"][r, c]), ha="center", va="center",
                    fontsize=8)
            ax.text(c + 0.5, r + 0.72, fmt(state["rhs"][r, c]), ha="center", va="center",
                    fontsize=6.5, color="0.4")
    for r, c in changed:
        ax.add_patch(Rectangle((c + 0.04, r + 0.04), 0.92, 0.92, fill=False,
                               ec=COLORS["goal"], lw=2))
    for r, c in blocked:
        ax.plot([c + 0.1, c + 0.9], [r + 0.1, r + 0.9], color=COLORS["robot"], lw=2)
        ax.plot([c + 0.1, c + 0.9], [r + 0.9, r + 0.1], color=COLORS["robot"], lw=2)
    if len(path):
        p = np.asarray(path, float) + 0.5
        ax.plot(p[:, 1], p[:, 0], "-", color=COLORS["pedestrian"], lw=2, alpha=0.6)
    ax.text(start[1] + 0.08, start[0] + 0.2, "S", color=COLORS["robot"], fontweight="bold")
    ax.text(goal[1] + 0.08, goal[0] + 0.2, "G", color=COLORS["goal"], fontweight="bold")
    if robot is not None and tuple(robot) != tuple(start):
        ax.text(robot[1] + 0.08, robot[0] + 0.2, "R", color=COLORS["robot"], fontweight="bold")
    for k in range(rows + 1):
        ax.plot([0, cols], [k, k], color="0.8", lw=0.6)
    for k in range(cols + 1):
        ax.plot([k, k], [0, rows], color="0.8", lw=0.6)
    ax.set_xlim(0, cols)
    ax.set_ylim(rows, 0)
    ax.set_aspect("equal")
    ax.set_xticks(np.arange(cols) + 0.5, range(cols), fontsize=7)
    ax.set_yticks(np.arange(rows) + 0.5, range(rows), fontsize=7)
    ax.set(xlabel="column", ylabel="row", title=title)
    return ax


def dstar_legend(fig, ncol: int = 6):
    """The legend of :func:`dstar_state` panels, under the figure."""
    handles = [Patch(fc=COLORS["obstacle"], label="wall (not walkable)"),
               Patch(fc=COLORS["prediction"], alpha=0.3, label="in the queue (g != rhs)"),
               Line2D([], [], color=COLORS["robot"], marker="x", ls="", markersize=9, mew=2,
                      label="blocked by a pedestrian"),
               Patch(fill=False, ec=COLORS["goal"], lw=2, label="g changed in the repair"),
               Line2D([], [], color=COLORS["pedestrian"], lw=2, alpha=0.6, label="path"),
               Patch(fill=False, ec="none", label="in a cell: g (top), rhs (bottom)")]
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=8,
               bbox_to_anchor=(0.5, -0.02), frameon=False)
    return fig


def network_diagram(ax, layers, title: str = ""):
    """Draw a feed-forward network as a column of labelled boxes (paper, Figs. 4-6).

    Parameters
    ----------
    layers : list of (str, str)
        ``(name, size)`` from input to output; a name containing ``|``
        splits a row into side-by-side boxes (e.g. two heads).
    """
    n = len(layers)
    for i, (name, size) in enumerate(layers):
        y = n - 1 - i
        parts = name.split("|")
        sizes = size.split("|")
        width = 0.9 / len(parts)
        for j, (part, part_size) in enumerate(zip(parts, sizes)):
            x = 0.05 + j * width
            ax.add_patch(FancyBboxPatch((x + 0.02, y + 0.15), width - 0.04, 0.6,
                                        boxstyle="round,pad=0.02", fc="#E8F1F8",
                                        ec=COLORS["pedestrian"]))
            ax.text(x + width / 2, y + 0.45, f"{part.strip()}\n{part_size.strip()}",
                    ha="center", va="center", fontsize=9)
        if i < n - 1:
            ax.annotate("", (0.5, y + 0.12), (0.5, y - 0.22),
                        arrowprops={"arrowstyle": "<-", "color": "0.4"})
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.2, n)
    ax.set_axis_off()
    ax.set_title(title)
    return ax


def continuous_to_grid(ax, positions, cells, title: str = ""):
    """The paper's Fig. 7: a continuous path (cell units, ``(x, y)``) and the
    grid cells it is mapped to; a step that stays inside its cell is marked
    as a stationary step."""
    positions = np.asarray(positions)
    cells = np.asarray(cells)
    c0, r0 = np.floor(positions.min(axis=0)).astype(int) - 1
    c1, r1 = np.floor(positions.max(axis=0)).astype(int) + 2
    for r in range(r0, r1 + 1):
        ax.plot([c0, c1], [r, r], color="0.85", lw=0.8)
    for c in range(c0, c1 + 1):
        ax.plot([c, c], [r0, r1], color="0.85", lw=0.8)
    for i, (r, c) in enumerate(cells):
        stayed = i > 0 and tuple(cells[i]) == tuple(cells[i - 1])
        ax.add_patch(Rectangle((c, r), 1, 1, fc=COLORS["robot"], alpha=0.12 if not stayed else 0.35,
                               ec="none"))
        if stayed:
            ax.text(c + 0.5, r + 0.5, "stay", ha="center", va="center", fontsize=7)
    ax.plot(positions[:, 0], positions[:, 1], "-o", color=COLORS["robot"], ms=3, lw=1.2,
            label="continuous path")
    # Arrows along the path say which way the robot went.
    for a, b in zip(positions[:-1:3], positions[1::3]):
        if np.hypot(*(b - a)) > 1e-6:
            ax.annotate("", xy=b, xytext=a, arrowprops={"arrowstyle": "->", "lw": 1.2,
                                                        "color": COLORS["robot"]})
    ax.plot(*positions[0], "o", color="black", ms=8, mfc="white", mew=1.5, label="start")
    ax.plot(*positions[-1], "s", color=COLORS["goal"], ms=8, label="last position shown")
    ax.add_patch(Rectangle((0, 0), 0, 0, fc=COLORS["robot"], alpha=0.12, label="cell reached"))
    ax.add_patch(Rectangle((0, 0), 0, 0, fc=COLORS["robot"], alpha=0.35,
                           label="stationary step (same cell)"))
    ax.set_xlim(c0, c1)
    ax.set_ylim(r1, r0)
    ax.set_aspect("equal")
    ax.set(xlabel="x (cells)", ylabel="y (cells)", title=title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return ax
