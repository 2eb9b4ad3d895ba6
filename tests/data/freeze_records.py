"""Write ``frozen_records.csv``: the sample records of the cases with no
per-episode records in ``figures/`` (see ``tests/test_records.py``).

Run once, from the evaluator whose behaviour is to be kept:

    CROWDNAV_DATA=... python tests/data/freeze_records.py
"""

import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from test_records import FROZEN, FROZEN_CASES, frozen_case, setting  # noqa: E402

from crowdnav.data import get_data_home  # noqa: E402


def main():
    state = setting.__wrapped__(get_data_home())
    tables = [frozen_case(state, set_name, which, horizon).assign(case=case, set=set_name)
              for case, set_name, which, horizon in FROZEN_CASES]
    pd.concat(tables).to_csv(FROZEN, index=False)
    print(f"wrote {FROZEN}")


if __name__ == "__main__":
    main()
