"""The README's results tables are generated from the results files (experiments/readme_results.py) and in sync with
them; a record made from a dirty tree or naming absolute machine paths is flagged loudly in its row."""

from __future__ import annotations

import json

import pytest

from tests.helpers import REPO, load_experiment



@pytest.fixture(scope="module")
def gen():
    return load_experiment("readme_results")


def test_readme_blocks_match_the_results_files(gen):
    readme = (REPO / "README.md").read_text()
    for name in gen.BLOCKS:
        assert f"<!-- results:begin {name} -->" in readme and f"<!-- results:end {name} -->" in readme
    _, changed = gen.render(readme)
    assert changed == [], f"README blocks {changed} are stale: run `python experiments/readme_results.py --write`"
    assert gen.main(["--check"]) == 0


def test_check_names_the_stale_block(gen, tmp_path, capsys):
    readme = (REPO / "README.md").read_text()
    begin = readme.index("<!-- results:begin table1 -->")
    stale = readme[:begin] + readme[begin:].replace("| clean |", "| clean (edited by hand) |", 1)
    path = tmp_path / "README.md"
    path.write_text(stale)
    assert gen.main(["--check", "--readme", str(path)]) == 1
    err = capsys.readouterr().err
    assert "`table1`" in err and "`summary`" not in err
    assert gen.main(["--write", "--readme", str(path)]) == 0
    assert path.read_text() == readme


def _record(root, rel, **fields):
    (root / rel).parent.mkdir(parents=True, exist_ok=True)
    (root / rel).write_text(json.dumps(fields))
    return rel


def test_dirty_and_absolute_path_records_are_flagged(gen, tmp_path):
    dirty = _record(tmp_path, "experiments/results/x/dirty.json", commit="0db156da53d7397acfa861105f81f95df350afc1+dirty",
                    device="1 x cpu (cpu)", checkpoint="/work/main/assets/checkpoints/gamma_gpu",
                    command="python experiments/bench_latency.py --out /tmp/run --objects 6", rows=[{"ms": 41.0}])
    cell = gen.provenance(tmp_path, [dirty])
    assert cell.startswith("`experiments/results/x/dirty.json`: commit `0db156d+dirty`, 1 x cpu (cpu)")
    assert "**DIRTY SNAPSHOT**" in cell
    assert "**ABSOLUTE PATHS**" in cell and "`/work/main/assets/checkpoints/gamma_gpu`" in cell and "`/tmp/run`" in cell

    variant = _record(tmp_path, "v.json", commit="0fc6ef5+cumsum-argmin", device="NVIDIA H200")
    assert "**NOT A COMMIT** (`+cumsum-argmin`)" in gen.provenance(tmp_path, [variant])
    assert "**NO COMMIT RECORDED**" in gen.provenance(tmp_path, [_record(tmp_path, "n.json", device="cpu")])
    home = _record(tmp_path, "h.json", commit="a" * 40, device="cpu", data="/home/me/partnet/46236")
    assert "`/home/me/partnet/46236`" in gen.provenance(tmp_path, [home])

    clean = _record(tmp_path, "experiments/results/x/clean.json", commit="7960a91c3e91421b2357563eb80268aaed48e729",
                    device="1 x cpu (cpu)", checkpoint="gamma_jax/assets/checkpoints/gamma_gpu",
                    command="python experiments/bench_refit.py --out experiments/results/bench_refit_cpu")
    assert gen.flags(json.loads((tmp_path / clean).read_text())) == []
    assert gen.provenance(tmp_path, [clean]) == "`experiments/results/x/clean.json`: commit `7960a91`, 1 x cpu (cpu)"
    # files recording the same provenance share one line; a different one gets its own
    both = gen.provenance(tmp_path, [clean, dirty])
    assert both.count("<br>") == 1 and "**DIRTY SNAPSHOT**" in both.split("<br>")[1]


def test_rows_read_their_numbers_from_the_record(gen):
    record = {"modes": [{"cloud_to_model": {"median_ms": 12.34, "p90_ms": 20.0}, "network": {"median_ms": 3.0},
                         "clustering_and_voting": {"median_ms": 9.0}},
                        {"clusterer": "jax", "cloud_to_model": {"median_ms": 4.56, "p90_ms": 5.0},
                         "network": {"median_ms": 3.1}, "clustering_and_voting": {"median_ms": 1.2}}],
              "throughput": [{"batch": 32, "on_device_clouds_per_s": 987.65}]}
    what, files, headline = gen.r_latency(lambda rel: record, "latency_h100", "one H100")
    assert files == ["experiments/results/latency_h100/latency.json"]
    assert headline.startswith("sklearn clusterer 12.3 ms median, p90 20.0 (network 3.0, clustering + voting 9.0")
    assert "jax clusterer 4.6 ms median, p90 5.0 (network 3.1, clustering + voting 1.2 jitted in JAX)" in headline
    assert "batch 32 left on the device: 987.6 clouds/s" in headline


def test_short_commit_shortens_every_commit_of_a_list(gen):
    a, b = "37cd067e04c8b7cb085f698ad2f63040a673cd28", "7a28d616fe446667d76338e12f43b12cc0baec6c"
    assert gen.short_commit(a) == "37cd067"
    assert gen.short_commit(f"{a}, {b}") == "37cd067, 7a28d61"
    assert gen.short_commit(f"{a}+dirty") == "37cd067+dirty"
    assert gen.short_commit("") == "?"
