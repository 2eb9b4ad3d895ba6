"""crowdnav: the reproducible companion of Gaydashenko, Kudenko and Shpilman,
"A comparative evaluation of machine learning methods for robot navigation
through human crowds".

The library holds the Grand Central data layer (:mod:`crowdnav.data`), the
64x36 grid (:mod:`crowdnav.grid`), the train/test splits
(:mod:`crowdnav.splits`) and one plotting style (:mod:`crowdnav.plotting`);
the notebooks under ``notebooks/`` explain and orchestrate, and
``crowdnav reproduce`` runs them end to end.
"""

__version__ = "0.1.0"
