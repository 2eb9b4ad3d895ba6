"""One plotting style, and the only way figures and tables leave a notebook.

Every figure goes through :func:`savefig` and every table through
:func:`save_table`, into :func:`figures_dir` (``figures/`` in the checkout
unless ``$CROWDNAV_FIGURES`` or :func:`set_figures_dir` says otherwise), so
that ``crowdnav reproduce`` can redirect a smoke run away from the committed
full-scale results.

By topic: :mod:`~crowdnav.plotting.style`, :mod:`~crowdnav.plotting.output`,
:mod:`~crowdnav.plotting.scene`, :mod:`~crowdnav.plotting.diagrams`,
:mod:`~crowdnav.plotting.results` and :mod:`~crowdnav.plotting.training`; every name is
also here, as ``plotting.savefig``.
"""

from crowdnav.plotting.diagrams import (
    COLLISION_CASES,
    collision_diagram,
    collision_types,
    continuous_to_grid,
    dstar_legend,
    dstar_state,
    network_diagram,
)
from crowdnav.plotting.output import (
    figures_dir,
    format_number,
    save_table,
    savefig,
    set_figures_dir,
)
from crowdnav.plotting.results import (
    horizon_lines,
    ladder_lines,
    quality_vs_navigation,
    results_bars,
    selection_bars,
)
from crowdnav.plotting.scene import (
    animate_episode,
    animation_html,
    draw_grid,
    draw_mask,
    draw_paths,
    feature_panels,
    show_frame,
)
from crowdnav.plotting.style import (
    BEHAVIOR_CNN_FIRST,
    BEHAVIOR_CNN_SWEPT,
    COLORS,
    PREDICTOR_COLORS,
    STYLE,
    TextTable,
    label,
    predictor_color,
    readable,
    short_label,
    subplots,
    use_style,
    whole_numbers,
)
from crowdnav.plotting.training import cnn_learning_curves, seed_learning_curves

__all__ = [
    "BEHAVIOR_CNN_FIRST",
    "BEHAVIOR_CNN_SWEPT",
    "COLLISION_CASES",
    "COLORS",
    "PREDICTOR_COLORS",
    "STYLE",
    "TextTable",
    "animate_episode",
    "animation_html",
    "cnn_learning_curves",
    "collision_diagram",
    "collision_types",
    "continuous_to_grid",
    "draw_grid",
    "draw_mask",
    "draw_paths",
    "dstar_legend",
    "dstar_state",
    "feature_panels",
    "figures_dir",
    "format_number",
    "horizon_lines",
    "label",
    "ladder_lines",
    "network_diagram",
    "predictor_color",
    "readable",
    "quality_vs_navigation",
    "results_bars",
    "save_table",
    "savefig",
    "seed_learning_curves",
    "selection_bars",
    "set_figures_dir",
    "short_label",
    "show_frame",
    "subplots",
    "use_style",
    "whole_numbers",
]
