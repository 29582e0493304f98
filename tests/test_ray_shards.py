"""Sharded scale-out: a real two-node Ray cluster on this machine writes one shard per worker;
the dataset reads as one store, and `datagen merge` equals a local run byte for byte."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import run_cli, tree_digest

ray = pytest.importorskip("ray")
cluster_utils = pytest.importorskip("ray.cluster_utils")

RUN = ("run", "-t", "peg_stage", "--image-size", "48x64", "--seed", "5", "-n", "4")


@pytest.fixture(scope="module")
def two_nodes():
    cluster = cluster_utils.Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    yield cluster
    cluster.shutdown()


def test_two_node_ray_run_writes_shards_that_read_as_one_and_merge_byte_identical(tmp_path, two_nodes):
    from datagen.store import SequenceDataset
    from datagen.store.format import EpisodeStore
    from datagen.store.sharded import read_index

    local = tmp_path / "local.zarr"
    run_cli(*RUN, "--out", str(local), check=True)
    sharded = tmp_path / "sharded"
    env = {**os.environ, "RAY_ADDRESS": two_nodes.address}
    result = subprocess.run([sys.executable, "-m", "datagen", *RUN, "--out", str(sharded), "--backend", "ray",
                             "--workers", "2"], capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr
    index = read_index(sharded)
    shards = {name for name, _ in index["episodes"]}
    assert len(shards) == 2 and {p.name for p in (sharded / "shards").iterdir()} >= shards  # both nodes wrote

    one, many = EpisodeStore.open(local), EpisodeStore.open(sharded)
    assert many.n_episodes == one.n_episodes == 4
    np.testing.assert_array_equal(many.episode_ends, one.episode_ends)
    np.testing.assert_array_equal(many.episode_meta("seed"), one.episode_meta("seed"))
    for key in one.data_keys():
        np.testing.assert_array_equal(many.array(key)[:], one.array(key)[:], err_msg=key)
        np.testing.assert_array_equal(many.array(key)[3:170:4], one.array(key)[3:170:4], err_msg=key)
    a, b = SequenceDataset(local, horizon=4, split="all"), SequenceDataset(sharded, horizon=4, split="all")
    assert len(a) == len(b)
    for i in (0, len(a) // 2, len(a) - 1):
        for key, value in a[i].items():
            np.testing.assert_array_equal(b[i][key], value)

    for args in (("info", str(sharded)), ("verify", str(sharded))):
        assert run_cli(*args).returncode == 0, args
    merged = tmp_path / "merged.zarr"
    run_cli("merge", str(sharded), "--out", str(merged), check=True)
    assert tree_digest(merged, skip=("zarr.json",)) == tree_digest(local, skip=("zarr.json",))
    assert run_cli("repair", str(sharded)).returncode == 2  # a sharded dataset is read-only: one line, exit 2


def test_a_run_without_ray_address_starts_its_own_cluster_beside_a_running_one(tmp_path, two_nodes):
    """Ray's default would join the cluster already running here and then refuse num_cpus."""
    from datagen.store.sharded import read_index

    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    out = tmp_path / "own"
    result = subprocess.run([sys.executable, "-m", "datagen", "run", "-t", "peg_stage", "--image-size", "48x64",
                             "-n", "2", "--out", str(out), "--backend", "ray", "--workers", "1"],
                            capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert len(read_index(out)["episodes"]) == 2
