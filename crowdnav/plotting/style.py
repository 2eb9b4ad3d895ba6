"""The house style: matplotlib rcParams, the colours of the roles, styled subplots."""

from __future__ import annotations

import re

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from crowdnav.plotting.output import format_number

__all__ = ["BEHAVIOR_CNN_FIRST", "BEHAVIOR_CNN_SWEPT", "COLORS", "LABELS", "PREDICTOR_COLORS",
           "SHORT_LABELS", "STYLE", "TextTable", "label", "predictor_color", "readable",
           "short_label", "subplots", "use_style", "whole_numbers"]

SHOWN_DIGITS = 4
"""Significant digits of a float a notebook table shows (``20.709843`` as ``20.71``)."""


BEHAVIOR_CNN_FIRST = "Behavior-CNN (first training, 1 seed)"
"""The Behavior-CNN pinned first on each protocol (``behavior_cnn_<protocol>`` in
``models/``): one seed, trained to its first stopping rule (patience 3, ``min_delta`` 0.01)."""

BEHAVIOR_CNN_SWEPT = "Behavior-CNN (after the sweep)"
"""The time split's Behavior-CNNs trained after the learning-rate sweep
(``behavior_cnn_time_split_seed<S>`` in ``models/``), one per seed."""

LABELS = {"Baseline": "Baseline (3x3 block)",
          "D* Lite + Baseline": "D* Lite + Baseline (3x3 block)",
          "BehaviorCNN": BEHAVIOR_CNN_FIRST,
          "dummy (Baseline)": "the authors' Baseline (two-cell rule)"}
"""Row labels as a reader sees them in tables, figures and sentences: crowdnav's Baseline
predictor blocks the 3x3 block around each pedestrian (the glossary's "3x3 block"), which is
neither notebook 03's constant-position forecast nor the authors' two-cell rule (their
``dummy`` robot, the paper's Baseline row); the
``BehaviorCNN`` predictor is the first pinned training, told apart from the swept seeds
(:data:`BEHAVIOR_CNN_SWEPT`)."""


def label(name) -> str:
    """``name`` as a reader sees it (:data:`LABELS`)."""
    return LABELS.get(name, name)


SHORT_LABELS = (
    # A residual seed: where it stopped and which checkpoint it kept are columns of the
    # table of its training (``crowdnav.pinned.residual_robots``'s ``stopped``), not words
    # of every row label.
    (re.compile(r"^Residual PPO over D\* Lite \+ RandomForest \(not in the paper\), "
                r"(NOT converged|converged): .*, (seed \d+)$"), r"Residual PPO, \1, \2"),
)
"""Long row labels as a table shows them: (pattern, replacement)."""


def short_label(name):
    """``name`` shortened by :data:`SHORT_LABELS` (anything but a string is returned
    as it is)."""
    if not isinstance(name, str):
        return name
    for pattern, short in SHORT_LABELS:
        name = pattern.sub(short, name)
    return name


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

PREDICTOR_COLORS = {
    "Perfect": "#000000",
    "Baseline": "#999999",
    "ConstantVelocity": "#E69F00",
    "RandomForest": "#009E73",
    "BehaviorCNN": "#CC79A7",
    "Behavior-CNN": "#CC79A7",
}
"""One colour per predictor in every figure, whatever else a figure draws
(Okabe-Ito; grey for the constant-position Baseline)."""


def predictor_color(name: str, default: str | None = None) -> str | None:
    """The colour of predictor ``name`` (its first word decides: "Baseline (constant
    position)" is Baseline's, "D* Lite + RandomForest" RandomForest's), else ``default``."""
    words = name.removeprefix("D* Lite + ").split()
    return PREDICTOR_COLORS.get(words[0], default) if words else default


def use_style() -> None:
    """Apply :data:`STYLE` to matplotlib's rcParams, and show tables' labels whole (call
    once in a notebook).

    pandas cuts a label at 50 characters by default, and two seeds' rows (``...,
    seed 0`` and ``..., seed 1``) then read the same.
    """
    mpl.rcParams.update(STYLE)
    pd.set_option("display.max_colwidth", None)
    pd.set_option("display.float_format", lambda v: format_number(v, SHOWN_DIGITS))
    _show_whole_numbers()


def whole_numbers(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with each float column whose values are all whole numbers (missing ones
    aside) as integers, so that a count prints as ``247567``, not ``247567.0``.

    Counts turn into floats on their way through pandas (a transposed table of mixed
    columns, a row of NaN beside them); the values are unchanged, only their type.
    """
    out = frame.copy()
    for i in range(out.shape[1]):
        values = out.iloc[:, i]
        if _whole(values):
            out.isetitem(i, values.astype(float).astype("Int64"))
    return out


def readable(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` as a student reads it: counts as integers (:func:`whole_numbers`),
    flags as "yes"/"no" rather than Python's ``True``/``False``, and long row labels
    short (:func:`short_label`)."""
    out = whole_numbers(frame).rename(index=short_label)
    for i in range(out.shape[1]):
        values = out.iloc[:, i]
        flags = values.dropna()
        if len(flags) and all(isinstance(v, (bool, np.bool_)) for v in flags):
            out.isetitem(i, values.map(lambda v: v if pd.isna(v) else ("yes" if v else "no")))
    return out


class TextTable:
    """A table of text cells (code beside pseudocode) as a reader sees it: left-aligned
    HTML without the index in a notebook and the book, and blocks of labelled lines as
    plain text (a pandas Styler's plain text is only its repr, ``<...Styler at 0x...>``).

    ``frame``: one row per block, its first column the block's heading.
    """

    def __init__(self, frame: pd.DataFrame):
        self.frame = frame

    def _repr_html_(self) -> str:
        # A fixed uuid: the same table gives the same HTML in every run.
        # Escaped: pseudocode holds "<" and "&".
        return (self.frame.style.format(escape="html").format_index(escape="html", axis=1)
                .hide(axis="index").set_uuid("text_table")
                .set_properties(**{"text-align": "left"})
                .set_table_styles([{"selector": "th", "props": "text-align: left;"}])
                .to_html())

    def __repr__(self) -> str:
        first, *rest = self.frame.columns
        blocks = []
        for _, row in self.frame.iterrows():
            lines = [f"  {c}: {row[c]}" for c in rest]
            if str(row[first]).strip() or not blocks:  # a new heading
                blocks.append([str(row[first]), *lines])
            else:  # a row without a heading continues the block above
                blocks[-1] += lines
        return "\n\n".join("\n".join(block) for block in blocks)


def _whole(values: pd.Series) -> bool:
    """Whether a column holds numbers only (no flags, no text), each a whole number or
    missing, at least one of them a float: a count that pandas made a float."""
    known = values.dropna()
    if not len(known) or pd.api.types.is_bool_dtype(values):
        return False
    if values.dtype == object:  # a column of mixed rows: numbers only, no flags
        if not all(isinstance(v, (int, float, np.integer, np.floating))
                   and not isinstance(v, (bool, np.bool_)) for v in known):
            return False
        known = known.astype(float)
    elif not pd.api.types.is_float_dtype(values):
        return False
    return bool(np.isfinite(known).all() and (np.mod(known, 1) == 0).all())


def _show_whole_numbers() -> None:
    """Show every DataFrame of an IPython session through :func:`whole_numbers` (its HTML
    and its plain text); outside IPython, nothing to do."""
    try:
        from IPython import get_ipython
    except ImportError:  # plotting without IPython (scripts, tests)
        return
    shell = get_ipython()
    if shell is None:
        return
    formatters = shell.display_formatter.formatters
    formatters["text/html"].for_type(pd.DataFrame, lambda f: readable(f)._repr_html_())
    formatters["text/plain"].for_type(
        pd.DataFrame, lambda f, printer, cycle: printer.text(repr(readable(f))))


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
