"""Tests of `tamp.data.dataset` (tamp/data/dataset.py)."""

import h5py
import numpy as np

from tamp.data.dataset import check_dataset, dataset_info, iter_episodes
from tamp.relations import RELATIONS


def test_episode_content(table_set):
    out, _ = table_set
    eps = list(iter_episodes(out))
    assert [e.index for e in eps] == list(range(6))
    for e in eps:
        n, t = len(e.names), e.n_steps
        assert t == 2 and e.names[0] == "table" and not e.movable[0] and e.movable[1:].all()
        assert e.points_cam.shape == (t + 1, n, 128, 3) and e.relations.shape == (t + 1, n, n, 8)
        assert np.all(e.movable[e.action_target])
        assert set(e.action_skill) <= {"push", "pick_place"}
        # point sets lie near their segment's box
        for s in range(t + 1):
            lo, hi = e.boxes[s, :, 0], e.boxes[s, :, 1]
            pts_view = e.points_world[s] @ e.view_rotation.T  # (N, K, 3)
            ok = e.point_flags[s] == 0
            gap = np.maximum(np.maximum(lo[:, None] - pts_view, pts_view - hi[:, None]), 0).max(axis=(1, 2))
            assert np.all(gap[ok] < 0.02)


def test_info_counts(table_set):
    out, manifest = table_set
    info = dataset_info(out)
    assert info["transitions"] == manifest["totals"]["transitions"] == 12
    assert set(info["relations"]) == set(RELATIONS)
    assert sum(info["skills"].values()) == 12 and sum(info["objects"].values()) == 12
    pairs = sum(len(e.names) * (len(e.names) - 1) * (e.n_steps + 1) for e in iter_episodes(out))
    for c in info["relations"].values():
        assert c["true"] + c["false"] == pairs
    assert info["relations"]["above"]["true"] > 0 and info["relations"]["contact"]["true"] > 0
    assert all(0 <= v <= 12 for v in info["changed"].values())
    assert 0 < info["transitions_with_change"] <= 12  # the samplers are biased towards changes


def test_check_names_corrupt_content(table_set, tmp_path):
    out, _ = table_set
    import shutil

    copy = tmp_path / "c"
    shutil.copytree(out, copy)
    with h5py.File(copy / "shard_00000.h5", "r+") as f:
        g = f["episode_000000"]
        rel = g["relations"][()]
        rel[0, 1, 1, 0] = 1  # a segment related to itself
        del g["relations"]
        g["relations"] = rel
    problems, _ = check_dataset(copy)
    assert any("shard_00000.h5: episode_000000: relations hold a segment related to itself" in p for p in problems)

