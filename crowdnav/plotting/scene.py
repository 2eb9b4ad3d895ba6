"""The scene in pixels: the reference frame, the grid and masks on it, a
history's features, forecast paths, and an episode animated."""

from __future__ import annotations

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation

from crowdnav import features, grid
from crowdnav.data import DataError, get_data_home
from crowdnav.plotting.style import COLORS, STYLE, predictor_color, subplots

__all__ = [
    "animate_episode",
    "animation_html",
    "draw_grid",
    "draw_mask",
    "draw_paths",
    "feature_panels",
    "show_frame",
]


def show_frame(ax, data_home=None, alpha: float = 1.0):
    """Draw the Grand Central reference frame (1920x1080 px) on ``ax``.

    The axes use pixel coordinates with y pointing down, as the annotations do.
    """
    path = get_data_home(data_home) / "grand-central" / "reference.jpg"
    if not path.is_file():
        raise DataError(
            f"{path} is missing; run `crowdnav fetch grand-central` or set CROWDNAV_DATA.", path
        )
    image = plt.imread(path)
    ax.imshow(image, extent=(0, grid.WIDTH_PX, grid.HEIGHT_PX, 0), alpha=alpha)
    ax.set_xlim(0, grid.WIDTH_PX)
    ax.set_ylim(grid.HEIGHT_PX, 0)
    ax.set_axis_off()
    return ax


def draw_grid(ax, color: str = "white", linewidth: float = 0.4, alpha: float = 0.6):
    """Overlay the 64x36 cell boundaries (paper, Fig. 2) on pixel axes."""
    xs = np.arange(0, grid.WIDTH_PX + 1, grid.CELL_PX)
    ys = np.arange(0, grid.HEIGHT_PX + 1, grid.CELL_PX)
    ax.vlines(xs, 0, grid.HEIGHT_PX, colors=color, linewidth=linewidth, alpha=alpha)
    ax.hlines(ys, 0, grid.WIDTH_PX, colors=color, linewidth=linewidth, alpha=alpha)
    return ax


def draw_mask(ax, mask, color: str = "black", alpha: float = 0.6, edge: str = "#E69F00"):
    """Shade the cells where ``mask`` is False (e.g. non-walkable) on pixel axes,
    and outline the cells where it is True."""
    mask = np.asarray(mask, bool)
    rgba = np.zeros((*grid.SHAPE, 4))
    rgba[..., :3] = mpl.colors.to_rgb(color)
    rgba[..., 3] = np.where(mask, 0.0, alpha)
    ax.imshow(rgba, extent=(0, grid.WIDTH_PX, grid.HEIGHT_PX, 0), interpolation="nearest")
    # Trace cell edges exactly: upsample so each cell is a 2x2 block, then
    # contour at the half level between the blocks.
    fine = np.kron(mask.astype(float), np.ones((2, 2)))
    xs = (np.arange(fine.shape[1]) + 0.5) * grid.CELL_PX / 2
    ys = (np.arange(fine.shape[0]) + 0.5) * grid.CELL_PX / 2
    ax.contour(xs, ys, fine, levels=[0.5], colors=edge, linewidths=1.0)
    return ax


def feature_panels(past_px, title: str = ""):
    """The paper's Fig. 3: the features of one 5-point history, in four panels.

    Top left the grid coordinates of the five points, top right the
    distance between neighbouring points, bottom left each point relative
    to the previous one, bottom right the movement angle of each step.

    Parameters
    ----------
    past_px : array_like, shape (5, 2)
        px positions, oldest first.

    Returns
    -------
    matplotlib.figure.Figure
    """
    past_px = np.asarray(past_px, dtype=np.float64)
    f = dict(zip(features.FEATURE_NAMES, features.features(past_px[None])[0]))
    g = past_px / grid.CELL_PX
    fig, axes = subplots(2, 2, figsize=(9, 6.5))
    ax = axes[0, 0]
    ax.plot(g[:, 0], g[:, 1], "o-", color=COLORS["pedestrian"])
    for i, (x, y) in enumerate(g, start=1):
        ax.annotate(f"{i}", (x, y), textcoords="offset points", xytext=(4, 4))
    ax.set(xlabel="x (cells)", ylabel="y (cells)", title="absolute coordinates x_i, y_i")
    ax.invert_yaxis()
    ax.set_aspect("equal", adjustable="datalim")
    ax = axes[0, 1]
    steps = np.arange(1, 5)
    ax.bar(steps, [f[f"s{j}"] for j in steps], color=COLORS["pedestrian"])
    ax.axhline(f["s_mean"], color=COLORS["robot"], ls="--", label=f"mean {f['s_mean']:.2f}")
    ax.set(xlabel="step j", ylabel="cells", title="step lengths s_j (speed)")
    ax.legend()
    ax = axes[1, 0]
    ax.axhline(0, color="grey", lw=0.6)
    ax.axvline(0, color="grey", lw=0.6)
    for j in steps:
        ax.annotate("", (f[f"dx{j}"], f[f"dy{j}"]), (0, 0),
                    arrowprops={"arrowstyle": "->", "color": COLORS["pedestrian"]})
        ax.annotate(f"{j}", (f[f"dx{j}"], f[f"dy{j}"]), textcoords="offset points",
                    xytext=(3, 3))
    lim = max(1.0, max(abs(f[f"d{a}{j}"]) for a in "xy" for j in steps)) * 1.3
    ax.set(xlim=(-lim, lim), ylim=(lim, -lim), xlabel="dx (cells)", ylabel="dy (cells)",
           title="relative to the previous point dx_j, dy_j")
    ax.set_aspect("equal")
    ax = axes[1, 1]
    ax.plot(steps, np.degrees([f[f"th{j}"] for j in steps]), "o-", color=COLORS["pedestrian"])
    ax.set(xlabel="step j", ylabel="degrees", title="movement angle th_j (image y points down)",
           xticks=steps)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def draw_paths(ax, past, true, predicted: dict, colors: dict | None = None):
    """Past (grey), true future (black) and each predictor's future on pixel axes.

    Parameters
    ----------
    past, true : ndarray, shape (n, 5, 2)
    predicted : dict of str to ndarray (n, 5, 2)
    """
    colors = colors or {}
    cycle = iter(STYLE["axes.prop_cycle"].by_key()["color"])
    # Forecasts often lie on top of one another: each predictor gets its own
    # line style and marker, so that one hidden under another still shows.
    styles = iter([("--", "s"), (":", "^"), ("-.", "D"), ((0, (5, 1, 1, 1)), "v")] * 4)
    for i in range(len(past)):
        ax.plot(*past[i].T, "-", color="0.45", lw=2, alpha=0.7, label="past" if i == 0 else None)
        ax.plot(*np.vstack([past[i, -1:], true[i]]).T, "-o", color="black", ms=2, lw=1.2,
                label="recorded" if i == 0 else None)
    for name, pred in predicted.items():
        color = colors.get(name) or predictor_color(name) or next(cycle)
        line, marker = next(styles)
        for i in range(len(past)):
            ax.plot(*np.vstack([past[i, -1:], pred[i]]).T, linestyle=line, marker=marker,
                    markevery=[len(pred[i])], ms=4, color=color, lw=1.4,
                    label=name if i == 0 else None)
    return ax


def animate_episode(scene, robot_cells, goal, start_step: int, blocked=None, data_home=None,
                    interval: int = 250, max_frames: int | None = None, walkable=None,
                    title_text: str = ""):
    """An episode as a :class:`matplotlib.animation.FuncAnimation`.

    Parameters
    ----------
    scene : crowdnav.sim.Scene
    robot_cells : list of (int, int)
        The robot's cell at each step (``run_episode(..., trace=True)``).
    goal : (int, int)
    start_step : int
    blocked : list of ndarray (36, 64), optional
        The cells the policy treated as obstacles at each step.
    max_frames : int, optional
        Animate only the first steps (keeps a notebook small).
    walkable : ndarray of bool (36, 64), optional
        Shade the cells the robot may not enter (the walls of the mask).
    title_text : str
        Put before the step counter of each frame (e.g. the policy's name).

    Show it in a notebook with ``IPython.display.HTML(animation_html(anim))``.
    """
    fig, ax = subplots(figsize=(8, 4.7))
    show_frame(ax, data_home, alpha=0.45)
    if walkable is not None:
        draw_mask(ax, walkable, alpha=0.35)
    shade = np.zeros((*grid.SHAPE, 4))
    overlay = ax.imshow(shade, extent=(0, grid.WIDTH_PX, grid.HEIGHT_PX, 0),
                        interpolation="nearest")
    people = ax.scatter([], [], s=14, color=COLORS["pedestrian"])
    centre = grid.cell_center_px(np.array(robot_cells))
    trail, = ax.plot([], [], "-", color=COLORS["robot"], lw=1.5)
    robot = ax.scatter([], [], s=60, marker="s", color=COLORS["robot"], zorder=5)
    g = grid.cell_center_px(goal)
    ax.scatter([g[0]], [g[1]], s=90, marker="*", color=COLORS["goal"], zorder=5)
    title = ax.set_title("")
    prefix = f"{title_text}: " if title_text else ""

    def draw(i):
        t = start_step + i
        people.set_offsets(scene.trajectories.at_step(t).xy)
        robot.set_offsets(centre[i : i + 1])
        trail.set_data(centre[: i + 1, 0], centre[: i + 1, 1])
        rgba = np.zeros((*grid.SHAPE, 4))
        if blocked is not None and i < len(blocked):
            rgba[..., :3] = mpl.colors.to_rgb(COLORS["prediction"])
            rgba[..., 3] = 0.55 * blocked[i]
        overlay.set_data(rgba)
        title.set_text(f"{prefix}step {t} (robot step {i})")
        return people, robot, trail, overlay, title

    frames = len(robot_cells) if max_frames is None else min(max_frames, len(robot_cells))
    anim = animation.FuncAnimation(fig, draw, frames=frames, interval=interval, blit=False)
    plt.close(fig)
    return anim


def animation_html(anim, dpi: int = 72, bbox: str = "standard") -> str:
    """An animation as self-contained HTML (``to_jshtml``; no ffmpeg needed),
    with its frames at ``dpi`` and as JPEG (the photograph behind the grid
    takes several times the bytes as PNG), so the notebook stays small."""
    with mpl.rc_context({"savefig.dpi": dpi, "savefig.bbox": bbox,
                         "animation.frame_format": "jpeg"}):
        return anim.to_jshtml()
