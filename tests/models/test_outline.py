"""Tests of `tamp.models.outline` (tamp/models/outline.py) and of the erdt model built with ``outline=True``."""

import math

import pytest
import torch

from support.models import scene, small
from tamp.models.outline import outline_polygon, polygon_width, signed_edge_distance


def _rectangle_points(w, d, yaw, centre=(0.0, 0.0), n=400, seed=0):
    """Points filling a w x d rectangle turned by ``yaw`` (its corners among them), at height 0.7."""
    g = torch.Generator().manual_seed(seed)
    local = (torch.rand(n, 2, generator=g) - 0.5) * torch.tensor([w, d])
    corners = torch.tensor([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * torch.tensor([w, d])
    local = torch.cat([local, corners])
    c, s = math.cos(yaw), math.sin(yaw)
    xy = local @ torch.tensor([[c, s], [-s, c]]) + torch.tensor(centre)
    return torch.cat([xy, torch.full((len(xy), 1), 0.7)], dim=-1)


def _to_world(local, yaw, centre):
    c, s = math.cos(yaw), math.sin(yaw)
    return torch.tensor(local) @ torch.tensor([[c, s], [-s, c]]) + torch.tensor(centre)


@pytest.mark.parametrize("yaw", [0.0, 0.3, 1.1, 2.5])
def test_a_turned_table_top_gives_its_width_and_the_distances_of_points_from_its_edges(yaw):
    poly = outline_polygon(_rectangle_points(0.9, 0.6, yaw, centre=(0.2, -0.1)))
    assert polygon_width(poly).item() == pytest.approx(0.6, abs=1e-4)
    # a point 8 cm in from the long edge, far from the corners; one 12 cm in; one 5 cm outside
    for local, want in (((0.0, 0.22), 0.08), ((0.1, -0.18), 0.12), ((0.0, 0.35), -0.05), ((0.5, 0.0), -0.05)):
        got = signed_edge_distance(_to_world(local, yaw, (0.2, -0.1)), poly).item()
        assert got == pytest.approx(want, abs=1e-4), local


def test_a_segment_seen_by_no_points_has_no_width_and_nothing_is_inside_it():
    poly = outline_polygon(torch.zeros(128, 3))
    assert polygon_width(poly).item() == 0.0
    assert signed_edge_distance(torch.tensor([0.3, 0.4]), poly).item() == pytest.approx(-0.5, abs=1e-4)
    line = outline_polygon(torch.stack([torch.linspace(0, 1, 50), torch.zeros(50), torch.zeros(50)], -1))
    assert polygon_width(line).item() == 0.0 and signed_edge_distance(torch.tensor([0.5, 0.0]), line).item() <= 0.0


def test_the_outline_is_batched_and_the_distance_has_a_gradient_for_the_centre():
    pts = torch.stack([_rectangle_points(0.9, 0.6, 0.4), _rectangle_points(0.3, 0.3, 0.0, seed=1)])  # (2, K, 3)
    poly = outline_polygon(pts)
    assert poly.shape == (2, 32, 2)
    assert torch.allclose(polygon_width(poly), torch.tensor([0.6, 0.3]), atol=1e-4)
    p = torch.tensor([[0.0, 0.1], [0.0, 0.1]], requires_grad=True)
    signed_edge_distance(p, poly).sum().backward()
    assert torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0


def test_an_outline_model_needs_the_pose_head_and_the_boundary_relation():
    with pytest.raises(ValueError, match="pose_head"):
        small("erdt", outline=True)
    with pytest.raises(ValueError, match="boundary"):
        small("erdt", outline=True, pose_head=True, relations=("left", "right"))


def test_an_outline_model_loaded_from_one_without_decodes_as_it_did_and_carries_the_outline_through_a_step():
    base = small("erdt")
    model = small("erdt", outline=True, pose_head=True)
    missing, unexpected = model.load_state_dict(base.state_dict(), strict=False)
    assert not unexpected and all(k.startswith(("pose_head.", "outline_head.")) for k in missing)
    pts, mask, ids = scene(b=2, n=4)
    with torch.no_grad():
        lat = model.encode(pts, mask, ids)
        assert set(lat) == {"x", "ids", "mask", "outline", "width"} and lat["outline"].shape == (2, 4, 32, 2)
        full = model.relation_logits(lat)
        assert torch.allclose(full, base.relation_logits(base.encode(pts, mask, ids)), atol=1e-6)  # the correction starts at 0
        model.outline_head[-1].bias.fill_(1.0)  # once trained, only boundary moves
        moved = model.relation_logits(lat)
        k = model.config.relations.index("boundary")
        assert torch.allclose(moved[..., k], full[..., k] + 1.0, atol=1e-5)
        assert torch.allclose(torch.cat([moved[..., :k], moved[..., k + 1:]], -1), torch.cat([full[..., :k], full[..., k + 1:]], -1))
        pairs = torch.tensor([[0, 1], [2, 0], [3, 2]])
        assert torch.allclose(model.relation_logits(lat, pairs), moved[:, pairs[:, 0], pairs[:, 1]], atol=1e-5)
        nxt = model.step(lat, torch.tensor([0, 1]), torch.tensor([1, 2]), torch.randn(2, 5))
    assert torch.equal(nxt["outline"], lat["outline"]) and torch.equal(nxt["width"], lat["width"])
