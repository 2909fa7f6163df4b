"""GAMMA's part-aware grasp affordance: `s = MLP([f_gg, f_ap, f_gp])` in [0, 1], its loss, training and checkpoint.

The backbone is frozen: `f_gg` and the part feature come from the shipped articulation network, unchanged. Why:
the grasp labels (thousands of simulated trials) are far fewer than the clouds the modeling network learnt from,
fine-tuning on them would trade segmentation quality for grasp scores, and a frozen backbone lets the features be
computed once per cloud and the scorer trained in seconds. The three branches:
- f_gg (1024 for the shipped network) -> Dense(global_width) -> ReLU;
- f_ap (geometry + part feature, see `features.articulation_feature`) -> Dense(part_width) -> ReLU;
- f_gp = MLP(pose_widths) over `features.pose_feature`;
and, with `local_width` > 0, ours: f_lg (`grasp.local`, the cloud around the pads) -> Dense(local_width) -> ReLU;
then MLP(head_widths) -> one logit. Trained with binary cross-entropy (optax, AdamW), the positive class weighted by
the label balance so that rare successes are not drowned.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from gamma_jax.grasp.features import ScorerInputs, articulation_feature, check_inputs, pose_feature


@dataclasses.dataclass(frozen=True)
class ScorerConfig:
    """Widths of the three branches and the head; training schedule."""

    global_width: int = 128
    part_width: int = 128
    local_width: int = 0  # f_lg branch (`grasp.local`); 0: the paper's three features only (checkpoints before it)
    pose_widths: tuple[int, ...] = (64, 64)
    head_widths: tuple[int, ...] = (256, 128)
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    epochs: int = 60
    batch_size: int = 256
    seed: int = 0

    def __post_init__(self):
        for name in ("global_width", "part_width", "epochs", "batch_size"):
            if getattr(self, name) <= 0:
                raise ValueError(f"ScorerConfig.{name} must be positive, got {getattr(self, name)}")
        if self.local_width < 0:
            raise ValueError(f"ScorerConfig.local_width must be >= 0, got {self.local_width}")
        if self.learning_rate <= 0:
            raise ValueError(f"ScorerConfig.learning_rate must be positive, got {self.learning_rate}")

    @classmethod
    def cpu(cls) -> "ScorerConfig":
        return cls(epochs=40, batch_size=128, local_width=64)

    @classmethod
    def gpu(cls) -> "ScorerConfig":
        # 25 epochs: at 80 the scores saturate (46 % of validation scores > 0.999, ~11 proposals of a part tied at
        # the top, so top-1 is arbitrary among them); 25 keeps them apart: validation top-1 86.0 vs 84.9 %, ROC AUC
        # 0.749 vs 0.740 (48 + 16 objects); on 144 objects 25 vs 50 epochs: 0.800 vs 0.777, and weight decay up to
        # 1.0 changes nothing (experiments/results/scorer_data_curve/, scorer_regularisation/)
        return cls(epochs=25, batch_size=512, local_width=64)


class AffordanceScorer(nn.Module):
    """[f_gg, f_ap, f_gp(, f_lg)] -> logit of the grasp's success (apply `jax.nn.sigmoid` for the score s)."""

    config: ScorerConfig

    @nn.compact
    def __call__(self, inputs: ScorerInputs) -> jax.Array:
        cfg = self.config
        f_gg = nn.relu(nn.Dense(cfg.global_width, name="global")(inputs.global_feature))
        f_ap = nn.relu(nn.Dense(cfg.part_width, name="articulation")(articulation_feature(inputs)))
        f_gp = pose_feature(inputs)
        for i, width in enumerate(cfg.pose_widths):
            f_gp = nn.relu(nn.Dense(width, name=f"pose_{i}")(f_gp))
        branches = [f_gg, f_ap, f_gp]
        if cfg.local_width:
            branches.append(nn.relu(nn.Dense(cfg.local_width, name="local")(inputs.local)))
        x = jnp.concatenate(branches, axis=-1)
        for i, width in enumerate(cfg.head_widths):
            x = nn.relu(nn.Dense(width, name=f"head_{i}")(x))
        return nn.Dense(1, name="logit")(x)[..., 0]


def init_scorer(config: ScorerConfig, example: ScorerInputs, key: jax.Array) -> dict:
    """Fresh parameters for inputs shaped like `example`."""
    return AffordanceScorer(config).init(key, example)["params"]


def score(config: ScorerConfig, params: dict, inputs: ScorerInputs) -> jax.Array:
    """(B,) scores s in [0, 1]; jit-able (`score_jit`)."""
    return jax.nn.sigmoid(AffordanceScorer(config).apply({"params": params}, inputs))


# `score` compiled per config and input shape: eagerly a call of 128 proposals cost ~30 ms on the 2-core CPU, jitted
# ~3 ms, the scores equal within 2e-7 (a one-off timing on 9 validation grasp trials, session 18)
score_jit = jax.jit(score, static_argnums=0)


def weighted_bce(logits: jax.Array, labels: jax.Array, positive_weight: jax.Array) -> jax.Array:
    """Mean binary cross-entropy with the positive class weighted by `positive_weight`."""
    losses = optax.sigmoid_binary_cross_entropy(logits, labels)
    weights = jnp.where(labels > 0.5, positive_weight, 1.0)
    return jnp.sum(weights * losses) / jnp.sum(weights)


def _take(inputs: ScorerInputs, index) -> ScorerInputs:
    return jax.tree.map(lambda a: a[index], inputs)


def train_scorer(config: ScorerConfig, inputs: ScorerInputs, labels: np.ndarray, *,
                 val_inputs: ScorerInputs | None = None, val_labels: np.ndarray | None = None,
                 progress_fn: Callable[[int, dict], None] | None = None) -> tuple[dict, list[dict]]:
    """Fit the scorer on (inputs, 0/1 labels); returns (params, per-epoch metrics). `progress_fn(epoch, metrics)`
    is called after every epoch (loss, and validation loss / accuracy / ROC AUC when validation data is given)."""
    check_inputs(inputs)
    labels = np.asarray(labels, np.float32)
    if labels.shape != np.shape(inputs.joint_type):
        raise ValueError(f"labels must have shape {np.shape(inputs.joint_type)}, got {labels.shape}")
    if not np.isin(labels, (0.0, 1.0)).all():
        raise ValueError("labels must be 0 or 1")
    count = len(labels)
    positives = max(float(labels.sum()), 1.0)
    positive_weight = jnp.float32(max(count - positives, 1.0) / positives)
    steps_per_epoch = max(count // config.batch_size, 1)
    schedule = optax.cosine_decay_schedule(config.learning_rate, config.epochs * steps_per_epoch, alpha=0.01)
    optimizer = optax.adamw(schedule, weight_decay=config.weight_decay)
    key = jax.random.key(config.seed)
    key, init_key = jax.random.split(key)
    params = init_scorer(config, _take(inputs, slice(0, 2)), init_key)
    opt_state = optimizer.init(params)
    model = AffordanceScorer(config)

    @jax.jit
    def step(params, opt_state, all_inputs: ScorerInputs, all_labels, index):
        batch, batch_labels = _take(all_inputs, index), all_labels[index]  # gathered inside: one dispatch a step

        def loss_fn(p):
            return weighted_bce(model.apply({"params": p}, batch), batch_labels, positive_weight)
        loss, grads = jax.value_and_grad(loss_fn)(params)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    device_inputs = jax.tree.map(jnp.asarray, inputs)
    device_labels = jnp.asarray(labels)
    history = []
    batch = min(config.batch_size, count)
    for epoch in range(config.epochs):
        key, perm_key = jax.random.split(key)
        order = jax.random.permutation(perm_key, count)
        losses = []
        for s in range(steps_per_epoch):
            index = order[s * batch:(s + 1) * batch]
            params, opt_state, loss = step(params, opt_state, device_inputs, device_labels, index)
            losses.append(loss)
        metrics = {"epoch": epoch + 1, "loss": float(jnp.mean(jnp.stack(losses)))}
        if val_inputs is not None and val_labels is not None:
            metrics.update(evaluate_scores(np.asarray(score_jit(config, params, val_inputs)), val_labels,
                                           prefix="val_"))
        history.append(metrics)
        if progress_fn is not None:
            progress_fn(epoch + 1, metrics)
    return params, history


def evaluate_scores(scores: np.ndarray, labels: np.ndarray, *, prefix: str = "") -> dict:
    """Accuracy at 0.5 and ROC AUC (None when only one class is present) of scores against 0/1 labels."""
    from sklearn.metrics import roc_auc_score

    scores, labels = np.asarray(scores, np.float64), np.asarray(labels, np.float64)
    auc = float(roc_auc_score(labels, scores)) if len(np.unique(labels)) == 2 else None
    return {f"{prefix}accuracy": float(np.mean((scores > 0.5) == (labels > 0.5))), f"{prefix}roc_auc": auc,
            f"{prefix}positives": float(np.mean(labels))}


# ------------------------------------------------------------------------------------------------ checkpoints

SCORER_CONFIG, SCORER_PARAMS, SCORER_RECORD = "scorer_config.json", "params", "record.json"


def save_scorer(folder: str | Path, config: ScorerConfig, params: dict, record: dict) -> Path:
    """Write params (orbax), the config and a training record into `folder` (replaced)."""
    import shutil

    import orbax.checkpoint as ocp

    folder = Path(folder).absolute()
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    with ocp.StandardCheckpointer() as checkpointer:
        checkpointer.save(folder / SCORER_PARAMS, jax.device_get(params))
        checkpointer.wait_until_finished()
    (folder / SCORER_CONFIG).write_text(json.dumps(dataclasses.asdict(config), indent=1))
    (folder / SCORER_RECORD).write_text(json.dumps(record, indent=1))
    return folder


def load_scorer(folder: str | Path, example: ScorerInputs) -> tuple[ScorerConfig, dict]:
    """(config, params) from `save_scorer`'s folder; `example` gives the input shapes to restore against."""
    import orbax.checkpoint as ocp

    folder = Path(folder).absolute()
    if not (folder / SCORER_CONFIG).is_file():
        raise FileNotFoundError(f"{folder}: no scorer checkpoint ({SCORER_CONFIG} missing)")
    saved = json.loads((folder / SCORER_CONFIG).read_text())
    fields = {f.name for f in dataclasses.fields(ScorerConfig)}
    unknown = set(saved) - fields
    if unknown:
        raise ValueError(f"{folder / SCORER_CONFIG}: unknown fields {sorted(unknown)}")
    config = ScorerConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in saved.items()})
    abstract = jax.eval_shape(lambda k: init_scorer(config, _take(example, slice(0, 1)), k), jax.random.key(0))
    with ocp.StandardCheckpointer() as checkpointer:
        params = checkpointer.restore(folder / SCORER_PARAMS, abstract)
    return config, params


def stack_inputs(parts: Sequence[ScorerInputs]) -> ScorerInputs:
    """Concatenate batches of ScorerInputs along the batch axis."""
    return jax.tree.map(lambda *a: np.concatenate([np.asarray(x) for x in a]), *parts)
