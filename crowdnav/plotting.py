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

from crowdnav import grid

__all__ = [
    "COLORS",
    "STYLE",
    "draw_grid",
    "draw_mask",
    "figures_dir",
    "save_table",
    "savefig",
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
    """:func:`matplotlib.pyplot.subplots` in the house style."""
    with mpl.rc_context(STYLE):
        return plt.subplots(*args, **kwargs)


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
        fig.savefig(path, format=fmt, metadata=metadata)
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
    df.to_csv(csv, index=index)
    shown = df.map(lambda v: _format_number(v, digits))
    md.write_text(shown.to_markdown(index=index, disable_numparse=True) + "\n")
    tex.write_text(shown.to_latex(index=index))
    return [csv, md, tex]


def _format_number(value, digits: int):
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
    from crowdnav.data import data_home as locate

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
    for i in range(len(past)):
        ax.plot(*past[i].T, "-", color="0.85", lw=2)
        ax.plot(*np.vstack([past[i, -1:], true[i]]).T, "-o", color="black", ms=2, lw=1.2,
                label="recorded" if i == 0 else None)
    for name, pred in predicted.items():
        color = colors.get(name) or next(cycle)
        for i in range(len(past)):
            ax.plot(*np.vstack([past[i, -1:], pred[i]]).T, "--", color=color, lw=1.2,
                    label=name if i == 0 else None)
    return ax
