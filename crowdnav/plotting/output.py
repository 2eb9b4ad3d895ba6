"""The only way figures and tables leave a notebook: :func:`savefig` and
:func:`save_table`, into :func:`figures_dir`."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from crowdnav import cache
from crowdnav.data import checkout_root

__all__ = ["figures_dir", "format_number", "save_table", "savefig", "set_figures_dir"]


_figures_dir: Path | None = None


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
    return checkout_root() / "figures"


def _target(name: str, suffix: str) -> Path:
    if not name or Path(name).name != name:
        raise ValueError(f"a figure or table name is a plain file name, got {name!r}")
    folder = figures_dir()
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"{name}{suffix}"


def savefig(fig, name: str, formats=("png",)) -> None:
    """Write ``fig`` as ``<figures_dir>/<name>.<format>`` for each format.

    The files carry no creation date or software version, so that a rerun
    that draws the same figure writes the same bytes.  Returns nothing, like
    matplotlib's own ``savefig``: a notebook cell that ends with it shows the
    figure and no list of file names (nbval runs cells without the history
    that a trailing ``;`` needs).
    """
    for fmt in formats:
        path = _target(name, f".{fmt}")
        metadata = {"Software": None} if fmt == "png" else {"Creator": None}
        if fmt in ("pdf", "svg"):
            metadata["Date"] = None
        with cache.atomic_write(path, suffix=f".{fmt}") as tmp:  # never a half-written figure
            fig.savefig(tmp, format=fmt, metadata=metadata)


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
