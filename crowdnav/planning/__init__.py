"""Grid planners: D* Lite (incremental) and A* (from scratch, the reference)."""

from crowdnav.planning.dstar_lite import DStarLite
from crowdnav.planning.reference import astar, distances_to

__all__ = ["DStarLite", "astar", "distances_to"]
