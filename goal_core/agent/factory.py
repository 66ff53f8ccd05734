"""Build agents by policy name: one place that knows which weights each policy uses."""

from __future__ import annotations

import logging
from typing import Dict, Optional

from goal_core.agent.agent import ObjectNavAgent
from goal_core.agent.config import ObjectNavConfig
from goal_core.agent.observation import EvidenceMapper
from goal_core.agent.policies.frontier import FrontierPolicy, RandomPolicy
from goal_core.agent.policies.imagination import ImaginationPolicy, ImaginedFrontierPolicy
from goal_core.agent.policies.oracle import OracleImaginer
from goal_core.maps import SemanticMap

logger = logging.getLogger(__name__)

# Shipped weights of the learned policies (same Imaginer class, different training).
POLICY_MODELS: Dict[str, str] = {
    'goal': 'models/imagination_goal.pt',
    'goal_no_llm': 'models/imagination_goal_no_llm.pt',
    'independent_coupling': 'models/imagination_independent.pt',
    'goal_frontier': 'models/imagination_goal.pt',     # an extension: imagination ranks frontiers
}
POLICIES = ('random', 'frontier', 'prior_only', 'goal_no_llm', 'independent_coupling', 'goal',
            'oracle', 'goal_frontier')
#: The policies whose waypoint is the argmax of an imagined target channel
#: (``ImaginationPolicy.choose_cell``); goal_frontier reads the channel per frontier segment.
ARGMAX_POLICIES = ('prior_only', 'goal_no_llm', 'independent_coupling', 'goal', 'oracle')


class UnknownPolicyError(ValueError):
    """A policy name that ``build_policy`` does not know."""


def load_imaginer(policy: str, checkpoint: Optional[str] = None):
    """The imaginer of a learned policy (``checkpoint`` overrides the shipped weights)."""
    from goal_core.imagination.imagine import Imaginer
    if checkpoint is None:
        from goal_core.assets import find_asset
        checkpoint = find_asset(POLICY_MODELS[policy])
    logger.info('policy %s: imagination weights %s', policy, checkpoint)
    return Imaginer.from_checkpoint(checkpoint)


def build_policy(name: str, truth: Optional[SemanticMap] = None,
                 cfg: ObjectNavConfig = ObjectNavConfig(), checkpoint: Optional[str] = None,
                 imaginer=None):
    """A waypoint policy by name (``truth`` is needed by 'oracle' only)."""
    if name == 'frontier':
        return FrontierPolicy(cfg.policy, cfg.exploration)
    if name == 'random':
        return RandomPolicy(cfg.policy)
    if name == 'oracle':
        if truth is None:
            raise ValueError("the 'oracle' policy needs the true map")
        return ImaginationPolicy(OracleImaginer(truth), 'oracle', cfg.policy, cfg.exploration)
    if name == 'prior_only':
        if imaginer is None:
            from goal_core.imagination.imagine import PriorOnlyImaginer
            imaginer = PriorOnlyImaginer()
        return ImaginationPolicy(imaginer, name, cfg.policy, cfg.exploration)
    if name == 'goal_frontier':
        return ImaginedFrontierPolicy(imaginer or load_imaginer(name, checkpoint), name,
                                      cfg.policy, cfg.exploration)
    if name in POLICY_MODELS:
        return ImaginationPolicy(imaginer or load_imaginer(name, checkpoint), name, cfg.policy,
                                 cfg.exploration)
    raise UnknownPolicyError(f'unknown policy {name!r}; choose one of {", ".join(POLICIES)}')


def build_mapper(mode: str, intrinsics=None, categories=None):
    """The mapper of an observation mode: 'gt' labels, 'learned' segmentation, 'gt2d'."""
    if mode == 'gt2d':
        return EvidenceMapper(categories)
    if mode == 'gt':
        from goal_core.agent.label_mapper import LabelMapper
        return LabelMapper(intrinsics, categories)
    if mode == 'learned':
        from goal_core.agent.learned_mapper import LearnedMapper
        return LearnedMapper(intrinsics, categories)
    raise ValueError(f'unknown observation mode {mode!r}')


def build_agent(policy, mapper, cfg: ObjectNavConfig = ObjectNavConfig(),
                seed: int = 0) -> ObjectNavAgent:
    return ObjectNavAgent(policy, mapper, cfg, seed)
