"""experiments/slim_wheels.py: the device wheels lose mujoco's studio and mjx's test models, and nothing else."""

from __future__ import annotations

import zipfile

import pytest

from tests.helpers import load_experiment


@pytest.fixture(scope="module")
def slim_wheels():
    return load_experiment("slim_wheels")


def test_dropped_members_leave_the_archive_and_its_record(slim_wheels, tmp_path):
    wheel = tmp_path / "mujoco-0.0-py3-none-any.whl"
    kept = {"mujoco/__init__.py": "import os\n", "mujoco/rollout.py": "x = 1\n"}
    dropped = {"mujoco/experimental/studio/big.so": "0" * 50_000, "mujoco/mjx/test_data/model.xml": "<mujoco/>"}
    record = "".join(f"{name},sha256=abc,1\n" for name in [*kept, *dropped]) + "mujoco-0.0.dist-info/RECORD,,\n"
    with zipfile.ZipFile(wheel, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, text in {**kept, **dropped}.items():
            archive.writestr(name, text)
        archive.writestr("mujoco-0.0.dist-info/RECORD", record)
    before, after = slim_wheels.slim(wheel)
    assert after < before
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        assert names == {*kept, "mujoco-0.0.dist-info/RECORD"}
        assert archive.read("mujoco/rollout.py").decode() == "x = 1\n"
        lines = archive.read("mujoco-0.0.dist-info/RECORD").decode().splitlines()
    assert [line.split(",")[0] for line in lines] == [*kept, "mujoco-0.0.dist-info/RECORD"]
    assert slim_wheels.slim(wheel) == (after, after)  # a slim wheel is left as it is
    assert not list(tmp_path.glob("*.whl.tmp")) and len(list(tmp_path.iterdir())) == 1
