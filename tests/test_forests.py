"""Notebook 03's forest search as a recorded training result, and its forests fitted once."""

import json
from pathlib import Path

import numpy as np
import pandas as pd

from crowdnav import data, forests

FIGURES = Path(__file__).resolve().parents[1] / "figures"


def smoke_windows(home):
    trajectories = data.load_grand_central(home)
    annotated = data.load_grand_central(home, min_length=1, fill_gaps="none")
    split = forests.split_protocols(trajectories, annotated)["random split"]
    scale = forests.SCALES[True]
    return trajectories, {"random split": {
        "train": forests.windows_of(trajectories, split, "train", scale["n_train"]),
        "val": forests.windows_of(trajectories, split, "val", scale["n_eval"])}}


def test_the_recorded_full_search_is_the_committed_table():
    # The run writes the recorded table as notebook 03's: the committed one, byte for byte.
    assert forests.tuning_path(False).read_bytes() == \
        (FIGURES / "03_random_forest_tuning.csv").read_bytes()
    key = json.loads(forests.tuning_path(False).with_suffix(".json").read_text())
    assert {k: key[k] for k in ("n_tune", "grid", "seed")} == \
        {k: v for k, v in forests._key(False, 0, "").items() if k != "annotation_digest"}
    table = pd.read_csv(forests.tuning_path(False))
    assert table.to_csv(index=False) == forests.tuning_path(False).read_text()  # read as written
    assert forests.best_params(table, key["grid"]) == {"n_estimators": 40, "min_samples_leaf": 5}


def test_the_recorded_search_gives_what_searching_again_gives(real_data_home):
    trajectories, windows = smoke_windows(real_data_home)
    recorded, kept = forests.search(windows, smoke=True, digest=trajectories.digest)
    again, best = forests.search(windows, smoke=True, retrain=True, digest=trajectories.digest)
    columns = [c for c in again if c != "fit_seconds"]  # times differ from run to run
    pd.testing.assert_frame_equal(recorded[columns], again[columns])
    val = windows["random split"]["val"]
    np.testing.assert_array_equal(kept.predict(val.past), best.predict(val.past))


def test_a_forest_fitted_once_is_loaded_after(real_data_home):
    trajectories, windows = smoke_windows(real_data_home)
    train = windows["random split"]["train"].sample(500, 0)
    params = {"n_estimators": 3, "min_samples_leaf": 5}
    first = forests.fitted_forest("test", train, params, smoke=True, digest=trajectories.digest)
    again = forests.fitted_forest("test", train, params, smoke=True, digest=trajectories.digest)
    assert again.metadata["fit_seconds"] == first.metadata["fit_seconds"]  # loaded, not refitted
    other = forests.fitted_forest("test", train, {**params, "min_samples_leaf": 1}, smoke=True,
                                  digest=trajectories.digest)
    assert other.get_params()["min_samples_leaf"] == 1
