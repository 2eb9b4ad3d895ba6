"""Locate, parse and validate the data sets; the :class:`Trajectories` container.

The Grand Central annotations (Yi, Li, Wang, CVPR 2015; the paper's section
III) are 12,684 text files, one per pedestrian, each a whitespace-separated
list of ``x y frame`` triplets in pixels of the 1920x1080 frame.  Frames run
0..120000 in steps of 20 video frames; one step of crowdnav is one annotated
frame (0.8 s).

Where the data lives
--------------------
:func:`get_data_home` names the folder: an explicit argument, else the
``CROWDNAV_DATA`` environment variable, else ``data/`` in the checkout.
``crowdnav fetch`` (:mod:`crowdnav.fetch`) downloads the pinned sources into
it.  The parsed annotations are cached in :func:`cache_dir` under a name
that contains the annotation digest, so a changed file is never served from
a stale cache.

By topic: :mod:`~crowdnav.data.home` (where things live),
:mod:`~crowdnav.data.annotations` (the files, parsed and validated),
:mod:`~crowdnav.data.trajectories` (the container) and
:mod:`~crowdnav.data.grand_central` (loading, through the cache).
"""

from crowdnav.data.annotations import FRAME_STEP, annotation_digest
from crowdnav.data.grand_central import load_grand_central, load_homography
from crowdnav.data.home import (
    DataError,
    annotation_dir,
    cache_dir,
    checkout_root,
    get_data_home,
    models_dir,
)
from crowdnav.data.trajectories import Snapshot, Trajectories, Trajectory

__all__ = [
    "FRAME_STEP",
    "DataError",
    "Snapshot",
    "Trajectories",
    "Trajectory",
    "annotation_digest",
    "annotation_dir",
    "cache_dir",
    "checkout_root",
    "get_data_home",
    "load_grand_central",
    "load_homography",
    "models_dir",
]
