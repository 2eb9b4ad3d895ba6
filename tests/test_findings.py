"""The notebooks' computed sentences say what their tables say, whichever way
the numbers fall (the smoke run's often fall the other way)."""

import numpy as np
import pandas as pd

from crowdnav import findings


def errors(forest_time=0.012, cnn_random=0.013):
    rows = []
    for protocol, forest, cnn in [("random split", 0.0116, cnn_random),
                                  ("time split", forest_time, 0.0171)]:
        for name, nmse, skill in [("Perfect", 0.0, 1.0),
                                  ("Baseline (constant position)", 0.061, 0),
                                  ("ConstantVelocity", 0.0168, 0.90),
                                  ("RandomForest", forest, 0.94), ("BehaviorCNN", cnn, 0.93)]:
            rows.append({"protocol": protocol, "predictor": name, "NMSE (paper formula)": nmse,
                         "skill score": skill})
    return pd.DataFrame(rows)


def test_prediction_errors_rank_the_predictors_of_each_protocol():
    text = findings.prediction_errors(errors())
    random_line = next(line for line in text.splitlines() if "Random split" in line)
    cnn = findings.label("BehaviorCNN")  # the first training, told apart from the swept seeds
    assert cnn == "Behavior-CNN (first training, 1 seed)"
    assert random_line.index("RandomForest") < random_line.index(cnn) < \
        random_line.index("ConstantVelocity")
    assert "Perfect" not in random_line
    assert "0.0116 on the random split" in text and "above the authors' 0.265" in text
    flipped = findings.prediction_errors(errors(cnn_random=0.005))
    random_line = next(line for line in flipped.splitlines() if "Random split" in line)
    assert random_line.index(cnn) < random_line.index("RandomForest")


def test_prediction_errors_compare_the_protocols_with_their_sign():
    assert "forest's NMSE changes by +3%" in findings.prediction_errors(errors(forest_time=0.012))
    assert "changes by -14%" in findings.prediction_errors(errors(forest_time=0.01))


def test_forest_subset_says_lowers_or_raises():
    def table(full, subset):
        return pd.DataFrame({"NMSE": {"all training windows": full, "tuning subset only": subset}})

    def paired(difference, low, high):
        return {"difference": difference, "low": low, "high": high, "differs": low > 0 or high < 0}

    assert " lowers " in findings.forest_subset(table(0.011, 0.012),
                                                paired(-0.001, -0.002, -0.0005))
    assert " raises " in findings.forest_subset(table(0.013, 0.012), paired(0.001, 0.0005, 0.002))
    apart = findings.forest_subset(table(0.011, 0.012), paired(-0.001, -0.003, 0.001))
    assert "cannot be told apart" in apart and "lowers" not in apart
    # Without the paired test no change is stated.
    plain = findings.forest_subset(table(0.011, 0.012))
    assert "lowers" not in plain and "not compared" in plain


def quality(oracle_mrp, forest_mrp=586.0):
    ps = [0.2, 0.6, 1.0]
    rows = {f"noisy oracle p={p:g}": {"hit rate": p, "false alarms": 0.0, "delay (%)": 3.0 + p,
                                      "MRP": m} for p, m in zip(ps, oracle_mrp)}
    rows["D* Lite + RandomForest"] = {"hit rate": 0.6, "false alarms": 0.2, "delay (%)": 7.2,
                                      "MRP": forest_mrp}
    rows["D* Lite + Baseline"] = {"hit rate": 0.93, "false alarms": 0.81, "delay (%)": 186.0,
                                  "MRP": 1268.0}
    return pd.DataFrame(rows).T


def test_quality_compares_at_equal_hit_rate():
    text = findings.quality_vs_navigation(quality([1000.0, 500.0, 0.0]), 1000)
    assert "from 1000 at p = 0.2 to 0 at p = 1 (falling at every step of p)" in text
    # At the forest's hit rate (0.6) the oracle causes 500 MRP with 3.6% delay.
    assert "oracle causes about 500 MRP; they cause 586, with 2 times its delay" in text
    assert "p = 1 to cause no more than the paper's RFR row" in text
    # The paper's rows were the authors' oracles under their protocol, not learned models.
    assert "the authors' oracle of p = 0.732" in text and "learned" not in text
    assert "Baseline (3x3 block) is left out of the figure: it warns about 93%" in text
    uneven = findings.quality_vs_navigation(quality([1000.0, 1200.0, 0.0]), 1000)
    assert "overall, not at every step" in uneven


def test_quality_scales_the_oracle_to_the_papers_1000_episodes():
    # 12 episodes with 2 MRP are 167 per 1000: more than the paper's 67 for RFR.
    text = findings.quality_vs_navigation(quality([14.0, 2.0, 0.0]), 12)
    assert "the oracle's counts over 12 episodes scaled to 1000" in text
    assert "p = 1 to cause no more than the paper's RFR row" in text


def test_horizon_says_which_way_each_statistic_moves():
    table = pd.DataFrame({"predictor": ["Perfect"] * 2 + ["RandomForest"] * 2,
                          "horizon": [1, 5, 1, 5], "delay (%)": [7.0, 3.8, 6.6, 8.5],
                          "MRP": [0, 0, 678, 586], "held": [94, 22, 6, 6]})
    text = findings.horizon(table)
    perfect, forest = text.splitlines()
    assert "delay falls from 7% to 3.8%" in perfect and "MRP stays at 0" in perfect
    assert "delay grows from 6.6% to 8.5%" in forest and "MRP falls from 678 to 586" in forest
    nan = table.assign(**{"delay (%)": [np.nan, 3.8, 6.6, 8.5]})
    assert "cannot be compared" in findings.horizon(nan)


def test_error_by_horizon_names_where_the_lead_is_largest():
    curves = {"time split": {"ConstantVelocity": np.array([0.2, 0.5, 0.8, 1.1, 1.4]),
                             "RandomForest": np.array([0.2, 0.4, 0.6, 0.8, 1.0])}}
    assert "lead is largest five steps out (0.4 cells)" in findings.error_by_horizon(curves)
    curves["time split"]["RandomForest"] = np.array([0.1, 0.4, 0.6, 0.8, 1.4])
    assert "not largest" in findings.error_by_horizon(curves)


def test_learning_curve_says_whether_each_statistic_settled():
    log = pd.DataFrame({"episodes": [0, 1000, 2000, 3000, 4000],
                        "SP": [47, 48, 12, 11, 10], "MRP": [89, 76, 73, 57, 76],
                        "delay (%)": [21.5, 15.3, 16.3, 16.6, 13.2]})
    text = findings.learning_curve(log, 1000)
    assert text.startswith("From 1000 training episodes to 4000")
    assert "validation SP falls from 48 to 10" in text and "ranges 10-12: it levels off" in text
    assert "validation MRP stays at 76" in text and "57-76: it has not settled" in text
    assert "validation delay falls from 15.3% to 13.2%" in text
    assert "13.2-16.6%: it has not settled" in text


# "What we found": three to five bullets from each notebook's own tables.  The
# committed tables of figures/ are a real full run; the checks below also
# permute them, so a sentence cannot be right by accident of one ordering.
FIGURES = __import__("pathlib").Path(__file__).resolve().parents[1] / "figures"


def _bullets(text):
    lines = text.splitlines()
    assert 3 <= len(lines) <= 5 and all(line.startswith("* ") for line in lines), text
    return lines


def test_data_findings_quote_the_counts_and_the_mask():
    counts = pd.read_csv(FIGURES / "01_dataset_counts.csv")
    sweep = pd.read_csv(FIGURES / "01_walkable_sweep.csv")
    splits = pd.read_csv(FIGURES / "01_splits.csv", index_col=0)
    lines = _bullets(findings.data(counts, sweep, splits))
    kept = counts.set_index("quantity").loc["kept with >= 10 points", "crowdnav"]
    chosen = sweep.set_index("min_visitors").loc[5, "walkable cells"]
    assert f"{kept:.0f} with at least 10 points" in lines[0]
    assert f"{chosen:.0f} cells" in lines[2]
    assert splits.loc["test", "time split (steps)"] in lines[3]


def test_planning_findings_name_the_extremes_whatever_the_order():
    held = pd.read_csv(FIGURES / "04_held_out_summary.csv", index_col=0)
    replanning = pd.read_csv(FIGURES / "04_replanning_expansions.csv", index_col=0)
    lines = _bullets(findings.planning_found(held, replanning))
    assert "come with Perfect" in lines[0] and "most with Baseline" in lines[0]
    swapped = held.copy()
    swapped.loc["Perfect", "MRP"] = 10_000
    assert "most with Perfect" in findings.planning_found(swapped, replanning)
    blind = held.loc[[n for n in held.index if n.startswith("none")][0]]
    assert f"causes {blind['SP'] + blind['MRP']:.0f} collisions" in lines[2]  # apart, not "most"
    assert "times as many cells per step as D* Lite" in lines[4] and "times fewer" not in lines[4]


def _comparison(a, b, statistic, va, vb, low, high):
    return {"a": a, "b": b, "statistic": statistic, "value a": va, "value b": vb,
            "difference": vb - va, "low": low, "high": high, "differs": low > 0 or high < 0,
            "episodes": 1000, "left out": 0}


def test_a_paired_comparison_states_a_difference_only_beyond_zero():
    apart = _comparison("D* Lite + ConstantVelocity", "D* Lite + RandomForest", "caused",
                        757, 720, -101, 27)
    text = findings.compared(pd.Series(apart))
    assert text.startswith("RandomForest and ConstantVelocity cannot be told apart")
    assert "720 against 757, difference -37 [-101, +27]" in text
    beyond = findings.compared(pd.Series({**apart, "low": -80.0, "high": -5.0,
                                          "differs": True}))
    assert beyond.startswith("RandomForest has fewer caused collisions") and "apart" not in beyond
    more = findings.compared(pd.Series(_comparison("D* Lite + RandomForest", "GA3C-CADRL",
                                                   "MRP", 586, 1912, 1100, 1500)))
    assert more.startswith("GA3C-CADRL has more MRP than RandomForest")


def test_results_findings_use_the_paired_tests():
    table = pd.read_csv(FIGURES / "05_table_one_numbers.csv", index_col=[0, 1])
    grid = [m for m in table.loc["held-out"].index if m.startswith("Grid-SA-CADRL")
            and "budget" not in m]
    rows = [_comparison("D* Lite + ConstantVelocity", "D* Lite + RandomForest", "caused",
                        757, 720, -101, 27)]
    rows += [_comparison("D* Lite + RandomForest", g, "MRP", 586, 1000, 300, 500) for g in grid]
    comparisons = pd.DataFrame(rows).assign(**{"episode set": "held-out"})
    changes = pd.DataFrame({"rung": [1, 1, 2], "robot": ["Perfect", "Baseline", "Perfect"],
                            "statistic": "their count", "differs": [False, True, False]})
    lines = _bullets(findings.results_found(table, changes, comparisons))
    assert "fewest collisions (SP + MRP) with D* Lite + Perfect" in lines[0]
    # No seed picked by its point value: the highest counts are families', over all
    # their seeds, said as point values, and no "most" without a paired test.
    most = lines[0].split("the highest counts, as point values, come with ")[1].split(";")[0]
    assert ", seed " not in most and "seeds" in most and " and " in most
    assert "the most with" not in lines[0]
    assert "which no paired test here compares with each other" in lines[0]
    assert any("RandomForest and ConstantVelocity cannot be told apart" in line
               for line in lines)
    assert any("1 of 2 changes" in line and "rungs 1." in line for line in lines)
    assert any("Of the 3 intervals read here, 1 excludes zero" in line
               and "about 0.15 of them" in line for line in lines)
    claims = [line for line in lines if "The paper's claim" in line]
    held = next(line for line in claims if line.startswith("* On the held-out episodes"))
    assert "holds for no seed here (3 with more MRP" in held
    # The paired test and the 5% bound are crowdnav's, not the paper's.
    assert "by crowdnav's paired test" in held and "crowdnav's bound of at most 5% delay" in held
    assert "paper's claim (fewer MRP collisions, by the paired test" not in held
    # The authors' 975 block has no paired rows here: its numbers, and no verdict.
    authors = next(line for line in claims if "authors' 975 episodes (in-sample" in line)
    assert "not judged here" in authors and "holds for" not in authors
    flat = changes.assign(differs=False)
    assert "0 of 2 changes" in findings.results_found(table, flat, comparisons)
    # A smoke run's dozen episodes: the ladder's changes are not judged.
    few = findings.results_found(table.assign(episodes=12), changes, comparisons)
    assert "On the ladder's 2 changes: too few episodes to tell" in few
    assert "Paired on the held-out episodes, on 1000 episodes" not in few
    assert "changes move" not in few


def test_the_grid_claim_needs_the_paired_interval_below_zero():
    labels = ["Grid-SA-CADRL, converged at 9001 episodes, seed 0",
              "Grid-SA-CADRL, converged at 9001 episodes, seed 1"]
    table = pd.DataFrame({"MRP": [500.0, 560.0, 586.0], "delay (%)": [4.0, 4.0, 8.5]},
                         index=labels + ["D* Lite + RandomForest"])
    pairs = pd.DataFrame([
        _comparison("D* Lite + RandomForest", labels[0], "MRP", 586, 500, -140, -30),
        _comparison("D* Lite + RandomForest", labels[1], "MRP", 586, 560, -80, 30)])
    text = findings.grid_claim_paired(pairs, labels, table)
    assert "holds for 1 of 2 seeds here (1 whose MRP cannot be told apart" in text
    slow = table.assign(**{"delay (%)": [6.0, 4.0, 8.5]})
    assert "1 with fewer MRP but more than 5% delay" in findings.grid_claim_paired(
        pairs, labels, slow)


def test_the_horizon_changes_are_stated_only_when_paired_intervals_exclude_zero():
    table = pd.DataFrame({"predictor": ["RandomForest"] * 2, "horizon": [1, 5],
                          "delay (%)": [6.58, 8.48], "MRP": [678, 586], "held": [6, 12]})
    changes = {"RandomForest": pd.DataFrame(
        {"low": [0.9, -150.0, -4.0], "high": [2.9, -30.0, 15.0], "differs": [True, True, False]},
        index=["delay (%)", "MRP", "held"])}
    text = findings.horizon(table, changes)
    assert "delay grows from 6.58% to 8.48% (difference [+0.9, +2.9] points)" in text
    assert "MRP falls from 678 to 586" in text
    assert "waiting among people) cannot be told apart (6 and 12" in text
    changes["RandomForest"]["differs"] = False
    assert "grows" not in findings.horizon(table, changes)
    # A count's interval bounds are whole numbers.
    changes["RandomForest"].loc["MRP", ["low", "high"]] = [-6.02, 5.0]
    assert "MRP cannot be told apart (678 and 586, difference [-6, +5])" in findings.horizon(
        table, changes)
    # With the point difference, it stands beside its interval.
    changes["RandomForest"]["difference"] = [1.83, -92.0, 6.0]
    changes["RandomForest"]["differs"] = [True, True, False]
    text = findings.horizon(table, changes)
    assert "delay grows from 6.58% to 8.48% (difference +1.83 points [+0.9, +2.9])" in text
    assert "(difference -92 [-6, +5])" in text


def test_the_authors_counts_are_reconciled_in_one_sentence():
    block = pd.DataFrame({"collisions": [144], "MRP": [122], "SR": [0], "SP": [0], "held": [0],
                          "at start": [22], "MRP (paper)": [143.0]},
                         index=["dummy (Baseline)"])
    text = findings.authors_counts(block)
    assert "counts 144 collisions" in text and "122 MRP and 22 at the start" in text
    assert "and the paper printed 143, 1 fewer than its own code counts" in text
    assert "printed" not in findings.authors_counts(block.drop(columns="MRP (paper)"))


def test_the_draws_say_how_far_a_row_moves():
    draws = pd.DataFrame({"method": ["D* Lite + Perfect", "D* Lite + RandomForest"],
                          "statistic": "MRP", "seed 0 value": [0.0, 586.0],
                          "seed 1 value": [0.0, 650.0], "difference": [0.0, 64.0],
                          "low": [0.0, -20.0], "high": [0.0, 150.0], "differs": [False, False]})
    text = findings.draws_found(draws)
    assert "largest move between the two draws is RandomForest's, 586 to 650" in text
    assert "no row's two draws can be told apart (2 rows)" in text
    moved = findings.draws_found(draws.assign(low=[0.0, 10.0], differs=[False, True]))
    assert "1 of 2 rows differs between the draws beyond chance (RandomForest)" in moved
    # Read one at a time, the intervals are set beside what chance alone gives; the
    # Perfect row's one-point interval (0 on every episode) cannot differ by chance.
    assert ("Of the 1 interval read here, 1 excludes zero; with nothing changed, chance "
            "alone would make about 0.05 of them do so (5% of 95% intervals).") in moved
    few = findings.draws_found(draws.assign(low=[0.0, 10.0], differs=[False, True]), 12)
    assert "too few episodes to tell (a smoke run)" in few and "beyond chance" not in few


def test_prediction_and_feature_findings_are_bullets_from_the_tables():
    errors_table = pd.read_csv(FIGURES / "03_prediction_errors.csv")
    lines = _bullets(findings.predictions_found(errors_table))
    assert "smallest NMSE is RandomForest's" in lines[0]
    assert "that of Baseline (constant position)" in lines[0] and ")'s" not in lines[0]
    summary = pd.read_csv(FIGURES / "02_feature_summary.csv", index_col=0)
    lines = _bullets(findings.features_found(12273, 20, 309112, summary))
    assert "309112 windows" in lines[0]
    # The median step is a little under a cell: about one cell per step, not "no move".
    assert "about one cell per step" in lines[1] and "no move" not in lines[1]


def test_the_forest_beats_constant_velocity_only_by_the_paired_test():
    errors_table = pd.read_csv(FIGURES / "03_prediction_errors.csv")
    unpaired = findings.predictions_found(errors_table)
    assert "beats" not in unpaired
    apart = {"random split": {"a": 0.0169, "b": 0.0141, "difference": -0.0028, "low": -0.006,
                              "high": 0.0004, "differs": False, "windows": 500}}
    said = findings.predictions_found(errors_table, apart)
    assert "cannot be told apart from constant velocity" in said and "[-0.006, +0.0004]" in said
    beyond = {k: {**v, "high": -0.001, "differs": True} for k, v in apart.items()}
    assert "The random forest beats constant velocity" in findings.predictions_found(
        errors_table, beyond)


def test_a_smoke_run_does_not_set_the_forest_beside_the_paper():
    errors_table = pd.read_csv(FIGURES / "03_prediction_errors.csv")
    assert "the authors' 0.265" in findings.prediction_errors(errors_table)
    smoke = findings.prediction_errors(errors_table, smoke=True)
    assert "against the paper's" not in smoke and "0.265" not in smoke
    assert "smoke run" in smoke.lower()


def test_the_3x3_block_is_labelled_as_such():
    table = pd.DataFrame({"MRP": [1, 2]}, index=["Baseline", "D* Lite + Baseline"])
    assert list(findings.labelled(table).index) == ["Baseline (3x3 block)",
                                                    "D* Lite + Baseline (3x3 block)"]


def test_the_banner_says_smoke_and_the_label_says_budget_only_at_the_papers():
    assert "Smoke run" in findings.scale_banner(True, {"episodes": 12})
    assert "not comparable" in findings.scale_banner(True)
    unscaled = findings.scale_banner(True, scaled=False)
    assert "Smoke run" in unscaled and "not comparable" not in unscaled
    assert "a full run's" in unscaled
    assert "Full run" in findings.scale_banner(False)
    assert findings.budget_label("Grid-SA-CADRL", 4) == "Grid-SA-CADRL, 4 episodes"
    assert findings.budget_label("Grid-SA-CADRL", 1000).endswith("(the paper's budget)")


def test_the_banner_writes_a_search_grid_in_words_not_as_a_repr():
    banner = findings.scale_banner(False, {"forest search": {"n_estimators": [20, 40],
                                                             "min_samples_leaf": [1, 5, 20]},
                                           "episodes": 1000})
    assert "n_estimators 20 or 40, min_samples_leaf 1, 5 or 20; episodes: 1000." in banner
    assert "{" not in banner and "[" not in banner


def test_rl_verdicts_say_which_training_they_rest_on():
    labels = [f"Grid-SA-CADRL, converged at {n} episodes, seed {k}"
              for k, n in enumerate((15001, 9001))]
    budget = [f"Grid-SA-CADRL, 1000 episodes (the paper's budget), seed {k}" for k in range(2)]
    rl = pd.DataFrame({"MRP": [900, 950, 1500, 1600], "delay (%)": [20.0, 22.0, 30.0, 35.0]},
                      index=labels + budget)
    forest = pd.Series({"MRP": 586, "delay (%)": 8.5})
    assert "(2 seeds, converged at 9001-15001 episodes)" in findings.grid_claim(rl, labels, forest)
    paper = findings.grid_claim(rl, budget, forest)
    assert "(2 seeds, 1000 episodes (the paper's budget))" in paper
    mixed = [labels[0], "Grid-SA-CADRL, NOT converged at 60000 episodes, seed 1"]
    rl.index = mixed + budget
    assert "(2 seeds, 1 of 2 converged)" in findings.rl_goal(rl, mixed, forest, "Grid-SA-CADRL")


def test_a_verdict_on_a_few_episodes_says_they_are_too_few():
    labels = ["Grid-SA-CADRL, converged at 9001 episodes, seed 0"]
    forest = "D* Lite + RandomForest"
    table = pd.DataFrame({"MRP": [3.0, 5.0], "delay (%)": [2.0, 8.5], "episodes": [12, 12]},
                         index=labels + [forest])
    pairs = pd.DataFrame([_comparison(forest, labels[0], "MRP", 5, 3, -4, -1),
                          _comparison(forest, labels[0], "delay (%)", 8.5, 2, -8, -4)])
    few = findings.grid_claim_paired(pairs.assign(episodes=12), labels, table)
    assert "On 12 episodes: too few episodes to tell whether the paper's claim" in few
    assert "holds for" not in few
    full = findings.grid_claim_paired(pairs.assign(episodes=1000), labels,
                                      table.assign(episodes=1000))
    assert "holds for every seed here" in full and "too few" not in full
    goal = findings.rl_goal_paired(pairs.assign(episodes=12), labels, table)
    assert "too few episodes to tell whether it reaches its goal" in goal
    assert "reached by every seed" in findings.rl_goal_paired(pairs.assign(episodes=1000),
                                                              labels, table)
    # A paired comparison on a smoke run's episodes gives the interval, not a verdict.
    row = pd.Series({**_comparison(forest, labels[0], "MRP", 5, 3, -4, -1), "episodes": 12})
    said = findings.compared(row)
    assert "too few episodes to tell (a smoke run)" in said and "fewer" not in said
    # Without a paired test, the unpaired numbers carry no verdict.
    plain = findings.grid_claim(table, labels, table.loc[forest])
    assert "holds for" not in plain and "not judged here" in plain


def test_a_smoke_runs_pairs_give_their_intervals_and_one_caveat():
    rows = pd.DataFrame([_comparison("D* Lite + ConstantVelocity", "D* Lite + RandomForest",
                                     "caused", 13, 10, -15, 8),
                         _comparison("D* Lite + RandomForest", "D* Lite + BehaviorCNN",
                                     "caused", 10, 28, 2, 40)]).assign(episodes=12)
    (line,) = findings.pairs_found(rows, ("caused",))
    assert line.count("too few episodes to tell") == 1 and "[+2, +40]" in line
    assert "more" not in line and "cannot be told apart" not in line


def test_counts_agree_with_their_nouns():
    assert findings.plural(1, "collision") == "1 collision"
    assert findings.plural(2, "collision") == "2 collisions"
    assert findings.plural(1) == "1 episode"


def test_perfect_prediction_names_only_what_it_leaves():
    rows = pd.DataFrame({"SR": [0], "swaps": [3]}, index=["Perfect"])
    text = findings._perfect_leaves(rows)
    assert "3 swaps" in text and "trading places" in text and "waiting robot" not in text


def test_the_rl_summary_counts_the_seeds_by_the_paired_test():
    forest = "D* Lite + RandomForest"
    seeds = [f"Grid-SA-CADRL, converged at {n} episodes, seed {k}"
             for k, n in enumerate((13000, 8000, 15001))]
    rows = [_comparison(forest, s, "MRP", 586, v, lo, hi)
            for s, v, lo, hi in zip(seeds, (1027, 1002, 954), (350, 300, 280), (500, 480, 450))]
    rows.append(_comparison(forest, "GA3C-CADRL", "MRP", 586, 600, -40, 70))
    rows.append(_comparison(forest, "Grid-SA-CADRL, 1000 episodes (the paper's budget), seed 0",
                            "MRP", 586, 1681, 1000, 1200))
    text = findings.rl_summary(pd.DataFrame(rows))
    assert text.startswith("Against D* Lite + RandomForest (MRP 586), by the paired test")
    assert ("Grid-SA-CADRL, trained to its stopping rule (3 seeds) makes more MRP (954-1027)"
            in text)
    assert "GA3C-CADRL cannot be told apart from it (600)" in text
    assert "1681" not in text  # the paper's budget's snapshot is not the verdict
    rows[0] = _comparison(forest, seeds[0], "MRP", 586, 600, -30, 60)
    assert "MRP more on 2, cannot be told apart on 1" in findings.rl_summary(pd.DataFrame(rows))


def test_a_ranking_states_an_order_only_where_the_paired_test_excludes_zero():
    table = errors()
    unpaired = findings.prediction_errors(table)
    assert " < " not in unpaired and "point values only" in unpaired
    close = {"differs": False, "difference": 0.0004, "low": -0.0001, "high": 0.0009}
    apart = {"differs": True, "difference": 0.001, "low": 0.0005, "high": 0.0015}
    cnn = findings.label("BehaviorCNN")
    pairs = {"time split": {("RandomForest", "ConstantVelocity"): apart,
                            ("ConstantVelocity", "BehaviorCNN"): close,
                            ("BehaviorCNN", "Baseline (constant position)"): apart}}
    time_line = next(line for line in findings.prediction_errors(table, paired=pairs)
                     .splitlines() if "Time split" in line)
    # The 0.0003 gap between constant velocity and the CNN: no order, "≈".
    assert (f"RandomForest 0.012 < ConstantVelocity 0.0168 ≈ {cnn} 0.0171 < Baseline "
            "(constant position) 0.061") in time_line
    assert "cannot be told apart" in findings.prediction_errors(table, paired=pairs)


def _seed_table(low, high):
    index = pd.MultiIndex.from_tuples([("time split", "RandomForest"),
                                       ("time split", "SocialGRU")],
                                      names=["protocol", "predictor"])
    stat = "NMSE (paper formula)"
    return pd.DataFrame({"seeds": [1, 3], stat: [0.012, (low + high) / 2],
                         f"{stat} min": [0.012, low], f"{stat} max": [0.012, high]},
                        index=index)


def test_the_best_predictor_is_said_of_every_predictor_the_notebook_shows():
    table = errors()
    below = findings.predictions_found(table, seeded=_seed_table(0.0115, 0.0118))
    assert "among the predictors of the error table" in below
    assert ("SocialGRU, 3 seeds (mean [lowest, highest]): NMSE 0.01165 [0.0115, 0.0118] "
            "against RandomForest's 0.012: every seed below it (the seeds' spread") in below
    straddles = findings.predictions_found(table, seeded=_seed_table(0.0115, 0.0125))
    assert "cannot be told apart" in straddles and "every seed below" not in straddles
    lower = {"differs": True, "difference": -0.0003, "low": -0.0004, "high": -0.0002,
             "windows": 90212}
    same = {**lower, "differs": False, "high": 0.0001}
    paired = findings.predictions_found(table, seeded=_seed_table(0.0115, 0.0118),
                                        seed_pairs={"time split": {"SocialGRU": [lower] * 3}})
    assert "lower on every seed, each seed paired with it over the 90212 test windows" in paired
    mixed = findings.predictions_found(
        table, seeded=_seed_table(0.0115, 0.0118),
        seed_pairs={"time split": {"SocialGRU": [lower, lower, same]}})
    assert "lower on 2, cannot be told apart on 1 of its 3 seeds" in mixed


def test_predictor_names_take_no_article_and_labels_in_parentheses_no_possessive():
    table = _seed_table(0.0115, 0.0118)
    for name in ("ADE (px)", "FDE (px)"):
        table[name] = table[f"{name} min"] = table[f"{name} max"] = [18.5, 18.3]
    (line,) = findings.seeds_found(table)
    assert "against RandomForest:" in line and "the RandomForest" not in line
    assert findings._of("Baseline (constant position)") == "that of Baseline (constant position)"
    assert findings._of("RandomForest") == "RandomForest's"


def test_counted_statistics_are_fewer_and_the_delay_is_less():
    fewer = findings.compared(pd.Series(_comparison("D* Lite + RandomForest",
                                                    "D* Lite + SocialGRU", "MRP", 586, 457,
                                                    -180, -80)))
    assert fewer.startswith("SocialGRU has fewer MRP than RandomForest") and "less" not in fewer
    less = findings.compared(pd.Series(_comparison("D* Lite + RandomForest",
                                                   "D* Lite + SocialGRU", "delay (%)", 8.5, 6.0,
                                                   -3, -1)))
    assert less.startswith("SocialGRU has less delay than RandomForest")
    # A difference of two percentages is in points; a count's bounds are whole counts.
    assert "6% against 8.5%, difference -2.5 points [-3, -1]" in less
    bounds = findings.compared(pd.Series(_comparison("D* Lite + RandomForest",
                                                     "D* Lite + SocialGRU", "MRP", 586, 457,
                                                     -180.4, -79.6)))
    assert "[-180, -80]" in bounds
    assert "finished" in findings.PAIRED_DELAY and "own" in findings.PAIRED_DELAY


def _gaps(missing, gaps):
    return pd.DataFrame({"gap (steps)": ["2-5", "all"], "gaps": [gaps, gaps],
                         "missing steps": [missing, missing]})


def test_the_interpolated_steps_are_told_from_the_missing_ones():
    said = findings.gaps_found(_gaps(176841, 6824), _gaps(176828, 6821), 176828)
    assert "176841 missing steps" in said and "176828 interpolated steps" in said
    assert "the other 13 missing steps (3 gaps) lie in trajectories of fewer than 10 points" \
        in said
    assert "every gap lies in a kept trajectory" in findings.gaps_found(
        _gaps(10, 2), _gaps(10, 2), 10)


def test_the_time_splits_parts_are_told_why_they_do_not_add_up():
    from types import SimpleNamespace

    from crowdnav import stats
    from crowdnav.splits import TimeSplit

    split = TimeSplit(n_steps=100, val_start=60, test_start=80)
    # Wholly in train, in val, in test; across 60; across 80; past the span's end.
    trajectories = SimpleNamespace(first_step=np.array([0, 61, 81, 50, 70, 90]),
                                   last_step=np.array([10, 70, 95, 65, 85, 120]))
    counts = stats.time_split_parts(split, trajectories)
    assert counts == {"train": 1, "val": 1, "test": 1, "cross a boundary": 2,
                      "past the span": 1, "span end": 100}
    said = findings.split_left_out(counts, 6)
    assert "hold 3 of the 6 trajectories" in said
    assert "the 2 that cross a boundary" in said and "the 1 that run past" in said
    assert "(steps 0-99)" in said


def test_the_replanning_median_of_zero_is_explained():
    trace = pd.DataFrame({"dstar_expansions": [300, 0, 0, 0, 5],
                          "astar_expansions": [300, 40, 37, 35, 30]})
    said = findings.replanning_found(trace)
    assert "On 60% of the 5 steps D\\* Lite expands no cell at all" in said
    assert "which is why its median is 0" in said and "median 37 cells" in said


def test_the_empty_scene_is_said_in_words_not_as_true_or_false():
    table = pd.DataFrame({"delay (%)": [0.0, 0.0, 9.4, 8.74], "success rate": [1.0, 1.0, 1.0, None],
                          "timeouts": [0.0, 2.0, 0.0, None]},
                         index=["D* Lite", "Grid-SA-CADRL, seed 0",
                                "SA-CADRL (GA3C-CADRL checkpoint)",
                                "geometric floor of the continuous mapping"])
    said = findings.empty_scene_found(table, ["D* Lite", "Grid-SA-CADRL, seed 0"],
                                      "SA-CADRL (GA3C-CADRL checkpoint)")
    assert "True" not in said and "False" not in said
    assert "1 of 2 grid policies reach every goal" in said and "not: Grid-SA-CADRL, seed 0" in said
    assert "9.4% delay against its geometric floor of 8.74%" in said


def test_the_papers_baseline_is_said_to_be_the_two_cell_rule():
    from crowdnav import paper

    said = findings.paper_rule_note(paper.TABLE_I["Baseline"])
    assert "7.57%" in said and "two-cell rule" in said and "not the 3x3 block" in said
    # One meaning per word: "the paper's Baseline" is not both the text's rule and the row.
    assert "the paper's Baseline" not in said and "Table I's Baseline numbers" in said


def test_counts_print_as_integers_and_means_keep_their_decimals():
    from crowdnav.plotting import whole_numbers

    # A transposed table of mixed columns turns its counts into floats.
    table = pd.DataFrame({"random split": {"training windows": 247567, "fit seconds": 474.3},
                          "time split": {"training windows": 180981, "fit seconds": 379.3}}).T
    assert "247567.0" in table.to_string()
    shown = whole_numbers(table)
    assert "247567.0" not in shown.to_string() and "247567" in shown.to_string()
    assert "474.3" in shown.to_string()
    assert (shown["training windows"] == table["training windows"]).all()
    with_gap = whole_numbers(pd.DataFrame({"MRP": [586.0, np.nan], "delay": [8.48, 0.0]}))
    assert str(with_gap["MRP"].dtype) == "Int64" and with_gap["delay"].dtype == float
    mixed = whole_numbers(pd.DataFrame({"MRP": pd.Series([5.0, 4.0], dtype=object),
                                        "goal met": pd.Series([False, True], dtype=object)}))
    assert str(mixed["MRP"].dtype) == "Int64" and mixed["goal met"].tolist() == [False, True]



def test_a_shown_table_says_yes_or_no_and_rounds_its_means():
    from crowdnav.plotting import readable, use_style

    stopped = pd.DataFrame({"converged": [True, False], "delay (%)": [8.931037, 20.709843],
                            "steps": [2000000.0, 1566192.0]}, index=["seed 0", "seed 1"])
    shown = readable(stopped)
    assert shown["converged"].tolist() == ["yes", "no"]
    assert str(shown["steps"].dtype) == "Int64"
    before = pd.get_option("display.float_format")
    try:
        use_style()
        text = shown.to_string()
        assert "8.931 " in text + " " and "20.71" in text and "20.709843" not in text
        assert "True" not in text and "1566192" in text
    finally:
        pd.set_option("display.float_format", before)

def _residual_rows(delay_low, delay_high, mrp_high=-40.0, episodes=1000):
    rows = {}
    for draw in ("generator seed 0", "generator seed 1"):
        for seed, (lo, hi) in enumerate(zip(delay_low, delay_high)):
            rows[(draw, f"Residual PPO over D* Lite + RandomForest, seed {seed}")] = {
                "MRP": 480.0, "planner MRP": 586.0, "MRP difference": -106.0,
                "MRP low": -170.0, "MRP high": mrp_high, "delay (%)": 8.6,
                "planner delay (%)": 8.47, "delay difference": (lo + hi) / 2,
                "delay low": lo, "delay high": hi, "episodes": episodes,
                "fewer MRP": mrp_high < 0, "more delay shown": lo > 0,
                "no more delay shown": hi <= 0}
    table = pd.DataFrame(rows).T
    table.index.names = ["draw", "policy"]
    flags = table[["fewer MRP", "more delay shown", "no more delay shown"]].astype(bool)
    table["delay not told apart"] = ~flags["more delay shown"] & ~flags["no more delay shown"]
    table["goal met"] = flags["fewer MRP"] & flags["no more delay shown"]
    return table


def test_the_residual_goal_counts_seeds_and_needs_no_more_delay_shown():
    # Seed 0's delay interval lies across zero, seed 1's above, seed 2's at or below.
    table = _residual_rows([-1.2, 3.5, -2.0], [1.5, 6.8, -0.1])
    text = findings.residual_goal(table)
    assert "is not met: 1 of 3 seeds show both on both draws (seed 2)" in text
    assert "3 of 3 have fewer MRP" in text
    assert ("1 seed (seed 0) with a delay that cannot be told apart from the planner's, so not "
            "shown to be no more") in text
    assert "1 seed (seed 1) with more delay on at least one draw" in text
    # What "no more delay" means here is said, and no doubled space is left.
    assert "that of the delay difference at most 0" in text and "  " not in text
    # Every seed's delay shown no more: met.
    assert "is met: 3 of 3" in findings.residual_goal(_residual_rows([-2.0] * 3, [-0.5] * 3))
    # An interval across zero never counts as "no more delay".
    assert "is not met: 0 of 3" in findings.residual_goal(_residual_rows([-1.0] * 3, [1.0] * 3))
    assert "too few episodes" in findings.residual_goal(_residual_rows([-1.0] * 3, [1.0] * 3,
                                                                      episodes=12))
    shown = findings.residual_seeds(table)
    assert list(shown.index.get_level_values("robot")[:3]) == ["seed 0", "seed 1", "seed 2"]
    assert shown.iloc[0]["MRP"] == "480" and shown.iloc[0]["MRP difference [95% interval]"] == \
        "-106 [-170, -40]"
    assert shown.iloc[0]["verdict"] == "fewer MRP, delay that cannot be told apart"
    assert not shown.isin([True, False]).any().any()


def test_readable_tables_show_whole_counts_and_words():
    frame = pd.DataFrame({"MRP": [698.0, float("nan")], "delay (%)": [7.005282, 3.2],
                          "met": [True, False]})
    out = findings.readable(frame, counts=["MRP"], yes_no=["met"])
    assert out["MRP"].tolist() == ["698", ""] and out["delay (%)"].tolist() == ["7.01", "3.20"]
    assert out["met"].tolist() == ["yes", "no"]


def test_draws_and_comparisons_show_counts_whole_and_delay_in_points():
    draws = pd.DataFrame([
        {"method": "D* Lite + BehaviorCNN", "statistic": "caused", "a value": 1144.0,
         "b value": 991.0, "difference": -153.0, "low": -288.0, "high": -22.9,
         "differs": True},
        {"method": "D* Lite + BehaviorCNN", "statistic": "delay (%)", "a value": 9.95,
         "b value": 9.07, "difference": -0.88, "low": -2.2, "high": 0.27, "differs": False}])
    shown = findings.formatted_draws(draws)
    assert shown.iloc[0, 0] == "1144 → 991, -153 [-288, -23]"
    assert "points" in shown.columns[1]
    assert "(-0.88 [-2.2, +0.27] points)" in findings.draws_found(draws, 1000)


def test_the_papers_baseline_numbers_stand_beside_the_two_cell_row_only():
    table_one = pd.read_csv(FIGURES / "05_table_one_numbers.csv").set_index(
        ["episode set", "method"])
    paper_rows = {"D* Lite + Perfect": "Perfect prediction", "D* Lite + Baseline": None}
    headline = findings.headline(table_one, paper_rows, None, findings.AUTHORS_ROWS)
    by_method = headline.set_index("method")
    two_cell = "the authors' Baseline (two-cell rule)"
    assert list(headline["method"]).index(two_cell) == list(
        headline["method"]).index("D* Lite + Baseline") + 1
    assert by_method.loc["D* Lite + Baseline", "paper delay (%)"] == ""
    assert by_method.loc["D* Lite + Baseline", "paper MRP"] == ""
    assert by_method.loc[two_cell, "paper delay (%)"] == 7.57
    assert by_method.loc[two_cell, "paper MRP"] == 143
    assert by_method.loc[two_cell, "held-out: MRP"] == ""
    short = findings.short_headline(headline).set_index("method")
    assert short.loc["D* Lite + Baseline (3x3 block)", "paper delay (%)"] == ""
    assert short.loc[two_cell, "paper MRP"] != ""


def test_a_headline_of_before_the_two_cell_row_still_gives_it_its_own_short_row():
    old = pd.DataFrame([{"method": "D* Lite + Baseline", "paper delay (%)": 7.57,
                         "paper MRP": 143.0, "held-out: delay (%)": 186.0, "held-out: MRP": 1268.0,
                         "authors' protocol: delay (%)": 7.57,
                         "authors' protocol: their count": 144.0}])
    short = findings.short_headline(old).set_index("method")
    crowdnavs = short.loc["D* Lite + Baseline (3x3 block)"]
    assert crowdnavs["paper MRP"] == "" and crowdnavs["held-out MRP"] != ""
    authors = short.loc["the authors' Baseline (two-cell rule)"]
    assert authors["paper MRP"] != "" and authors["authors' code: their count"] != ""
    assert authors["held-out MRP"] == ""


def test_the_ablation_sentence_names_the_change_that_lowers_the_delay_most():
    table = pd.DataFrame({"delay (%)": [73.87, 57.7, 31.1, 30.5, 29.0, 40.0],
                          "MRP": [56, 48, 16, 15, 14, 30]},
                         index=["before", "+ tie-break", "+ 5 decisions per step", "+ slide",
                                "+ radii", "defaults, 1 decision per step"])
    line = findings.ablation_found(table, 5)
    assert '"+ 5 decisions per step": delay 57.7% -> 31.1%' in line
    assert "MRP 48 -> 16" in line and "By point values" in line
    assert "59% of the whole drop from 73.9% to 29%" in line
    rising = findings.ablation_found(table.assign(**{"delay (%)": [50, 40, 20, 60, 70, 1]}), 5)
    assert "of the whole drop" not in rising  # the changes together raise the delay
    assert "defaults" not in line  # the variants after the changes are no change
    assert "One control loop only" in findings.ablation_found(table, 1)


def test_the_ego_grid_goal_needs_the_delay_interval_at_or_below_zero():
    labels = ["Ego-grid PPO, converged at 8000 episodes, seed 0"]
    forest = "D* Lite + RandomForest"
    table = pd.DataFrame({"MRP": [300.0, 500.0], "delay (%)": [9.0, 8.5]},
                         index=labels + [forest])
    # Fewer MRP, and a delay interval that holds zero: not shown to be no more.
    pairs = pd.DataFrame([_comparison(forest, labels[0], "MRP", 500, 300, -250, -150),
                          _comparison(forest, labels[0], "delay (%)", 8.5, 9.0, -0.2, 1.2)])
    said = findings.rl_goal_paired(pairs, labels, table)
    assert "reached by no seed" in said and "a delay that cannot be told apart" in said
    assert "at or below 0" in said
    pairs.loc[1, ["low", "high"]] = (-1.0, -0.1)
    assert "reached by every seed" in findings.rl_goal_paired(pairs, labels, table)


def test_rows_not_compared_are_not_counted_among_the_intervals_read():
    rows = pd.DataFrame({"low": [0.5, -1.0, float("nan"), 0.0],
                         "high": [2.0, 1.0, float("nan"), 0.0],
                         "differs": [True, False, False, False]})
    # The NaN row was never compared and the one-point row cannot differ by chance.
    assert findings._live(rows) == (1, 2)
