"""Numbers as the paper states them, to print beside the reproduced ones.

Gaydashenko, Kudenko, Shpilman, "A comparative evaluation of machine
learning methods for robot navigation through human crowds".  Each constant
names the section or table it comes from; nothing here is computed.
"""

DATASET = {
    "trajectories": 12684,  # section III
    "kept with >= 10 points": 12244,  # section III
    "mean length (points)": 37,  # section III
    "frames": 6001,  # section III
    "mean step dx (px)": 35,  # section III, "35 pixels for the horizontal coordinate"
    "mean step dy (px)": 30,  # section III, "30 pixels for the vertical one"
}
"""Section III, "Crowd movement dataset"."""

GRID = {"columns": 64, "rows": 36}
"""Section III, Fig. 2."""

PREDICTION_ERROR = {"RandomForest": 0.27, "BehaviorCNN": 0.02}
"""Section V-A: "For Random Forest Regression, the NMSE was 0.27, and
Behavioral CNN significantly lowered this to 0.02"."""

AUTHORS_CODE_RFR_SKILL = {20: 0.246, 30: 0.259, 40: 0.265}
"""The skill score the authors' published code reports for random forests of
20 / 30 / 40 trees: the paper's "0.27" is this number rounded, not its
NMSE formula."""

TABLE_I = {
    "Perfect prediction": {"delay (%)": 1.44, "SR": 0, "SP": 0, "MRP": 0},
    "Baseline": {"delay (%)": 7.57, "SR": 0, "SP": 0, "MRP": 143},
    "RFR": {"delay (%)": 1.39, "SR": 0, "SP": 0, "MRP": 67},
    "Behavior-CNN": {"delay (%)": 1.42, "SR": 0, "SP": 0, "MRP": 25},
    "SA-CADRL (checkpoint)": {"delay (%)": 1.57, "SR": 183, "SP": 0, "MRP": 8},
    "Grid-SA-CADRL": {"delay (%)": 1.46, "SR": 51, "SP": 0, "MRP": 3},
}
"""Table I, "taken over 1000 paths"."""
