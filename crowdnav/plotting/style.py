"""The house style: matplotlib rcParams, the colours of the roles, styled subplots."""

from __future__ import annotations

import matplotlib as mpl
import matplotlib.pyplot as plt
import pandas as pd

__all__ = ["COLORS", "LABELS", "PREDICTOR_COLORS", "STYLE", "label", "predictor_color",
           "subplots", "use_style"]


LABELS = {"Baseline": "Baseline (3x3 block)",
          "D* Lite + Baseline": "D* Lite + Baseline (3x3 block)"}
"""Row labels as a reader sees them in tables, figures and sentences: crowdnav's Baseline
predictor blocks the 3x3 block around each pedestrian (the glossary's "3x3 block"), which is
neither notebook 03's constant-position forecast nor the authors' two-cell rule."""


def label(name) -> str:
    """``name`` as a reader sees it (:data:`LABELS`)."""
    return LABELS.get(name, name)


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
