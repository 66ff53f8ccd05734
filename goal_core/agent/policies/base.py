"""The one waypoint-policy interface: given the agent's state, propose a long-term goal."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol, Tuple

import numpy as np

from goal_core.maps import SemanticMap

Cell = Tuple[int, int]


@dataclass
class PolicyContext:
    """What a policy may look at when asked for a waypoint.

    Attributes:
        semantic: the agent's current map.
        target: target category name.
        agent_cell: (row, col) of the agent.
        traversible: (H, W) bool planning grid.
        distance_from_agent_m: (H, W) geodesic metres from the agent (inf = unreachable).
        known: (H, W) bool observed cells.
        free: (H, W) bool observed free cells.
        invalid: (H, W) bool cells no waypoint may be placed in (abandoned areas).
        step: agent step index.
        rng: the episode's random generator.
        occupied: (H, W) bool observed obstacle cells (None if not known).
    """

    semantic: SemanticMap
    target: str
    agent_cell: Cell
    traversible: np.ndarray
    distance_from_agent_m: np.ndarray
    known: np.ndarray
    free: np.ndarray
    invalid: np.ndarray
    step: int
    rng: np.random.Generator
    occupied: Optional[np.ndarray] = None


@dataclass
class Proposal:
    """A long-term waypoint.

    Attributes:
        cell: (row, col), or ``None`` when the policy has nothing to offer.
        source: 'imagination' | 'frontier' | 'area_potential' | 'frontier_random' |
            'random' | 'none'.
        imagined: the imagined full map when imagination ran (else ``None``).
        target_prob: (H, W) imagined target probability when imagination ran.
        elapsed_s: seconds spent in imagination for this proposal.
    """

    cell: Optional[Cell]
    source: str
    imagined: Optional[SemanticMap] = None
    target_prob: Optional[np.ndarray] = None
    elapsed_s: float = 0.0


class WaypointPolicy(Protocol):
    """Every policy (goal, frontier, random, oracle, ...) implements this."""

    name: str

    def reset(self, target: str, seed: Optional[int] = None) -> None:
        """Start a new episode. ``seed``: the episode's seed; a policy that draws noise
        (the imaginer's) restarts its generator from it, so an episode's result does not
        depend on the episodes run before it in the same process."""

    def propose(self, ctx: PolicyContext) -> Proposal:
        """A new waypoint for the agent."""

    def is_stale(self, ctx: PolicyContext, cell: Cell) -> bool:
        """Whether the current waypoint ``cell`` no longer makes sense (e.g. frontier explored)."""
