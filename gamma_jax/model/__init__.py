"""Articulation network: PointNet++ MSG (FPS, ball query, SA-MSG, FP) with GAMMA's per-point heads, and losses."""

from gamma_jax.model.config import (FPS_MODES, RUNTIME_FIELDS, NetConfig, SALevel, architecture_dict, cpu_config,
                                    default_config, get_config, gpu_config)
from gamma_jax.model.losses import ArticulationTargets, articulation_loss
from gamma_jax.model.network import (ArticulationNet, NetOutput, apply_model, check_cloud, count_parameters, forward,
                                     init_model)

__all__ = [
    "FPS_MODES", "RUNTIME_FIELDS", "architecture_dict", "NetConfig", "SALevel", "cpu_config", "default_config",
    "get_config", "gpu_config", "ArticulationTargets", "articulation_loss", "ArticulationNet", "NetOutput", "apply_model",
    "check_cloud", "count_parameters", "forward", "init_model",
]
