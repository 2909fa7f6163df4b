"""Training of the articulation network: configs, train state and jitted steps, orbax checkpoints, the loop, the
end-to-end run (data, warm start, fit, export) and progress callbacks."""

from gamma_jax.training.checkpoint import load_checkpoint, read_record, save_inference_checkpoint
from gamma_jax.training.config import ConfigMismatchError, DataSource, TrainConfig, default_recipe, get_config
from gamma_jax.training.loop import FitResult, evaluate, fit
from gamma_jax.training.progress import ConsoleProgress, write_curves
from gamma_jax.training.run import RunConfigs, load_data, resolve, train
from gamma_jax.training.step import (Parallel, TrainState, create_state, learning_rate_schedule, make_eval_step,
                                     make_optimizer, make_train_step)

__all__ = [
    "load_checkpoint", "read_record", "save_inference_checkpoint", "ConfigMismatchError", "DataSource",
    "TrainConfig", "default_recipe", "get_config", "FitResult", "evaluate", "fit", "ConsoleProgress",
    "write_curves", "RunConfigs", "load_data", "resolve", "train", "Parallel", "TrainState", "create_state",
    "learning_rate_schedule", "make_eval_step", "make_optimizer", "make_train_step",
]
