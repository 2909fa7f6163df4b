"""Records name checkpoints without the machine's checkout path."""

from gamma_jax.assets import CHECKPOINTS
from gamma_jax.infer.predict import record_path


def test_shipped_and_outside_checkpoints(tmp_path, monkeypatch):
    assert record_path(CHECKPOINTS / "gamma_gpu") == "gamma_jax/assets/checkpoints/gamma_gpu"
    (tmp_path / "work").mkdir()
    outside = tmp_path / "run" / "inference"
    monkeypatch.chdir(tmp_path)
    assert record_path(outside) == "run/inference"  # below the working directory: relative to it
    monkeypatch.chdir(tmp_path / "work")
    assert record_path(outside) == str(outside)  # elsewhere: as given
