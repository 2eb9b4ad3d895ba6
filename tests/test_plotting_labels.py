"""What the figures and tables show a reader: row labels, markers that do not hide each
other, and cells that say what they are."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from crowdnav import plotting, results  # noqa: E402

RESIDUAL = ("Residual PPO over D* Lite + RandomForest (not in the paper), NOT converged: "
            "stopped at 2.00 M steps, kept its 1.57 M checkpoint, seed 2")


def _table_one_block():
    """Two rows of a :func:`crowdnav.results.table` block: the authors' dummy robot and a
    robot with crowdnav's SR and SP of 0 equal to the paper's 0."""
    rows = {}
    for name, value, paper in [("dummy (Baseline)", 53.0, 7.57), ("D* Lite + Perfect", 3.0, 1.44)]:
        row = {"delay (%)": value, "delay (%) low": value - 1, "delay (%) high": value + 1,
               "delay (%) (paper)": paper}
        for kind in ("SR", "SP", "MRP"):
            row.update({kind: 0.0, f"{kind} low": 0.0, f"{kind} high": 0.0,
                        f"{kind} (paper)": 0.0})
        rows[name] = row
    return pd.DataFrame(rows).T


def test_table_one_names_the_two_cell_rule_and_shows_crowdnavs_zeros_over_the_papers():
    fig, axes = plt.subplots(1, 2)
    plotting.results_bars(axes, _table_one_block())
    names = [t.get_text() for t in axes[0].get_yticklabels()]
    assert "the authors' Baseline (two-cell rule)" in names
    assert not any("dummy" in n for n in names)
    right = axes[1]
    diamonds = [line for line in right.get_lines() if line.get_marker() == "D"]
    ours = [line for line in right.get_lines() if line.get_marker() == "s"]
    assert diamonds and ours
    # The paper's diamonds are hollow and under crowdnav's squares.
    assert all(line.get_markerfacecolor() == "none" for line in diamonds)
    assert min(line.get_zorder() for line in ours) > max(d.get_zorder() for d in diamonds)
    plt.close(fig)


def test_a_residual_seeds_label_is_short_in_a_shown_table():
    short = plotting.short_label(RESIDUAL)
    assert short == "Residual PPO, NOT converged, seed 2"
    shown = plotting.readable(pd.DataFrame({"MRP": [531.0]}, index=[RESIDUAL]))
    assert list(shown.index) == [short]
    assert plotting.short_label(3) == 3


def test_across_seeds_says_what_a_cell_is_and_a_single_fit_is_one_number():
    table = pd.DataFrame({"seeds": [1, 3], "NMSE": [0.016881, 0.0112],
                          "NMSE min": [0.016881, 0.0111], "NMSE max": [0.016881, 0.0113]},
                         index=["ConstantVelocity", "SocialGRU"])
    shown = results.formatted_across_seeds(table, digits=4)
    assert shown.loc["ConstantVelocity", "NMSE"] == "0.01688"
    assert shown.loc["SocialGRU", "NMSE"] == "0.0112 [0.0111, 0.0113]"
    assert "mean [lowest seed, highest seed]" in shown.columns.name
    assert "mean [lowest seed, highest seed]" in repr(shown[["seeds", "NMSE"]])


def test_the_frontiers_horizon_labels_do_not_overlap():
    from pathlib import Path

    frontier = pd.read_csv(Path(__file__).resolve().parents[1] / "figures" / "06_frontier.csv")
    planner = frontier[frontier["robot"] == "D* Lite"]
    fig, ax = plotting.subplots(figsize=(9.5, 4.5))
    plotting.training.frontier(ax, planner, frontier[frontier["robot"] != "D* Lite"])
    fig.canvas.draw()
    labels = [t for t in ax.texts if t.get_text().startswith("h")]
    assert len(labels) == int(planner["horizon"].notna().sum())  # h4 and h5 among them
    boxes = [t.get_window_extent() for t in labels]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b), "two horizon labels overlap"
    plt.close(fig)


def test_a_text_table_is_html_in_a_notebook_and_labelled_lines_as_plain_text():
    frame = pd.DataFrame([["Main()", "s_last = s_start", "the first step"],
                          ["", "while k < g & h", "compute"],
                          ["", "while s_start != s_goal", "next_cell"],
                          ["Init()", "k_m = 0", "__init__"]],
                         columns=["procedure", "paper", "code"])
    shown = plotting.TextTable(frame)
    html = shown._repr_html_()
    assert "<table" in html and "text-align: left" in html and "T_text_table" in html
    assert html == plotting.TextTable(frame)._repr_html_()  # the same in every run
    assert "while k &lt; g &amp; h" in html
    assert repr(shown) == ("Main()\n  paper: s_last = s_start\n  code: the first step\n"
                           "  paper: while k < g & h\n  code: compute\n"
                           "  paper: while s_start != s_goal\n  code: next_cell\n\n"
                           "Init()\n  paper: k_m = 0\n  code: __init__")
