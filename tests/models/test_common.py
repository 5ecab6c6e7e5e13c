"""Tests of `tamp.models.common` (tamp/models/common.py)."""

import pytest
import torch

from support.models import scene, small
from tamp.models import MODELS, model_config
from tamp.models.common import pair_mask


@pytest.mark.parametrize("name", list(MODELS))
def test_shapes_and_heads(name):
    m = small(name)
    pts, mask, ids = scene()
    lat = m.encode(pts, mask, ids)
    assert m.relation_logits(lat).shape == (2, 4, 4, 8)
    mv = m.movable_logits(lat)
    assert (mv is None) == (name == "rdgnn") and (mv is None or mv.shape == (2, 4))
    nxt = m.step(lat, torch.tensor([0, 1]), torch.tensor([1, 2]), torch.randn(2, 5))
    assert set(nxt) == set(lat) and all(nxt[k].shape == lat[k].shape for k in lat)


@pytest.mark.parametrize("name", list(MODELS))
def test_padding_does_not_change_real_segments(name):
    m = small(name)
    pts, mask, ids = scene(b=1, n=3)
    with torch.no_grad():
        a = m.relation_logits(m.encode(pts, mask, ids))
        pts4 = torch.cat([pts, torch.full((1, 1, 128, 3), 7.0)], dim=1)
        mask4 = torch.tensor([[True, True, True, False]])
        b = m.relation_logits(m.encode(pts4, mask4, torch.arange(4)[None]))
    assert torch.allclose(a, b[:, :3, :3], atol=1e-5)


@pytest.mark.parametrize("name", list(MODELS))
def test_dynamics_start_as_identity_and_mixed_batches_match(name):
    m = small(name)
    pts, mask, ids = scene(b=2)
    with torch.no_grad():
        lat = m.encode(pts, mask, ids)
        same = m.step(lat, torch.tensor([0, 1]), torch.tensor([0, 1]), torch.randn(2, 5))
        assert all(torch.allclose(same[k].float(), lat[k].float()) for k in lat)
        for p in m.parameters():  # perturb so the dynamics do something
            p.add_(torch.randn_like(p) * 0.05)
        lat = m.encode(pts, mask, ids)
        act = torch.randn(2, 5)
        mixed = m.step(lat, torch.tensor([0, 1]), torch.tensor([1, 2]), act)
        first = m.step({k: v[:1] for k, v in lat.items()}, torch.tensor([0]), torch.tensor([1]), act[:1])
        second = m.step({k: v[1:] for k, v in lat.items()}, torch.tensor([1]), torch.tensor([2]), act[1:])
    for k in lat:
        if lat[k].is_floating_point():
            assert torch.allclose(mixed[k][:1], first[k], atol=1e-5) and torch.allclose(mixed[k][1:], second[k], atol=1e-5)
    assert not torch.allclose(mixed[next(k for k in lat if lat[k].is_floating_point())], lat[next(k for k in lat if lat[k].is_floating_point())])


def test_pose_head_optional():
    m = small("erdt", pose_head=True)
    pts, mask, ids = scene()
    assert m.pose(m.encode(pts, mask, ids)).shape == (2, 4, 9)
    assert small("erdt").pose(small("erdt").encode(pts, mask, ids)) is None


def test_unknown_model_named():
    with pytest.raises(KeyError, match="unknown model 'transformer-xl'; known models: erdt"):
        model_config("transformer-xl")


def test_pair_mask():
    pm = pair_mask(torch.tensor([[True, True, False]]))
    assert pm.tolist() == [[[False, True, False], [True, False, False], [False, False, False]]]


@pytest.mark.parametrize("name", list(MODELS))
def test_decoding_selected_pairs_matches_full(name):
    m = small(name)
    pts, mask, ids = scene()
    with torch.no_grad():
        lat = m.encode(pts, mask, ids)
        full = m.relation_logits(lat)
        pairs = torch.tensor([[1, 0], [3, 2], [0, 3]])
        some = m.relation_logits(lat, pairs)
    assert torch.allclose(some, full[:, pairs[:, 0], pairs[:, 1]], atol=1e-5)

