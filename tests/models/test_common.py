"""Tests of `tamp.models.common` (tamp/models/common.py)."""

import pytest
import torch

from support.models import scene, small
from tamp.models import MODELS, model_config
from tamp.models.common import PointEncoder, neighbours, pair_mask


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



def _clouds(m: int, k: int = 128, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.rand(m, k, 3, generator=g) * torch.tensor([0.3, 0.2, 0.1]) + torch.tensor([0.5, 0.0, 0.7])


def test_shared_neighbourhoods_equal_each_levels_own():
    # the encoder finds the nearest neighbours once for its two local levels; each level finding its own gives the same
    enc = PointEncoder(32, 128)
    xyz = _clouds(5)
    with torch.no_grad():
        near = neighbours(xyz, 16)
        x1, f1 = enc.sa1(xyz, xyz, near)
        x1_own, f1_own = enc.sa1(xyz, xyz)
        _, f2 = enc.sa2(x1, f1, near)
        _, f2_own = enc.sa2(x1_own, f1_own)
    assert torch.equal(x1, xyz) and torch.allclose(f1, f1_own, atol=1e-5) and torch.allclose(f2, f2_own, atol=1e-5)


def test_identical_segments_are_encoded_once_with_the_same_values_and_gradients():
    enc = PointEncoder(32, 128)
    a, b = _clouds(2, seed=1)
    points = torch.stack([torch.stack([a, b, a]), torch.stack([b, b, a])])  # (2, 3, K, 3): 2 distinct sets, 6 segments
    mask = torch.ones(2, 3, dtype=torch.bool)
    calls = []
    enc.sa1.register_forward_hook(lambda _m, inp, _out: calls.append(inp[0].shape[0]))
    out = enc(points, mask)
    assert calls == [2]  # the first level saw each distinct set once
    single = torch.cat([enc(c[None, None], torch.ones(1, 1, dtype=torch.bool))[0] for c in (a, b)])  # (2, F)
    expected = single[torch.tensor([[0, 1, 0], [1, 1, 0]])]
    assert torch.allclose(out, expected, atol=1e-5)
    out.square().sum().backward()  # gradients of the shared encoding sum over its copies, as if each were encoded apart
    shared = [q.grad.clone() for q in enc.parameters()]
    enc.zero_grad()
    sum(enc(points[:, i : i + 1], mask[:, :1]).square().sum() for i in range(3)).backward()
    assert all(torch.allclose(s, q.grad, atol=1e-4, rtol=1e-3) for s, q in zip(shared, enc.parameters()))
