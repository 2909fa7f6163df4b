"""Clustering + voting: per-point network outputs of a cloud -> ArticulationEstimate (parts, joints, confidences),
on the host (scikit-learn) or on the accelerator (`InferConfig.clusterer="jax"`, `gamma_jax.infer.device`)."""

from gamma_jax.infer.cluster import InferConfig, authors_config, gpu_config, robust_config
from gamma_jax.infer.estimate import estimate_articulation, estimate_batch
from gamma_jax.infer.types import ArticulationEstimate, PartEstimate, empty_estimate

__all__ = ["ArticulationEstimate", "InferConfig", "PartEstimate", "empty_estimate", "estimate_articulation",
           "estimate_batch", "gpu_config", "robust_config", "authors_config"]
