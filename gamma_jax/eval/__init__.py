"""Evaluation: modeling metrics (AP75, joint errors), scoring a predictor on labelled views (`modeling.py`), the
modeling benchmark end to end (`modeling_benchmark.py`), reports, and the manipulation benchmark."""

from gamma_jax.eval.metrics import (SampleResult, TrueParts, aggregate, average_precision, evaluate_sample,
                                    iou_matrix, true_parts)
from gamma_jax.eval.modeling import (evaluate_modeling, iter_shard_samples, oracle_predict_fn, predict_articulations,
                                     samples_from_arrays)

__all__ = ["SampleResult", "TrueParts", "aggregate", "average_precision", "evaluate_modeling", "evaluate_sample",
           "iou_matrix", "iter_shard_samples", "oracle_predict_fn", "predict_articulations", "samples_from_arrays", "true_parts"]
