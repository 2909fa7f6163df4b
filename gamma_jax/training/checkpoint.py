"""Orbax checkpoints: training checkpoints with resume, and small inference exports (variables + config + record).

A training run's `checkpoints/` folder holds one orbax step directory per saved step with two items: `state` (the
whole TrainState) and `config` (the TrainConfig and NetConfig as JSON). Before restoring anything the saved configs
are compared field by field with the current ones, so a mismatch is a ConfigMismatchError naming the fields, never
an XLA shape error. An inference export is a folder with `variables/` (params + batch_stats), `net_config.json` and
`record.json`: what `load_checkpoint` needs, small enough to commit.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import jax
import orbax.checkpoint as ocp

from gamma_jax.configs import check_same, from_dict, to_dict
from gamma_jax.model.config import RUNTIME_FIELDS, NetConfig
from gamma_jax.model.network import ArticulationNet
from gamma_jax.training.config import TrainConfig

STATE, CONFIG = "state", "config"
VARIABLES, NET_CONFIG, RECORD = "variables", "net_config.json", "record.json"


def run_configs(config: TrainConfig, net_config: NetConfig) -> dict:
    """The JSON saved with every checkpoint (and as `config.json` beside them)."""
    return {"train": to_dict(config), "net": to_dict(net_config)}


def checkpoint_manager(directory: str | os.PathLike, keep: int) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True)
    return ocp.CheckpointManager(Path(directory).absolute(), options=options, item_names=(STATE, CONFIG))


def save_checkpoint(manager: ocp.CheckpointManager, state, configs: dict) -> None:
    """Save `state` under its step (asynchronously; `manager.wait_until_finished()` before reading it)."""
    manager.save(int(state.step), args=ocp.args.Composite(
        **{STATE: ocp.args.StandardSave(state), CONFIG: ocp.args.JsonSave(configs)}), force=True)


def saved_configs(manager: ocp.CheckpointManager, step: int) -> dict:
    return manager.restore(step, args=ocp.args.Composite(**{CONFIG: ocp.args.JsonRestore()}))[CONFIG]


def restore_latest(manager: ocp.CheckpointManager, abstract, configs: dict):
    """The latest saved state (placed like `abstract`), after checking its configs equal `configs`; None if none."""
    step = manager.latest_step()
    if step is None:
        return None
    saved = saved_configs(manager, step)
    where = str(Path(manager.directory) / str(step))
    check_same("net", _architecture(saved["net"]), _architecture(configs["net"]), where)
    check_same("train", saved["train"], configs["train"], where)
    restored = manager.restore(step, args=ocp.args.Composite(**{STATE: ocp.args.StandardRestore(abstract)}))
    return restored[STATE]


def abstract_variables(net_config: NetConfig) -> dict:
    """Shapes and dtypes of {params, batch_stats} for `net_config`, on the default device."""
    model = ArticulationNet(net_config)
    shapes = jax.eval_shape(lambda k: model.init({"params": k}, jax.numpy.zeros((2, net_config.num_points, 3)),
                                                 train=False), jax.random.key(0))
    device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=device),
                        {"params": shapes["params"], "batch_stats": shapes.get("batch_stats", {})})


def save_inference_checkpoint(folder: str | os.PathLike, net_config: NetConfig, variables: dict,
                              record: dict) -> Path:
    """Write `variables` ({params, batch_stats}), the NetConfig and a record JSON into `folder` (replaced)."""
    folder = Path(folder).absolute()
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    variables = {"params": variables["params"], "batch_stats": variables.get("batch_stats", {})}
    with ocp.StandardCheckpointer() as checkpointer:
        checkpointer.save(folder / VARIABLES, jax.device_get(variables))
        checkpointer.wait_until_finished()
    (folder / NET_CONFIG).write_text(json.dumps(to_dict(net_config), indent=1))
    (folder / RECORD).write_text(json.dumps(record, indent=1))
    return folder


def load_checkpoint(path: str | os.PathLike, expected: NetConfig | None = None) -> tuple[NetConfig, dict]:
    """`(net_config, {params, batch_stats})` from an inference export, a training run folder or its
    `checkpoints/` folder (latest step). With `expected`, a different saved NetConfig is a ConfigMismatchError."""
    path = Path(path).absolute()
    if (path / NET_CONFIG).is_file() and (path / VARIABLES).is_dir():
        saved = json.loads((path / NET_CONFIG).read_text())
        net_config = _checked(saved, expected, path)
        with ocp.StandardCheckpointer() as checkpointer:
            return net_config, checkpointer.restore(path / VARIABLES, abstract_variables(net_config))
    directory = path / "checkpoints" if (path / "checkpoints").is_dir() else path
    if not directory.is_dir():
        raise FileNotFoundError(f"{path}: no checkpoint here (expected {NET_CONFIG} + {VARIABLES}/ or checkpoints/)")
    manager = checkpoint_manager(directory, keep=1_000_000)
    step = manager.latest_step()
    if step is None:
        raise FileNotFoundError(f"{directory}: no saved steps")
    saved = saved_configs(manager, step)
    net_config = _checked(saved["net"], expected, directory / str(step))
    train_config = from_dict(TrainConfig, saved["train"])
    from gamma_jax.training.step import Parallel, abstract_state, make_optimizer

    # The optimiser state's structure does not depend on the schedule's length: one step per epoch will do.
    abstract = abstract_state(ArticulationNet(net_config), make_optimizer(train_config, 1), net_config.num_points,
                              Parallel.over(jax.devices()[:1]))
    state = manager.restore(step, args=ocp.args.Composite(**{STATE: ocp.args.StandardRestore(abstract)}))[STATE]
    manager.close()
    return net_config, {"params": state.params, "batch_stats": state.batch_stats}


def _architecture(net: dict) -> dict:
    """A saved NetConfig dict without the fields that only choose how sampling is computed (fps mode, ...)."""
    net = {"input_frame": "camera", **net}  # configs saved before the field existed were camera-frame networks
    return {k: v for k, v in net.items() if k not in RUNTIME_FIELDS}


def _checked(saved: dict, expected: NetConfig | None, where: Path) -> NetConfig:
    """The saved NetConfig; with `expected`, its architecture must match, and its runtime fields are used."""
    if expected is None:
        return from_dict(NetConfig, saved)
    wanted = to_dict(expected)
    check_same("net", _architecture(saved), _architecture(wanted), str(where))
    return from_dict(NetConfig, {**saved, **{k: wanted[k] for k in RUNTIME_FIELDS if k in wanted}})


def read_record(folder: str | os.PathLike) -> dict[str, Any]:
    return json.loads((Path(folder) / RECORD).read_text())
