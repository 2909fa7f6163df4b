"""The modeling benchmark end to end: objects -> rendered labelled views -> network + clustering -> JSON, markdown,
PNGs. Object folders (procedural or PartNet-Mobility) or whole dataset splits; sensor realism on or off.

This file renders and writes; the scoring itself (predictions of labelled views in memory -> metrics) is
`gamma_jax.eval.modeling.evaluate_modeling`. The CLI's `eval modeling` and `eval table1` are thin shells over
`run_on_folders` and `run_table_one`.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

import jax
import numpy as np

from gamma_jax.data.augment import SensorConfig, apply_sensor
from gamma_jax.data.sample import ARRAY_KEYS, Sample
from gamma_jax.eval.modeling import evaluate_modeling, samples_from_arrays
from gamma_jax.eval.report import plot_prediction, results_markdown, table_one_markdown, write_results_json
from gamma_jax.infer.cluster import InferConfig
from gamma_jax.sim.render import RenderConfig


def folder_samples(object_dirs: Sequence[str | Path], states: int, views: int, seed: int, render: RenderConfig,
                   *, cache_dir=None, scale: float | None = None) -> list[dict]:
    """Labelled views of each object folder (`states` x `views`), with category, object and diagonal per view."""
    from gamma_jax.data.generate import render_object
    from gamma_jax.objects.partnet import load_partnet

    samples = []
    with tempfile.TemporaryDirectory() as work:
        for index, folder in enumerate(object_dirs):
            obj = load_partnet(folder, scale=scale)
            key = jax.random.fold_in(jax.random.key(seed), index)
            arrays, scene = render_object(obj, Path(work) / f"{index:04d}", key, states, views, render,
                                          cache_dir=cache_dir)
            arrays.update(category=obj.category, object=str(folder), diagonal=2 * scene.radius)
            samples += list(samples_from_arrays(arrays))
    return samples


def with_sensor(samples: list[dict], sensor: SensorConfig, seed: int) -> list[dict]:
    """The same views through a simulated depth sensor (noise along the rays, dropout), labels kept consistent."""
    if sensor == SensorConfig.off():
        return samples
    out = []
    for index, sample in enumerate(samples):
        cloud = Sample.from_arrays({key: np.asarray(sample[key])[None] for key in ARRAY_KEYS})
        noisy = jax.device_get(apply_sensor(cloud, jax.random.fold_in(jax.random.key(seed), index), sensor))
        out.append({**sample, **{key: value[0] for key, value in noisy.as_arrays().items()}})
    return out


def evaluate_and_report(samples: list[dict], predict_fn: Callable, out_json: str | Path, *, config: Mapping,
                        seed: int, infer_config: InferConfig = InferConfig(), pictures_per_category: int = 2,
                        title: str = "Articulation modeling", batch_size: int = 16, workers: int = 0) -> dict:
    """Score the samples, write `out_json`, a markdown table beside it and a few prediction PNGs per category."""
    out_json = Path(out_json)
    out_json.parent.mkdir(parents=True, exist_ok=True)
    picture_dir = out_json.with_suffix("")
    drawn: dict[str, int] = {}

    def draw(sample, estimate, result):
        category = str(sample["category"])
        if drawn.get(category, 0) < pictures_per_category:
            drawn[category] = drawn.get(category, 0) + 1
            picture_dir.mkdir(parents=True, exist_ok=True)
            name = f"{category}_{drawn[category] - 1}.png"
            plot_prediction(sample, estimate, picture_dir / name, title=f"{category}: {Path(str(sample['object'])).name}")

    workers = workers or min(16, os.cpu_count() or 1)
    results = evaluate_modeling(samples, predict_fn, infer_config=infer_config, batch_size=batch_size,
                                on_estimate=draw, workers=workers)
    full_config = {**config, "infer": dataclasses.asdict(infer_config)}
    write_results_json(results, out_json, config=full_config, seed=seed)
    out_json.with_suffix(".md").write_text(results_markdown(results, title=title) + "\n")
    return results


def run_on_folders(object_dirs: Sequence[str | Path], predictor, out_json: str | Path, *, states: int, views: int,
                   seed: int, render: RenderConfig, sensor: SensorConfig = SensorConfig.off(),
                   infer_config: InferConfig = InferConfig(), cache_dir=None, command: str | None = None) -> dict:
    """`gamma-jax eval modeling`: the benchmark on any object folders, grouped by their categories. Clouds are
    resampled to the point count the network was trained on (PointNet++ radii assume that density). `command`, when
    given, is recorded in the config (the line that reruns it)."""
    render = dataclasses.replace(render, num_points=predictor.net_config.num_points)
    samples = with_sensor(folder_samples(object_dirs, states, views, seed, render, cache_dir=cache_dir), sensor, seed)
    config = {"objects": [str(d) for d in object_dirs], "states": states, "views": views,
              "render": dataclasses.asdict(render), "sensor": dataclasses.asdict(sensor),
              "checkpoint": predictor.source,
              "permutations": getattr(predictor, "permutations", 1)}
    if command:
        config["command"] = command
    return evaluate_and_report(samples, predictor, out_json, config=config, seed=seed, infer_config=infer_config)


def run_table_one(data_config, predictor, out_dir: str | Path, *, limit: int | None = None,
                  sensors: Iterable[tuple[str, SensorConfig]] = (("clean", SensorConfig.off()),),
                  infer_config: InferConfig = InferConfig(), seed: int = 0, command: str | None = None) -> dict:
    """Table I: both test splits of `data_config` (the first `limit` objects of each), each under every sensor
    setting; writes one JSON + markdown per (split, sensor) and `table1.md` with the paper's numbers beside ours.
    Clouds are resampled to the point count the network was trained on."""
    from gamma_jax.data.online import render_pool

    render = dataclasses.replace(data_config.render, num_points=predictor.net_config.num_points)
    data_config = dataclasses.replace(data_config, render=render)

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tables, everything = [], {}
    for split in ("unseen-instances", "unseen-categories"):
        clean = list(samples_from_arrays(render_pool(data_config, split, limit=limit)))
        for label, sensor in sensors:
            samples = with_sensor(clean, sensor, seed)
            config = {"data": dataclasses.asdict(data_config), "split": split, "limit": limit,
                      "sensor": dataclasses.asdict(sensor), "checkpoint": predictor.source,
                      "permutations": getattr(predictor, "permutations", 1)}
            results = evaluate_and_report(samples, predictor, out_dir / f"{split}_{label}.json", config=config,
                                          seed=seed, infer_config=infer_config,
                                          title=f"Articulation modeling, {split}, sensor {label}")
            everything[f"{split}/{label}"] = results
            tables.append(f"## {split}, sensor {label}\n\n" + table_one_markdown(results, split))
    from gamma_jax.provenance import device_description, git_commit

    made = (f"Made by `{command}` " if command else "Made ") + (
        f"with checkpoint `{predictor.source}`"
        + (f" (ensemble of {predictor.permutations} orderings)" if getattr(predictor, "permutations", 1) > 1 else "")
        + f", commit {git_commit()}, on {device_description()}; "
        f"{data_config.states} states x {data_config.views} views an object, "
        f"{'all' if limit is None else f'the first {limit}'} objects of each split. Network input frame: "
        + ("gravity-levelled (the camera's up is known, gamma_jax/data/frames.py; the authors feed the raw camera "
           "frame)." if predictor.net_config.input_frame == "level" else "camera (as the authors)."))
    (out_dir / "table1.md").write_text("# Table I: articulation modeling\n\n" + made + "\n\n" + "\n\n".join(tables)
                                       + "\n")
    (out_dir / "summary.json").write_text(json.dumps({k: v["average"] for k, v in everything.items()}, indent=1,
                                                     default=float))
    return everything
