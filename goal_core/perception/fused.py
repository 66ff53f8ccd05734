"""How fused class probabilities are stored: one byte per class.

A voxel's fused probabilities (the running mean of the segmentation passes' softmax,
``incremental.fuse``) are kept as ``round(255 p)`` in uint8: 24 bytes a voxel for the 24
classes instead of 48 in float16, for the in-process agent (``VoxelHashMap.seg_prob``) and
segmentation_node (``RowSegmenter``) alike, so both still give the same labels. A step of
1/255 is far below what separates the classes a pass predicts; a pass whose change to a
class is under half a step (1/510 after the fusion weight) leaves it as it was.
"""

import numpy as np

FUSED_DTYPE = np.uint8
FUSED_SCALE = 255.0


def encode_fused(prob: np.ndarray, dtype=FUSED_DTYPE) -> np.ndarray:
    """(..., C) probabilities in [0, 1] -> the stored form of ``dtype`` (uint8: 255 p,
    rounded; a float dtype: as is)."""
    prob = np.asarray(prob, np.float32)
    if np.dtype(dtype) == np.uint8:
        return np.rint(np.clip(prob, 0.0, 1.0) * FUSED_SCALE).astype(np.uint8)
    return prob.astype(dtype)


def decode_fused(stored: np.ndarray) -> np.ndarray:
    """The stored form (uint8 or float) -> (..., C) float32 probabilities."""
    stored = np.asarray(stored)
    if stored.dtype == np.uint8:
        return stored.astype(np.float32) / np.float32(FUSED_SCALE)
    return stored.astype(np.float32)
