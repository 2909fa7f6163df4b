"""Files shipped inside the package (so a wheel install has them): the pretrained checkpoints.

`checkpoint("gamma_gpu")` is the folder of one shipped inference export; `SHIPPED_CHECKPOINTS` lists them in the
order `gamma_jax.infer.predict.default_checkpoint` prefers them. Each folder's README.md and record.json say how it
was made (`gamma-jax train --config ...`).
"""

from __future__ import annotations

from pathlib import Path

ASSETS = Path(__file__).resolve().parent
CHECKPOINTS = ASSETS / "checkpoints"
SHIPPED = ("gamma_gpu", "gamma_cpu", "gamma_cpu_level")  # the default first
SHIPPED_CHECKPOINTS = tuple(CHECKPOINTS / name for name in SHIPPED[:2])  # what `predict` falls back on, in order


def checkpoint(name: str) -> Path:
    """The folder of the shipped checkpoint `name` (one of SHIPPED)."""
    if name not in SHIPPED:
        raise ValueError(f"unknown shipped checkpoint {name!r}; expected one of {SHIPPED}")
    path = CHECKPOINTS / name
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: the shipped checkpoint is missing from this install")
    return path
