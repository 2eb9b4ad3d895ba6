"""An evaluation protocol as data: every choice between the authors' and crowdnav's.

The paper's D* Lite rows (Table I) were made by the authors' code
(:mod:`crowdnav.authors`); crowdnav's Table I by its own simulator.  The two
differ in many choices at once.  :class:`Protocol` holds each choice as one
field, so that the two ends are two values of it (:meth:`Protocol.authors`,
:meth:`Protocol.crowdnav`) and the ladder's rungs (:data:`crowdnav.ladder.RUNGS`)
are the values met when the fields are changed one at a time.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

__all__ = ["CHOICES", "Protocol"]

CHOICES = {
    "crowd": ("raw", "filled", "everyone"),
    "walls": ("authors", "episodes"),
    "planner": ("authors", "crowdnav"),
    "obstacles": ("authors", "forecast"),
    "collisions": ("step", "pedestrian"),
    "optimal": ("chebyshev", "shortest"),
    "episodes": ("authors", "held-out"),
    "predictors": ("oracles", "real"),
}
"""The values each categorical field of :class:`Protocol` takes."""


@dataclass(frozen=True)
class Protocol:
    """The choices of one evaluation protocol.

    Attributes
    ----------
    crowd : {"raw", "filled", "everyone"}
        The pedestrians: the raw annotated points of the files with at least
        10 points (the authors' table), the same with skipped steps filled by
        linear interpolation, or everyone the replay simulator shows (also the
        411 shorter files, and crowdnav's cell mapping).
    walls : {"authors", "episodes"}
        The static obstacles: the authors' grid, or the grid the episode set
        is replayed on (the open grid for the authors' episodes, whose
        endpoints are not all walkable on crowdnav's mask; crowdnav's walkable
        mask for generated ones).
    planner : {"authors", "crowdnav"}
        Their D* Lite (unbounded grid, cost 0 for unblocked cells, an
        expansion cap) or crowdnav's (bounded, unit costs, no cap).
    obstacles : {"authors", "forecast"}
        What a robot blocks: the authors' rule (its 8 neighbours occupied now
        and next step; the dummy robot's blocks around pedestrians) or
        crowdnav's (the cells forecast occupied; the Baseline's 3x3 block of
        every pedestrian).
    horizon : int
        Steps of forecast used: a cell at king distance ``k <= horizon`` is
        blocked when forecast occupied ``k`` steps ahead.
    collisions : {"step", "pedestrian"}
        The collision rule (:func:`crowdnav.collisions.classify`), and with
        it the episode loop: once per step at the top of the step, the
        authors' loop (:func:`crowdnav.authors.drive`); per pedestrian after
        each move, crowdnav's simulator (:class:`crowdnav.sim.Simulator`).
    optimal : {"chebyshev", "shortest"}
        The optimal steps a delay is measured against: the king-move distance
        (the authors', walls ignored) or the shortest path around the walls
        in force.
    episodes : {"authors", "held-out"}
        The authors' 975 episodes, or episodes generated in the held-out last
        20% of the recording.
    step_cap : int
        Steps after which crowdnav's simulator stops an episode (a timeout).
        The authors' loop has no cap; it runs with a guard far above any
        finish (:data:`crowdnav.ladder.AUTHORS_LOOP_GUARD`), so that both ends
        share this value and no rung changes it.
    predictors : {"oracles", "real"}
        Noisy oracles in place of the learned predictors (what the authors
        ran), or the random forest and Behavior-CNN themselves.
    """

    crowd: str = "raw"
    walls: str = "authors"
    planner: str = "authors"
    obstacles: str = "authors"
    horizon: int = 1
    collisions: str = "step"
    optimal: str = "chebyshev"
    episodes: str = "authors"
    step_cap: int = 200
    predictors: str = "oracles"

    def __post_init__(self):
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"Protocol {name} must be one of {allowed}, got "
                                 f"{getattr(self, name)!r}")
        for name in ("horizon", "step_cap"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"Protocol {name} must be a whole number, 1 or more; got "
                                 f"{value!r}")

    @classmethod
    def authors(cls) -> Protocol:
        """The authors' protocol: with it their ``results.npy`` is regenerated exactly."""
        return cls()

    @classmethod
    def crowdnav(cls) -> Protocol:
        """crowdnav's protocol: Table I's held-out reading."""
        return cls(crowd="everyone", walls="episodes", planner="crowdnav", obstacles="forecast",
                   horizon=5, collisions="pedestrian", optimal="shortest",
                   episodes="held-out", predictors="real")

    def replace(self, **changes) -> Protocol:
        """A copy with ``changes`` made (:func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)

    def differences(self, other: Protocol) -> list[str]:
        """The names of the fields in which ``other`` differs from this protocol."""
        return [f.name for f in dataclasses.fields(self)
                if getattr(self, f.name) != getattr(other, f.name)]
