"""One plotting style, and the only way figures and tables leave a notebook.

Every figure goes through :func:`savefig` and every table through
:func:`save_table`, into :func:`figures_dir` (``figures/`` in the checkout
unless ``$CROWDNAV_FIGURES`` or :func:`set_figures_dir` says otherwise), so
that ``crowdnav reproduce`` can redirect a smoke run away from the committed
full-scale results.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from crowdnav import cache, grid, sim

__all__ = [
    "COLLISION_CASES",
    "COLORS",
    "STYLE",
    "collision_types",
    "draw_grid",
    "dstar_state",
    "draw_mask",
    "figures_dir",
    "format_number",
    "horizon_lines",
    "quality_vs_navigation",
    "results_bars",
    "save_table",
    "savefig",
    "selection_bars",
    "set_figures_dir",
    "show_frame",
    "subplots",
    "use_style",
]

STYLE = {
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "savefig.bbox": "tight",
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": False,
    "legend.frameon": False,
    "image.cmap": "viridis",
    "axes.prop_cycle": mpl.cycler(
        color=["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442",
               "#000000"]
    ),
}
"""rcParams of the house style (Okabe-Ito colours, which survive colour blindness)."""

COLORS = {
    "robot": "#D55E00",
    "pedestrian": "#0072B2",
    "goal": "#009E73",
    "prediction": "#CC79A7",
    "obstacle": "#444444",
}

_figures_dir: Path | None = None


def use_style() -> None:
    """Apply :data:`STYLE` to matplotlib's rcParams (call once in a notebook)."""
    mpl.rcParams.update(STYLE)


def subplots(*args, **kwargs):
    """:func:`matplotlib.pyplot.subplots` in the house style.

    The style applies to this figure only (through :func:`matplotlib.rc_context`).
    """
    with mpl.rc_context(STYLE):
        fig, axes = plt.subplots(*args, **kwargs)
        # The first figure of a Jupyter kernel loads the inline backend, which
        # turns interactive mode on; leaving the context would restore the
        # mode of before (off), and no later figure would be shown.
        interactive = mpl.is_interactive()
    mpl.interactive(interactive)
    return fig, axes


def set_figures_dir(path: os.PathLike | str | None) -> None:
    """Send later figures and tables to ``path`` (None: back to the default)."""
    global _figures_dir
    _figures_dir = Path(path).absolute() if path is not None else None


def figures_dir() -> Path:
    """Where :func:`savefig` writes: :func:`set_figures_dir`, else
    ``$CROWDNAV_FIGURES``, else ``figures/`` in the checkout."""
    if _figures_dir is not None:
        return _figures_dir
    env = os.environ.get("CROWDNAV_FIGURES")
    if env:
        return Path(env).absolute()
    from crowdnav.data import _checkout_root

    return _checkout_root() / "figures"


def _target(name: str, suffix: str) -> Path:
    if not name or Path(name).name != name:
        raise ValueError(f"a figure or table name is a plain file name, got {name!r}")
    folder = figures_dir()
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"{name}{suffix}"


def savefig(fig, name: str, formats=("png",)) -> list[Path]:
    """Write ``fig`` as ``<figures_dir>/<name>.<format>`` for each format.

    The files carry no creation date or software version, so that a rerun
    that draws the same figure writes the same bytes.

    Returns
    -------
    list of pathlib.Path
    """
    paths = []
    for fmt in formats:
        path = _target(name, f".{fmt}")
        metadata = {"Software": None} if fmt == "png" else {"Creator": None}
        if fmt in ("pdf", "svg"):
            metadata["Date"] = None
        with cache.atomic_write(path, suffix=f".{fmt}") as tmp:  # never a half-written figure
            fig.savefig(tmp, format=fmt, metadata=metadata)
        paths.append(path)
    return paths


def save_table(df, name: str, digits: int = 4, index: bool = False) -> list[Path]:
    """Write a :class:`pandas.DataFrame` as CSV, Markdown and LaTeX.

    ``digits`` significant digits in the Markdown and LaTeX copies; the CSV
    keeps full precision.

    Returns
    -------
    list of pathlib.Path
        The ``.csv``, ``.md`` and ``.tex`` files.
    """
    csv, md, tex = (_target(name, s) for s in (".csv", ".md", ".tex"))
    cache.write_text(csv, df.to_csv(index=index))
    shown = df.map(lambda v: format_number(v, digits))
    cache.write_text(md, shown.to_markdown(index=index, disable_numparse=True) + "\n")
    cache.write_text(tex, shown.to_latex(index=index))
    return [csv, md, tex]


def format_number(value, digits: int):
    """Integers as integers; other floats to ``digits`` significant digits
    but never in exponent form for numbers a table would print in full."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return value
    if isinstance(value, (int, np.integer)) or float(value).is_integer():
        return f"{int(value)}" if np.isfinite(value) else f"{value}"
    if not np.isfinite(value):
        return f"{value}"
    if abs(value) >= 10 ** (digits - 1):
        return f"{value:.0f}"
    return f"{value:.{digits}g}"


def show_frame(ax, data_home=None, alpha: float = 1.0):
    """Draw the Grand Central reference frame (1920x1080 px) on ``ax``.

    The axes use pixel coordinates with y pointing down, as the annotations do.
    """
    from crowdnav.data import DataError
    from crowdnav.data import get_data_home as locate

    path = locate(data_home) / "grand-central" / "reference.jpg"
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
    from crowdnav import features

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
        color = colors.get(name) or next(cycle)
        line, marker = next(styles)
        for i in range(len(past)):
            ax.plot(*np.vstack([past[i, -1:], pred[i]]).T, linestyle=line, marker=marker,
                    markevery=[len(pred[i])], ms=4, color=color, lw=1.4,
                    label=name if i == 0 else None)
    return ax


def collision_diagram(ax, robot_before, robot_after, ped_before, ped_after, title: str = ""):
    """One panel of the paper's Fig. 7: robot (red) and pedestrian (blue) at
    ``t`` (hollow) and ``t+1`` (filled) on a small patch of grid cells."""
    from matplotlib.patches import FancyArrowPatch, Rectangle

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


def collision_types(cases: dict | None = None):
    """The paper's Fig. 7 with crowdnav's two additions: one panel per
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
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    cases = COLLISION_CASES if cases is None else cases
    fig, axes = subplots(1, len(cases), figsize=(2.7 * len(cases), 3.2))
    for ax, (name, (rb, ra, pb, pa)) in zip(np.atleast_1d(axes), cases.items()):
        hits = sim.classify_collisions(rb, ra, np.array([1]), np.array([pb]), np.array([1]),
                                       np.array([pa]))
        found = [k for k, v in hits._asdict().items() if v] or ["nothing"]
        collision_diagram(ax, rb, ra, pb, pa, title=f"{name}: counted as {', '.join(found)}")
    handles = [Patch(fc=COLORS["robot"], alpha=0.8, label="robot at t+1"),
               Patch(fill=False, ec=COLORS["robot"], ls="--", lw=2, label="robot at t"),
               Patch(fc=COLORS["pedestrian"], alpha=0.8, label="pedestrian at t+1"),
               Patch(fill=False, ec=COLORS["pedestrian"], ls="--", lw=2, label="pedestrian at t"),
               Line2D([], [], color="0.3", marker=">", label="move from t to t+1")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8,
               bbox_to_anchor=(0.5, -0.04))
    return fig


def dstar_state(ax, state: dict, walkable, start, goal, path=(), blocked=(), changed=(),
                title: str = ""):
    """One moment of a D* Lite search on a small grid: each cell shows ``g``
    (top) and ``rhs`` (bottom), the cells in the queue are shaded, the
    blocked cells crossed, the repaired cells outlined and the path drawn.

    Parameters
    ----------
    ax : matplotlib Axes
    state : dict
        :meth:`crowdnav.planning.DStarLite.state`.
    walkable : ndarray of bool
    start, goal : (int, int)
    path, blocked, changed : sequences of (int, int)
    """
    from matplotlib.patches import Rectangle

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
    from matplotlib import animation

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


def network_diagram(ax, layers, title: str = ""):
    """Draw a feed-forward network as a column of labelled boxes (paper, Figs. 4-5).

    Parameters
    ----------
    layers : list of (str, str)
        ``(name, size)`` from input to output; a name containing ``|``
        splits a row into side-by-side boxes (e.g. two heads).
    """
    from matplotlib.patches import FancyBboxPatch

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
    """The paper's Fig. 6: a continuous path (cell units, ``(x, y)``) and the
    grid cells it is mapped to; a step that stays inside its cell is marked
    as a stationary step."""
    from matplotlib.patches import Rectangle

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


def _error_bars(results, stat):
    values = results[stat].to_numpy(float)
    low = results[f"{stat} low"].to_numpy(float)
    high = results[f"{stat} high"].to_numpy(float)
    return values, np.vstack([values - low, high - values])


def results_bars(axes, results, title: str = ""):
    """Delay and collisions per method, from :func:`crowdnav.results.table`.

    ``axes``: two axes.  Left, the delay with its 95% interval and the paper's
    delay as a white diamond; right, SR, SP and MRP side by side with their
    intervals, on a log scale (they span four orders of magnitude), with the
    paper's counts as white diamonds (a marker, not a whisker, so that it is
    not read as an error bar).  Rows without paper values get no diamond.
    """
    paper_marker = {"marker": "D", "color": "black", "mfc": "white", "mew": 1.2,
                    "linestyle": "none", "zorder": 3}
    names = list(results.index)
    y = np.arange(len(names))
    ax = axes[0]
    values, err = _error_bars(results, "delay (%)")
    ax.barh(y, values, xerr=err, color="#4C72B0", alpha=0.85, capsize=2)
    ax.plot(results["delay (%) (paper)"].to_numpy(float), y, ms=6, label="paper",
            **paper_marker)
    ax.set_yticks(y, names)
    ax.invert_yaxis()
    ax.set(xlabel="delay (%)", title=title)
    ax.legend(loc="lower right")
    ax = axes[1]
    kinds = [("SR", "#55A868"), ("SP", "#C44E52"), ("MRP", "#8172B2")]
    width = 0.27
    for i, (kind, color) in enumerate(kinds):
        offset = (i - 1) * width
        values, err = _error_bars(results, kind)
        ax.barh(y + offset, values + 1, xerr=err, height=width, color=color, label=kind,
                capsize=1.5)
        ax.plot(results[f"{kind} (paper)"].to_numpy(float) + 1, y + offset, ms=4,
                label="paper" if i == 0 else None, **paper_marker)
    ax.set_xscale("log")
    ax.set_yticks(y, [""] * len(names))
    ax.invert_yaxis()
    ax.set(xlabel="collisions + 1 (white diamonds: the paper)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    return axes


def quality_vs_navigation(axes, sweep, predictors, stats=("MRP", "delay (%)")):
    """Navigation against prediction quality: the noisy oracle as a curve with
    its 95% band, the real predictors as labelled points.

    Parameters
    ----------
    axes : sequence of matplotlib axes, one per statistic
    sweep, predictors : pandas.DataFrame
        :func:`crowdnav.results.table` rows with a ``hit rate`` column: the
        oracle at each ``p``, and the real predictors.
    """
    sweep = sweep.sort_values("hit rate")
    for ax, stat in zip(axes, stats):
        ax.fill_between(sweep["hit rate"].astype(float), sweep[f"{stat} low"].astype(float),
                        sweep[f"{stat} high"].astype(float), color="0.8", label="95% interval")
        ax.plot(sweep["hit rate"], sweep[stat], "-o", color="0.3", ms=4,
                label="noisy oracle (p = hit rate)")
        for i, (name, row) in enumerate(predictors.iterrows()):
            color = f"C{i}"
            ax.errorbar(row["hit rate"], row[stat],
                        yerr=[[row[stat] - row[f"{stat} low"]], [row[f"{stat} high"] - row[stat]]],
                        fmt="s", color=color, ms=6, capsize=2, label=name)
        ax.set(xlabel="next-step hit rate (share of occupied cells forecast)", ylabel=stat)
        if stat != "delay (%)":
            ax.set_yscale("symlog", linthresh=10)
    axes[0].legend(fontsize=8)
    return axes


def horizon_lines(ax, results, stat: str):
    """A statistic against the horizon, one line per predictor.

    ``results``: :func:`crowdnav.results.table` rows with ``predictor`` and
    ``horizon`` columns.
    """
    for name, rows in results.groupby("predictor", sort=False):
        rows = rows.sort_values("horizon")
        h = rows["horizon"].astype(int)
        ax.errorbar(h, rows[stat].astype(float),
                    yerr=[rows[stat] - rows[f"{stat} low"], rows[f"{stat} high"] - rows[stat]],
                    fmt="-o", capsize=3, label=name)
    ax.set(xlabel="horizon (steps of prediction used)", ylabel=stat, xticks=[1, 2, 3, 4, 5])
    ax.legend(fontsize=8)
    return ax


def ladder_lines(axes, ladder, paper: dict | None = None, stats=("delay (%)", "collisions"),
                 marks: dict | None = None):
    """The ladder from the authors' protocol to crowdnav's: each statistic
    per rung, one line per robot, with its bootstrap interval.

    Parameters
    ----------
    axes : sequence of matplotlib Axes
        One per statistic.
    ladder : pandas.DataFrame
        :func:`crowdnav.ladder.summarise` rows (``rung, name, robot`` and
        each statistic with ``low`` / ``high``).
    paper : dict, optional
        Robot -> {statistic: the paper's value}, drawn as a dotted line in
        the robot's colour.
    marks : dict, optional
        ``{rung: text}``: a dashed line just before each such rung, with its
        text (:data:`crowdnav.ladder.RUNG_MARKS`).
    """
    names = ladder.drop_duplicates("rung").set_index("rung")["name"]
    for ax, stat in zip(axes, stats):
        for i, (robot, rows) in enumerate(ladder.groupby("robot", sort=False)):
            rows = rows.sort_values("rung")
            # A robot whose last rung runs a real predictor says so in the legend.
            others = [m for m in dict.fromkeys(rows.get("method", rows["robot"])) if m != robot]
            label = robot + (f" (rung {int(rows['rung'].max())}: {others[-1].split(' (')[0]})"
                             if others else "")
            x = rows["rung"].astype(int) + (i - 1.5) * 0.08  # side by side, not on top
            line = ax.errorbar(x, rows[stat].astype(float),
                               yerr=[rows[stat] - rows[f"{stat} low"],
                                     rows[f"{stat} high"] - rows[stat]],
                               fmt="-o", ms=4, capsize=2, label=label)
            if paper and stat in paper.get(robot, {}):
                ax.axhline(paper[robot][stat], ls=":", lw=1, color=line[0].get_color())
        for rung, text in (marks or {}).items():
            if rung in names.index:
                ax.axvline(rung - 0.5, color="0.4", ls="--", lw=0.9)
                ax.text(rung - 0.45, 1.0, text, transform=ax.get_xaxis_transform(), fontsize=7,
                        va="top", ha="left", rotation=90, color="0.3")
        ax.set_xticks(names.index, [f"{r} {n}" for r, n in names.items()], rotation=40,
                      ha="right", fontsize=8)
        ax.set_ylabel(stat)
        ax.set_yscale("symlog", linthresh=10 if stat != "delay (%)" else 2)
        ax.set_ylim(bottom=min(0.0, float(ladder[f"{stat} low"].min())))
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8, title="dotted: the paper", title_fontsize=8)
    return axes


def selection_bars(axes, table, stats=("delay (%)", "collisions per 1000")):
    """The authors' 975 published episodes against all their generator's
    candidates: per robot, the two episode sets side by side with their
    bootstrap intervals, and the paper's value as a white diamond.

    Parameters
    ----------
    axes : sequence of matplotlib Axes
        One per statistic.
    table : pandas.DataFrame
        :func:`crowdnav.ladder.selection_table` rows.
    stats : sequence of str
        Columns of ``table`` with ``low`` / ``high`` (and ``(paper)``).
    """
    robots = list(dict.fromkeys(table["robot"]))
    sets = list(dict.fromkeys(table["episodes"]))
    x = np.arange(len(robots))
    width = 0.8 / len(sets)
    colors = STYLE["axes.prop_cycle"].by_key()["color"]
    for ax, stat in zip(axes, stats):
        for i, name in enumerate(sets):
            rows = table[table["episodes"] == name].set_index("robot").loc[robots]
            values, err = _error_bars(rows, stat)
            offset = (i - (len(sets) - 1) / 2) * width
            ax.bar(x + offset, values, width, yerr=err, capsize=3, color=colors[i],
                   alpha=0.85, label=name)
            paper = f"{stat} (paper)"
            if paper in rows and rows[paper].notna().any():
                ax.plot(x + offset, rows[paper].to_numpy(float), "D", color="black",
                        mfc="white", ms=6, mew=1.5, linestyle="none", zorder=3,
                        label="paper" if i == 0 else None)
        ax.set_xticks(x, robots)
        ax.set_ylabel(stat if stat != "collisions per 1000" else "collisions per 1000 finished")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    return axes


def cnn_learning_curves(ax, histories: dict, kept: dict | None = None):
    """Behavior-CNN's training and validation loss per epoch, one colour per
    protocol, with the kept (best) epoch marked by a star.

    ``histories``: protocol -> history (``epoch, train loss, validation loss``);
    ``kept``: protocol -> the epoch whose weights were kept.
    """
    for i, (name, h) in enumerate(histories.items()):
        colour = f"C{i}"
        ax.plot(h["epoch"], h["train loss"], "o-", ms=3, color=colour, label=f"{name}, train")
        ax.plot(h["epoch"], h["validation loss"], "s--", ms=3, color=colour,
                label=f"{name}, validation")
        best = (kept or {}).get(name)
        if best is not None and best in set(h["epoch"]):
            value = float(h.loc[h["epoch"] == best, "validation loss"].iloc[0])
            ax.plot([best], [value], "*", ms=12, color=colour, mec="k",
                    label=f"{name}, kept (epoch {best})")
    ax.set(xlabel="epoch", ylabel="masked squared error", yscale="log")
    ax.legend(fontsize=7)


def seed_learning_curves(axes, logs: dict, paper_budget: int | None = None,
                         stopped: dict | None = None, stats=("MRP", "SP", "delay (%)")):
    """Validation statistics of several seeds' trainings: each seed thin, and
    while every seed is still training, the mean over seeds (black) and the
    band from the lowest to the highest seed; the paper's budget (dotted) and
    each seed's stopping point (a cross) marked.

    ``logs``: seed -> training log (``episodes`` and the statistics), one row
    per validation; the k-th validations of the seeds are compared with each
    other (their episode counts can differ by the few episodes that end at
    once in the parallel environments).  ``stopped``: seed -> ``{"episodes": ...}``.
    """
    logs = {seed: log.reset_index(drop=True) for seed, log in logs.items()}
    shared = min(len(log) for log in logs.values())  # validations every seed has
    x = pd.concat({s: log["episodes"][:shared] for s, log in logs.items()}, axis=1).mean(axis=1)
    for ax, stat in zip(axes, stats):
        for seed, log in logs.items():
            ax.plot(log["episodes"], log[stat].astype(float), lw=0.8, alpha=0.7,
                    label=f"seed {seed}")
            stop = (stopped or {}).get(seed)
            if stop is not None and stop["episodes"] in set(log["episodes"]):
                ax.plot([stop["episodes"]],
                        [float(log.loc[log["episodes"] == stop["episodes"], stat].iloc[-1])],
                        "x", ms=8, color="k")
        joined = pd.concat({s: log[stat][:shared].astype(float) for s, log in logs.items()},
                           axis=1)
        if joined.shape[1] > 1:
            ax.fill_between(x, joined.min(axis=1), joined.max(axis=1), color="0.5", alpha=0.2,
                            lw=0, label="lowest to highest seed")
            ax.plot(x, joined.mean(axis=1), "k-", lw=1.6, label="mean over seeds")
        if paper_budget:
            ax.axvline(paper_budget, color="0.4", ls=":", lw=1, label="the paper's budget")
        ax.set(xlabel="training episodes", ylabel=f"{stat} (validation)")
    axes[0].plot([], [], "x", color="k", label="where a seed stopped")
    axes[0].legend(fontsize=7)
