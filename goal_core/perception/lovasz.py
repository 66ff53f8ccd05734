"""Lovasz-softmax loss (Berman, Rannen Triki and Blaschko, CVPR 2018), written from the paper.

For each class c, the per-point errors ``|fg_c - p_c|`` are sorted in decreasing order and
dotted with the gradient of the Lovasz extension of the Jaccard loss evaluated at the
sorted ground truth; the loss averages that over classes present in the batch.
"""

from __future__ import annotations

import torch


def lovasz_jaccard_grad(fg_sorted: torch.Tensor) -> torch.Tensor:
    """Gradient of the Lovasz extension of the Jaccard loss for foreground sorted by error."""
    n_fg = fg_sorted.sum()
    intersection = n_fg - fg_sorted.cumsum(0)
    union = n_fg + (1.0 - fg_sorted).cumsum(0)
    jaccard = 1.0 - intersection / union
    if len(jaccard) > 1:
        jaccard = torch.cat([jaccard[:1], jaccard[1:] - jaccard[:-1]])
    return jaccard


def lovasz_softmax(probs: torch.Tensor, labels: torch.Tensor, ignore_index: int = -1,
                   only_present: bool = True) -> torch.Tensor:
    """Lovasz-softmax of (P, C) probabilities against (P,) integer labels."""
    valid = labels != ignore_index
    probs, labels = probs[valid], labels[valid]
    if probs.numel() == 0:
        return probs.sum() * 0.0
    losses = []
    for c in range(probs.shape[1]):
        fg = (labels == c).to(probs.dtype)
        if only_present and fg.sum() == 0:
            continue
        errors = (fg - probs[:, c]).abs()
        errors_sorted, order = torch.sort(errors, descending=True)
        losses.append(torch.dot(errors_sorted, lovasz_jaccard_grad(fg[order])))
    if not losses:
        return probs.sum() * 0.0
    return torch.stack(losses).mean()
