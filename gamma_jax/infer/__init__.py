"""Clustering + voting: per-point network outputs of a cloud -> ArticulationEstimate (parts, joints, confidences)."""

from gamma_jax.infer.cluster import InferConfig, authors_config, robust_config
from gamma_jax.infer.estimate import estimate_articulation, estimate_batch
from gamma_jax.infer.types import ArticulationEstimate, PartEstimate, empty_estimate

__all__ = ["ArticulationEstimate", "InferConfig", "PartEstimate", "empty_estimate", "estimate_articulation",
           "estimate_batch", "robust_config", "authors_config"]
