"""The ladder (crowdnav.ladder): rung 0 is the authors' replay, each rung is
one change, and its statistics are the bootstrap of the records."""

import numpy as np
import pandas as pd
import pytest

from crowdnav import authors, ladder


def test_rungs_are_numbered_in_order_and_named():
    numbers = [r.number for r in ladder.RUNGS]
    assert numbers == list(range(len(ladder.RUNGS)))
    assert len({r.name for r in ladder.RUNGS}) == len(ladder.RUNGS)
    assert list(ladder.table().columns) == ["rung", "name", "change", "marks"]


def _records(steps, optimal, collisions):
    n = len(steps)
    return pd.DataFrame({"steps": steps, "optimal_steps": optimal, "collisions": collisions,
                         "reached": np.ones(n, bool), "timeout": np.zeros(n, bool)})


def test_interval_is_the_ratio_of_sums_with_a_bracketing_interval():
    recs = _records([11, 22, 30, 12], [10, 20, 30, 10], [0, 2, 1, 0])
    out = ladder.interval(recs, n_resamples=500, seed=1)
    assert out["delay (%)"] == pytest.approx((75 / 70 - 1) * 100)
    assert out["collisions"] == 3
    assert out["delay (%) low"] <= out["delay (%)"] <= out["delay (%) high"]
    assert out["collisions low"] <= 3 <= out["collisions high"]
    assert out["delay (%) low"] < out["delay (%) high"]


def _loop_runs(rng, n=300, extra=0.0):
    optimal = rng.integers(5, 30, n)
    hardness = rng.gamma(0.5, 1.0, n)
    return _records(optimal + rng.integers(0, 3, n), optimal,
                    rng.poisson(hardness + extra)).rename_axis("episode")


def _simulator_runs(loop, rng):
    n = len(loop)
    return loop.drop(columns="collisions").reset_index().assign(
        SR=0, SP=rng.poisson(0.2, n), MRP=rng.poisson(0.5, n), held=0, swaps=0)


def test_steps_are_paired_and_describe_states_only_what_differs():
    rng = np.random.default_rng(0)
    base = {robot: _loop_runs(rng, n=1000) for robot in ladder.ROBOTS}  # the paper's scale
    records = {(0, robot): recs for robot, recs in base.items()}
    # Rung 1: the same runs but Baseline, with one more collision in every third episode.
    records.update({(1, robot): recs for robot, recs in base.items()})
    baseline = base["Baseline"].copy()
    baseline.loc[::3, "collisions"] += 1
    records[(1, "Baseline")] = baseline
    # Rung 7 changes the collision rule: crowdnav's simulator counts.
    records.update({(7, robot): _simulator_runs(base[robot], rng) for robot in ladder.ROBOTS})
    table = ladder.summarise(records, n_resamples=300)
    changes = ladder.steps(records, n_resamples=300)
    # Two named counts, each only at the rungs of its rule.
    at0, at7 = table[table.rung == 0], table[table.rung == 7]
    assert at0["their count"].notna().all() and at0["caused"].isna().all()
    assert at7["caused"].notna().all() and at7["their count"].isna().all()
    assert at0["MRP"].isna().all() and (at7["caused"] == at7["SP"] + at7["MRP"]).all()
    one = changes[(changes.rung == 1) & (changes.statistic == "their count")].set_index("robot")
    assert one.loc["Baseline", "differs"] and one.loc["Baseline", "difference"] == 334  # 1000 / 3
    assert not one.drop(index="Baseline")["differs"].any()
    assert changes[changes.rung == 1]["paired"].all()
    seven = changes[changes.rung == 7]
    assert set(seven["statistic"]) == {"delay (%)", "caused"}
    assert not seven.loc[seven.statistic == "caused", "compared"].any()
    text = ladder.describe(table, changes)
    # A smoke run's dozen episodes a rung: no change is stated, only that they are too few.
    few = ladder.describe(table.assign(episodes=12), changes)
    assert "too few episodes to tell" in few and "**their count" not in few
    # The Baseline named for the rule it blocks by at each rung (the authors' two-cell rule
    # before rung 6, crowdnav's 3x3 block from it on), and delay differences in points.
    assert "Rung 1, optimal on their grid**: Baseline (two-cell rule): **their count" in text
    assert {ladder.method_name(r, "Baseline") for r in (5, 6)} == {
        "Baseline (two-cell rule)", "Baseline (3x3 block)"}
    assert "Perfect: **" not in text.split("Rung 1")[1].split("\n")[0]
    assert "only the delay is compared" in text


@pytest.fixture(scope="module")
def home(real_data_home):
    return real_data_home


def test_rung_zero_is_the_authors_replay_and_rung_one_changes_only_the_optimum(home):
    episodes = range(15)
    loop = ladder.loop_records(rungs=(0, 1), robots=("Perfect", "Baseline"), data_home=home,
                               episodes=episodes)
    published = authors.published(home).iloc[:15]
    for robot, row in (("Perfect", "cuddly"), ("Baseline", "dummy")):
        np.testing.assert_array_equal(loop[(0, robot)]["steps"], published[row, "steps"])
        np.testing.assert_array_equal(loop[(0, robot)]["collisions"],
                                      published[row, "collisions"])
        zero, one = loop[(0, robot)], loop[(1, robot)]
        pd.testing.assert_series_equal(zero["steps"], one["steps"])
        assert (one["optimal_steps"] >= zero["optimal_steps"]).all()


def test_loop_rungs_run_and_keep_their_endpoints(home):
    gen = authors.episodes(home)
    for rung in (2, 5, 6):
        recs = ladder.run_loop("oracle 0.732", rung, home, episodes=range(6))
        assert len(recs) == 6 and not recs["timeout"].any()
        assert (recs["steps"] >= gen["optimal_steps"][:6].to_numpy()).all()
    with pytest.raises(ValueError, match="authors' loop"):
        ladder.run_loop("Perfect", 7, home)


# --------------------------------------------------------------------------
# rung 0 without the planner filter


@pytest.fixture(scope="module")
def unfiltered(home):
    # The first 30 candidates: 12 published episodes among them, and cycles.
    return ladder.unfiltered_records(robots=("Baseline",), data_home=home, n=30)["Baseline"]


def test_unfiltered_baseline_reproduces_the_published_rows_among_the_candidates(home,
                                                                                unfiltered):
    assert len(unfiltered) == 30 and list(unfiltered.index) == list(range(30))
    kept = unfiltered[unfiltered["published"] >= 0]
    assert len(kept) == 12 and (kept["outcome"] == "finished").all()
    # The dummy robot draws no random numbers: the stream cannot differ.
    expected = authors.published(home)["dummy"].loc[kept["published"].to_numpy()]
    np.testing.assert_array_equal(kept["steps"].to_numpy(int), expected["steps"])
    np.testing.assert_array_equal(kept["collisions"].to_numpy(int), expected["collisions"])
    optimal = authors.episodes(home)["optimal_steps"].loc[kept["published"].to_numpy()]
    np.testing.assert_array_equal(kept["optimal_steps"], optimal)


def test_a_candidate_whose_path_extraction_cycles_is_recorded_not_raised(home, unfiltered):
    e = authors.generator_candidates(home).iloc[4]
    with pytest.raises(authors.PathCycleError):
        authors.run_episode(authors.load_crowd(home), authors.static_cells(), e.start_step,
                            (e.start_row, e.start_col), (e.goal_row, e.goal_col),
                            authors.dummy_obstacles, np.random.RandomState(0))
    row = unfiltered.loc[4]
    assert row["outcome"] == "cycle" and not row["reached"] and not row["timeout"]
    assert pd.isna(row["steps"]) and pd.isna(row["collisions"])
    assert set(unfiltered["outcome"]) <= set(ladder.OUTCOMES)
    assert (unfiltered["outcome"] == "cycle").sum() == 30 - unfiltered["reached"].sum()


def test_the_baseline_split_over_workers_gives_the_same_records(home, unfiltered, monkeypatch):
    monkeypatch.setattr("crowdnav.parallel.IN_PROCESS_BELOW", 0)  # workers, however few
    split = ladder.unfiltered_records(robots=("Baseline",), data_home=home, n=30,
                                      n_jobs=2)["Baseline"]
    pd.testing.assert_frame_equal(split, unfiltered, check_exact=True)
    with pytest.raises(ValueError, match="cannot be split"):
        ladder.robot_unfiltered("Perfect", home, n=4, part=(0, 2))


def _unfiltered_records(outcomes, steps, optimal, collisions):
    out = pd.DataFrame({"steps": pd.array(steps, dtype="Int64"),
                        "collisions": pd.array(collisions, dtype="Int64"),
                        "outcome": outcomes, "optimal_steps": optimal})
    out["published"] = -1
    out["reached"], out["timeout"] = out["outcome"] == "finished", out["outcome"] == "capped"
    return out


def test_selection_table_sets_the_published_rows_beside_all_candidates(monkeypatch):
    rung0 = {"Perfect": _records([11, 22, 30, 12], [10, 20, 30, 10], [0, 2, 1, 0]),
             "Baseline": _records([12, 25, 33], [10, 20, 30], [1, 1, 0])}
    loop = {(0, robot): recs for robot, recs in rung0.items()}
    unfiltered = {
        "Perfect": _unfiltered_records(["finished", "cycle", "finished", "capped"],
                                       [11, None, 40, 200], [10, 5, 20, 8], [0, None, 3, 9]),
        "Baseline": _unfiltered_records(["cycle", "finished", "cycle"], [None, 12, None],
                                        [4, 10, 6], [None, 2, None]),
    }
    table = ladder.selection_table(loop, unfiltered, n_resamples=300, seed=2)
    assert list(table.columns) == [
        "robot", "episodes", "candidates", "finished", "cycle", "capped", "delay (%)",
        "delay (%) low", "delay (%) high", "collisions per 1000", "collisions per 1000 low",
        "collisions per 1000 high", "delay (%) (paper)", "collisions per 1000 (paper)",
        *(f"{stat} difference{end}" for stat in ("delay (%)", "collisions per 1000")
          for end in ("", " low", " high"))]
    assert list(table["episodes"]) == list(ladder.SELECTION_SETS) * 2
    for robot, recs in rung0.items():
        row = table[(table.robot == robot) & (table.episodes == "published")].iloc[0]
        expected = ladder.interval(recs, n_resamples=300, seed=2)
        for key in ("delay (%)", "delay (%) low", "delay (%) high"):
            assert row[key] == expected[key]
        for end in ("", " low", " high"):
            assert row[f"collisions per 1000{end}"] == pytest.approx(
                expected[f"collisions{end}"] * 1000 / len(recs))
        assert row["finished"] == row["candidates"] == len(recs)
        assert row["delay (%) (paper)"] == ladder.paper_values()[robot]["delay (%)"]
    everything = table[(table.robot == "Perfect") & (table.episodes == "all candidates")].iloc[0]
    assert (everything["candidates"], everything["finished"], everything["cycle"],
            everything["capped"]) == (4, 2, 1, 1)
    # Over the finished runs only: 51 steps for 30 optimal, 3 collisions in 2 episodes.
    assert everything["delay (%)"] == pytest.approx(70)
    assert everything["collisions per 1000"] == pytest.approx(1500)
    assert np.isnan(everything["delay (%) (paper)"])
    # Four published episodes, not the authors' 975: no difference is stated.
    assert "too few episodes to tell" in ladder.describe_selection(table)
    assert "lower on the published" not in ladder.describe_selection(table)
    monkeypatch.setattr("crowdnav.selection.PUBLISHED", 1)  # judged as at the paper's scale
    text = ladder.describe_selection(table)
    assert "**Perfect**: 2 of 4 candidates finish (1 ends in a cycle" in text
    # Not the same episodes: a difference is stated only when its unpaired interval (all
    # candidates minus published) excludes zero; overlapping intervals are no test.
    perfect = next(line for line in text.split("\n") if line.startswith("* **Perfect**"))
    low, high = everything["delay (%) difference low"], everything["delay (%) difference high"]
    assert low <= everything["delay (%) difference"] <= high
    assert everything["delay (%) difference"] == pytest.approx(
        everything["delay (%)"] - table[(table.robot == "Perfect")
                                        & (table.episodes == "published")].iloc[0]["delay (%)"])
    apart = low > 0
    assert ("Delay is lower on the published episodes" in perfect) == apart
    assert ("cannot be told apart" in perfect) == (not apart or not (
        everything["collisions per 1000 difference low"] > 0
        or everything["collisions per 1000 difference high"] < 0))
    assert "overlap" not in text and "drawn unpaired" in text
    assert "70.00% [" in perfect and "lowers" not in text
    assert "Baseline robot's planner finishing" in text and "1 of 3 candidates" in text


def test_authors_loops_are_run_once_and_rerun_when_their_inputs_change(home, tmp_path,
                                                                      monkeypatch):
    from crowdnav import cache

    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path))
    runs = []

    def loop_records(**kwargs):
        runs.append("loop")
        return {(0, "Perfect"): pd.DataFrame({"steps": [3]})}

    def unfiltered_records(**kwargs):
        runs.append("unfiltered")
        return {"Perfect": pd.DataFrame({"steps": [4]})}

    monkeypatch.setattr(ladder, "loop_records", loop_records)
    monkeypatch.setattr(ladder, "unfiltered_records", unfiltered_records)
    first = ladder.authors_loops(smoke=True, data_home=home)
    again = ladder.authors_loops(smoke=True, data_home=home)
    assert runs == ["loop", "unfiltered"]
    assert again[0][(0, "Perfect")].equals(first[0][(0, "Perfect")])
    assert again[1]["Perfect"]["steps"].tolist() == [4]
    ladder.authors_loops(smoke=True, seed=1, data_home=home)
    assert len(runs) == 4  # another seed
    monkeypatch.setattr(cache, "source_digest", lambda: "changed code")
    ladder.authors_loops(smoke=True, seed=1, data_home=home)
    assert len(runs) == 6  # the same seed, but other code


# --------------------------------------------------------------------------
# the rungs as data


def test_consecutive_rungs_differ_in_exactly_one_protocol_field():
    from crowdnav.protocol import Protocol

    assert ladder.RUNGS[0].protocol == Protocol.authors()
    assert ladder.RUNGS[-1].protocol == Protocol.crowdnav()
    for before, after in zip(ladder.RUNGS, ladder.RUNGS[1:]):
        assert before.protocol.differences(after.protocol) == [after.field], after.name
    assert ladder.LOOP_RUNGS + ladder.SIMULATOR_RUNGS == tuple(range(len(ladder.RUNGS)))


def test_a_rung_changing_two_fields_or_a_bad_value_is_refused():
    from crowdnav.protocol import Protocol

    with pytest.raises(ValueError, match="exactly one field"):
        ladder._rungs([("a", {}, ""), ("b", {"crowd": "filled", "horizon": 5}, "")])
    with pytest.raises(ValueError, match="crowd must be one of"):
        Protocol(crowd="somebody")
    with pytest.raises(ValueError, match="horizon must be a whole number"):
        Protocol(horizon=0)


def test_one_collision_rule_counts_per_pedestrian_or_per_step():
    from crowdnav.collisions import Collisions, classify

    # Two pedestrians walk into the robot's cell, which it stayed in.
    ids, before, after = np.array([1, 2]), np.array([[0, 1], [1, 0]]), np.array([[0, 0], [0, 0]])
    assert classify((0, 0), (0, 0), ids, before, ids, after) == Collisions(SR=2)
    assert classify((0, 0), (0, 0), ids, before, ids, after, per="step") == Collisions(SR=1)
    # The robot moves onto one standing and one arriving pedestrian: per step, MRP.
    before = np.array([[0, 1], [1, 1]])
    after = np.array([[0, 1], [0, 1]])
    assert classify((0, 0), (0, 1), ids, before, ids, after) == Collisions(SP=1, MRP=1)
    assert classify((0, 0), (0, 1), ids, before, ids, after, per="step") == Collisions(MRP=1)
    with pytest.raises(ValueError, match="per must be"):
        classify((0, 0), (0, 0), ids, before, ids, after, per="episode")


def test_a_delay_change_sets_in_bold_the_pair_its_difference_is_of():
    # The paired delay over the episodes both rungs finished (36.37 -> 48.37) differs
    # from the table's (42.91 -> 48.37): the difference +12.00 is of the first pair.
    row = pd.Series({"statistic": "delay (%)", "before": 36.37, "after": 48.37,
                     "difference": 12.0, "low": 4.32, "high": 21.11, "left out": 1})
    said = ladder._change(row, (42.91, 48.37))
    assert said.startswith("**delay 36.37% → 48.37% over the episodes both rungs finished** "
                           "(+12.00 points [+4.32, +21.11]")
    assert "the table's 42.91% → 48.37%" in said and "**delay 42.91%" not in said
    same = ladder._change(row, (36.37, 48.37))
    assert same.startswith("**delay 36.37% → 48.37%** (+12.00 points") and "table's" not in same
