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
