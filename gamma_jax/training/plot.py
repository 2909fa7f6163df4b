"""Training curves as a PNG (matplotlib Agg): losses, segmentation accuracy / IoU, learning rate per epoch."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_curves(history: list[dict], path: str | os.PathLike, title: str = "") -> Path:
    """Three panels over epochs: train / validation loss (total and segmentation part), accuracy and mean IoU,
    learning rate."""
    path = Path(path)
    epochs = [h["epoch"] for h in history]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    axes[0].plot(epochs, [h["train_loss"] for h in history], "o-", color="C0", label="train (optimised)")
    axes[0].plot(epochs, [h["val_loss"] for h in history], "s-", color="C1", label="validation (full)")
    axes[0].plot(epochs, [h["train_seg_loss"] for h in history], "o--", color="C0", alpha=0.6, label="train seg")
    axes[0].plot(epochs, [h["val_seg_loss"] for h in history], "s--", color="C1", alpha=0.6, label="validation seg")
    seg_only = [h["epoch"] for h in history if h.get("seg_only")]
    if seg_only:
        axes[0].axvspan(min(seg_only) - 0.5, max(seg_only) + 0.5, color="0.9", label="segmentation only")
    axes[0].set_title("loss (vector terms L1 - cos can go below 0)")
    axes[1].plot(epochs, [h["train_seg_accuracy"] for h in history], "o-", label="train accuracy")
    axes[1].plot(epochs, [h["val_seg_accuracy"] for h in history], "s-", label="validation accuracy")
    axes[1].plot(epochs, [h["val_mean_iou"] for h in history], "^-", label="validation mean IoU")
    axes[1].set_ylim(0, 1)
    axes[1].set_title("segmentation")
    axes[2].plot(epochs, [h["lr"] for h in history], "o-")
    axes[2].set_title("learning rate (end of epoch)")
    for ax in axes:
        ax.set_xlabel("epoch")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
