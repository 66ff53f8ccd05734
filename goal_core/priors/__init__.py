"""LLM spatial priors: distance/confidence matrices and the Gaussian prior field (eq. 4-7)."""

from goal_core.priors.matrices import (PriorFormatError, PriorMatrices, load_prior,
                                       load_prior_file, save_prior)
from goal_core.priors.field import PriorFieldConfig, ObservedObject, cluster_objects, prior_field

__all__ = ['PriorFormatError', 'PriorMatrices', 'load_prior', 'load_prior_file', 'save_prior',
           'PriorFieldConfig', 'ObservedObject', 'cluster_objects', 'prior_field']
