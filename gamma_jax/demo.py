"""`make demo`: the pipeline end to end on an embedded default — a procedural object is generated, written as a
PartNet-Mobility folder, read back, converted to MJCF and drawn; one labelled partial cloud of it is rendered, and the
shipped weights estimate its articulation (parts, joint types, axes, origins), scored against the ground truth."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax


def run_demo(category: str = "cabinet", seed: int = 0, out: str | Path = "out/demo", *, cache_dir=None,
             checkpoint=None) -> dict:
    """Run the demo into `out`; returns a JSON-able summary (object, converted parts, pictures, estimate, errors)."""
    from gamma_jax.data.config import cpu_config
    from gamma_jax.data.frames import up_in_camera
    from gamma_jax.data.generate import render_scene
    from gamma_jax.eval.metrics import evaluate_sample
    from gamma_jax.eval.modeling import samples_from_arrays
    from gamma_jax.eval.report import plot_prediction
    from gamma_jax.infer.predict import load_predictor, predict
    from gamma_jax.objects.mjcf import convert
    from gamma_jax.objects.partnet import load_partnet
    from gamma_jax.objects.plot import plot_model
    from gamma_jax.objects.procedural import generate_folders
    from gamma_jax.sim.scene import build_scene

    out = Path(out)
    (folder,) = generate_folders(category, 1, seed, out / "objects")
    obj = load_partnet(folder)
    result = convert(obj, out / "mjcf" / folder.name, cache_dir=cache_dir)
    summary = result.summary()
    movable = tuple(part["joint"] for part in summary["movable_parts"])
    summary["picture"] = str(plot_model(result.model, out / f"{folder.name}.png", open_fraction=0.6,
                                        movable_joints=movable,
                                        title=f"{obj.category} (seed {seed}): {len(movable)} movable parts"))

    try:
        predictor = load_predictor(checkpoint)
    except FileNotFoundError as err:  # no weights: the object half of the demo still stands
        summary["prediction"] = {"skipped": str(err)}
        return summary
    render = dataclasses.replace(cpu_config().render, num_points=predictor.net_config.num_points)
    scene = build_scene(result.xml_path)
    arrays = render_scene(scene, jax.random.key(seed), 1, 1, render)
    arrays.update(category=obj.category, object=obj.name, diagonal=2 * scene.radius)
    sample = next(samples_from_arrays(arrays))
    estimate = predict(sample["points"], predictor, up=up_in_camera(sample["camera_rotation"]))
    scored = evaluate_sample(estimate, sample)
    picture = plot_prediction(sample, estimate, out / f"{folder.name}_prediction.png",
                              title=f"{obj.category}: predicted (solid) vs true (dashed) axes")
    (out / f"{folder.name}_prediction.json").write_text(estimate.to_json())
    summary["prediction"] = {
        "checkpoint": predictor.source, "picture": str(picture), "parts_found": len(estimate.parts),
        "parts_visible": int(scored.num_true), "message": estimate.message,
        "axis_err_deg": [round(float(e), 2) for e in scored.pair_axis_err_deg],
        "origin_err_cm": [round(100 * float(e), 2) for e in scored.origin_err_m],
        "types": [int(p.joint_type) for p in estimate.parts],
    }
    return summary
