"""Training of the articulation network: configs, train state and jitted steps, orbax checkpoints, the loop."""

from gamma_jax.training.checkpoint import load_checkpoint, read_record, save_inference_checkpoint
from gamma_jax.training.config import ConfigMismatchError, DataSource, TrainConfig, cpu_config, get_config, gpu_config
from gamma_jax.training.loop import FitResult, evaluate, fit
from gamma_jax.training.step import (Parallel, TrainState, create_state, learning_rate_schedule, make_eval_step,
                                     make_optimizer, make_train_step)

__all__ = [
    "load_checkpoint", "read_record", "save_inference_checkpoint", "ConfigMismatchError", "DataSource",
    "TrainConfig", "cpu_config", "get_config", "gpu_config", "FitResult", "evaluate", "fit", "Parallel",
    "TrainState", "create_state", "learning_rate_schedule", "make_eval_step", "make_optimizer", "make_train_step",
]
