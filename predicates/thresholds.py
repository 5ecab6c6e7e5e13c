"""When a learned literal counts as holding: the thresholds every package reads from one place.

* ``holds`` (``--threshold``, 0.5): a literal a planned step aimed at holds
  when its probability exceeds it; a subgoal is met when all of its literals do.
* ``hold`` (``--hold-threshold``, 0.8): a literal no step aimed at (one the
  scene is believed to satisfy already, or the goal as observed after a step)
  holds only above it; ``held`` is the larger of the two.
* ``movable`` (0.5): the movable head's cut-off; a segment at or below it is
  treated as a fixture (pruned from the search, and a box the arm's collision
  scene keeps fixed).
"""

from __future__ import annotations

from dataclasses import dataclass

MOVABLE_CUTOFF = 0.5


@dataclass(frozen=True)
class Thresholds:
    holds: float = 0.5
    hold: float = 0.8
    movable: float = MOVABLE_CUTOFF

    def __post_init__(self) -> None:
        for name in ("holds", "hold", "movable"):
            v = getattr(self, name)
            if not 0.0 < v < 1.0:
                raise ValueError(f"threshold {name}={v} must lie in (0, 1)")

    @property
    def held(self) -> float:
        """Above this an observed literal holds without a step aiming at it (never below ``holds``)."""
        return max(self.hold, self.holds)

    @classmethod
    def of(cls, config) -> "Thresholds":
        """From any config with ``threshold`` and ``hold_threshold`` (PlanConfig, SearchConfig)."""
        return cls(holds=config.threshold, hold=config.hold_threshold)
