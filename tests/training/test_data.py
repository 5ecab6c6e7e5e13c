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



def test_longer_episodes_are_cut_into_windows_of_the_shortest(tiny_table, tmp_path):
    """6 episodes of 2 steps with 2 episodes of 4 steps: 2-step sequences, each long episode giving two, the second from
    its third observation, with its actions; an episode's windows share its id (one side of a validation split)."""
    import numpy as np

    from tamp.data.dataset import iter_episodes
    from tamp.data.episode import GenerationConfig
    from tamp.data.generate import generate

    long = tmp_path / "long"
    generate(GenerationConfig(domain="table", steps=4), long, episodes=2, seed=22, workers=1, shard_size=2)
    short_only, both = load_sequences([tiny_table]), load_sequences([tiny_table, long])
    assert both.points.shape[1] == short_only.points.shape[1] == 3 and len(both.mask) == 6 + 2 * 2
    alone = load_sequences([long])
    assert alone.points.shape[1] == 5 and len(alone.mask) == 2  # on their own: whole 4-step sequences
    eps = [e.index for e in iter_episodes(long)]
    for k in range(len(eps)):
        first, second = 6 + 2 * k, 6 + 2 * k + 1
        assert both.episode[first] == both.episode[second] == alone.episode[k] + 1_000_000  # the second folder's ids
        n = int(both.mask[first].sum())
        assert np.array_equal(both.points[first, :, :n].numpy(), alone.points[k, :3, :n].numpy())
        assert np.array_equal(both.points[second, :, :n].numpy(), alone.points[k, 2:, :n].numpy())
        assert np.array_equal(both.action[second].numpy()[:, : alone.action.shape[2]], alone.action[k, 2:].numpy())
        assert np.array_equal(both.relations[second, :, :n, :n].numpy(), alone.relations[k, 2:, :n, :n].numpy())
    train, val = split_by_episode(both, 0.5, seed=0)
    for first in (6, 8):
        assert (first in set(val.tolist())) == (first + 1 in set(val.tolist()))
