"""`gamma-jax predict`: articulation estimates of the clouds in a file, with the shipped or any trained weights."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gamma_jax.cli.common import add_overrides, add_preset, preset, print_json


def read_clouds(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(clouds (B, N, 3), world-from-camera rotations (B, 3, 3) or None) from a render / shard .npz or a .npy."""
    try:
        loaded = np.load(path, allow_pickle=False)
        rotations = None
        if isinstance(loaded, np.ndarray):  # a plain .npy of points
            points = loaded
        else:
            with loaded:
                points = np.asarray(loaded["points"])
                if "camera_rotation" in loaded.files:
                    rotations = np.asarray(loaded["camera_rotation"], np.float64).reshape(-1, 3, 3)
    except (OSError, ValueError, KeyError, EOFError) as err:
        raise ValueError(f"{path}: not a cloud file with a 'points' array ({err})") from None
    if points.ndim not in (2, 3) or points.shape[-1] != 3:
        raise ValueError(f"{path}: points of shape {points.shape}; expected (N, 3) or (B, N, 3)")
    clouds = points[None] if points.ndim == 2 else points
    return clouds, rotations if rotations is not None and len(rotations) == len(clouds) else None


def run(args: argparse.Namespace) -> int:
    """Articulation estimates of the clouds in a render/shard file (or a plain .npz / .npy of points)."""
    from gamma_jax.data.frames import up_in_camera
    from gamma_jax.infer.predict import load_predictor, predict

    infer_config = preset(args, "infer", args.infer)
    path = Path(args.cloud)
    clouds, rotations = read_clouds(path)
    if args.sample is not None and not 0 <= args.sample < len(clouds):
        raise ValueError(f"{path}: --sample {args.sample} out of range (the file holds {len(clouds)} clouds)")
    samples = range(len(clouds)) if args.sample is None else [args.sample]
    if args.up is not None:
        ups = np.broadcast_to(np.asarray(args.up, np.float64), (len(clouds), 3))
    elif rotations is not None:
        ups = up_in_camera(rotations)
    else:
        ups = [None] * len(clouds)
    predictor = load_predictor(args.checkpoint)
    estimates = [predict(clouds[i], predictor, infer_config, up=ups[i]).to_dict() for i in samples]
    out = {"cloud": str(path), "checkpoint": predictor.source, "samples": list(samples), "estimates": estimates}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print_json({"out": args.out, "parts": [len(e["parts"]) for e in estimates]}, indent=None)
    return 0


def register(sub) -> None:
    pred = sub.add_parser("predict", help="articulation estimates of clouds (render/shard .npz) -> PRED.json")
    pred.add_argument("cloud")
    pred.add_argument("--checkpoint", default=None,
                      help="default: the shipped weights (gamma_jax/assets/checkpoints/gamma_gpu)")
    pred.add_argument("--sample", type=int, default=None, help="only this cloud of the file")
    add_preset(pred, "infer", "default", flag="--infer", what="clustering and voting")
    add_overrides(pred, ("infer",))
    pred.add_argument("--up", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                      help="world up in the camera frame (default: from the file's camera_rotation); "
                           "level-frame networks need it")
    pred.add_argument("--out", required=True)
    pred.set_defaults(func=run)
