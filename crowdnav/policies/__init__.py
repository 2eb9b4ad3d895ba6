"""Robot controllers.  A policy has ``reset(scene, episode, walkable, rng)``
and ``act(state) -> action`` (an index into :data:`crowdnav.grid.MOVES`);
see :class:`~crowdnav.policies.base.Policy`."""

from crowdnav.policies.base import Policy, action_towards
from crowdnav.policies.dstar_lite import DStarLitePolicy

__all__ = ["DStarLitePolicy", "Policy", "action_towards"]
