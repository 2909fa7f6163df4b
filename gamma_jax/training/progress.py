"""Progress callbacks for long work (`progress_fn(step, metrics)`, as brax's trainers take): the command line's
console reporter and the curves writer. The training loop only calls them; what is shown is decided here."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

CURVES = "curves.png"


def write_curves(run_dir: str | os.PathLike, title: str = "") -> Path | None:
    """Redraw `run_dir/curves.png` from every epoch line of `run_dir/metrics.jsonl` (so resumed runs draw whole)."""
    from gamma_jax.training.loop import METRICS
    from gamma_jax.training.plot import plot_curves

    run_dir = Path(run_dir)
    lines = (run_dir / METRICS).read_text().splitlines() if (run_dir / METRICS).exists() else []
    history = [json.loads(line) for line in lines if line.strip()]
    return plot_curves(history, run_dir / CURVES, title=title) if history else None


class ConsoleProgress:
    """The command line's `progress_fn`: a tqdm bar per epoch (loss, samples/s), one summary line per epoch, and
    `curves.png` redrawn in `run_dir` after each epoch. Other events ("data", "export", ...) print as JSON."""

    def __init__(self, run_dir: str | os.PathLike | None = None, title: str = "", stream=None):
        self.run_dir, self.title, self.stream = run_dir, title, stream or sys.stderr
        self._bar = None

    def __call__(self, step: int, metrics: Mapping[str, Any]) -> None:
        event = metrics.get("event")
        if event == "step":
            self._update_bar(metrics)
        elif event == "epoch":
            self.close()
            print(f"epoch {metrics['epoch']}: loss {metrics['train_loss']:.4f} acc {metrics['train_seg_accuracy']:.3f}"
                  f" | val loss {metrics['val_loss']:.4f} acc {metrics['val_seg_accuracy']:.3f} "
                  f"mIoU {metrics['val_mean_iou']:.3f} | {metrics['samples_per_s']:.1f} samples/s", file=self.stream,
                  flush=True)
            if self.run_dir is not None:
                write_curves(self.run_dir, self.title)
        else:
            self.close()
            print(json.dumps({"step": step, **metrics}, default=str), file=self.stream, flush=True)

    def _update_bar(self, metrics: Mapping[str, Any]) -> None:
        from tqdm import tqdm

        if self._bar is None or self._bar.desc != f"epoch {metrics['epoch']}/{metrics['epochs']}":
            self.close()
            self._bar = tqdm(total=metrics["steps_per_epoch"], initial=metrics["epoch_step"], unit="step",
                             desc=f"epoch {metrics['epoch']}/{metrics['epochs']}", file=self.stream,
                             dynamic_ncols=True)
        self._bar.update(metrics["epoch_step"] - self._bar.n)
        self._bar.set_postfix(loss=f"{metrics['loss']:.3f}", samples_per_s=f"{metrics['samples_per_s']:.1f}")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
