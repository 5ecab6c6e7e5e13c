"""Tests of `tamp.training.data` (tamp/training/data.py)."""

import pytest

from tamp.training.data import DataError, load_sequences, split_by_episode


def test_sequences_in_view_frame(tiny_table):
    d = load_sequences([tiny_table])
    assert len(d) == 6 and d.steps == 2 and list(d.skills) == ["push", "pick_place"]
    assert d.points.shape[1:] == (3, d.mask.shape[1], 128, 3)
    # the first observation's points are centred on the origin of the network frame
    first = d.points[:, 0][d.mask]
    assert first.reshape(-1, 3).mean(0).abs().max() < 0.3
    tr, va = split_by_episode(d, 0.34, seed=0)
    assert len(set(tr.tolist()) & set(va.tolist())) == 0 and len(tr) + len(va) == 6


def test_data_lacking_model_skill_is_an_error(tiny_table):
    with pytest.raises(DataError, match=r"skill\(s\) \['pick_place', 'push'\] that the model lacks"):
        load_sequences([tiny_table], skills={"nudge": 1})

