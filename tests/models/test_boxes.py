"""Tests of `tamp.models.boxes` (tamp/models/boxes.py) and of the erdt model built with ``box_rules=True``."""

import numpy as np
import pytest
import torch

from support.models import scene, small
from tamp.models.boxes import RULES, head_boxes, rule_margins
from tamp.relations import RELATIONS
from tamp.relations import rule_margins as numpy_margins


def test_the_margins_on_boxes_are_the_ground_truth_rules_margins():
    rng = np.random.default_rng(3)
    centre = rng.uniform(-0.4, 0.4, size=(9, 3))
    size = rng.uniform(0.03, 0.3, size=(9, 3))
    lo, hi = centre - size / 2, centre + size / 2
    want = numpy_margins(lo, hi)  # (9, 9, 8)
    t = lambda a: torch.tensor(a, dtype=torch.float64)  # noqa: E731
    got = rule_margins(t(lo)[:, None], t(hi)[:, None], t(lo)[None], t(hi)[None]).numpy()  # (9, 9, 7)
    off = ~np.eye(9, dtype=bool)
    for k, name in enumerate(RULES):
        assert np.allclose(got[..., k][off], want[..., RELATIONS.index(name)][off], atol=1e-9), name
    # a 5 cm block whose centre is 15 cm behind another's: 12.5 cm past its far face, neither in front nor touching
    a, b = t([[0.0, 0.15, 0.0]]), t([[0.0, 0.0, 0.0]])
    m = rule_margins(a - 0.025, a + 0.025, b - 0.025, b + 0.025)[0]
    assert m[RULES.index("behind")] == pytest.approx(0.125) and m[RULES.index("in-front")] < 0 and m[RULES.index("contact")] < 0


def test_the_predicted_boxes_have_their_corners_in_order_and_a_gradient():
    out = torch.randn(5, 6, requires_grad=True)
    lo, hi = head_boxes(out)
    assert (hi - lo > 0).all()
    rule_margins(lo[:, None], hi[:, None], lo[None], hi[None]).sum().backward()
    assert torch.isfinite(out.grad).all() and out.grad.abs().sum() > 0


def test_a_box_rules_model_needs_the_rules_relations():
    with pytest.raises(ValueError, match="behind"):
        small("erdt", box_rules=True, relations=("left", "right"))


def test_a_box_rules_model_loaded_from_one_without_decodes_as_it_did_and_its_correction_reads_the_boxes():
    base = small("erdt")
    model = small("erdt", box_rules=True)
    missing, unexpected = model.load_state_dict(base.state_dict(), strict=False)
    assert not unexpected and missing and all(k.startswith("box_") for k in missing)
    pts, mask, ids = scene(b=2, n=4)
    with torch.no_grad():
        lat = model.encode(pts, mask, ids)
        full = model.relation_logits(lat)
        assert torch.allclose(full, base.relation_logits(base.encode(pts, mask, ids)), atol=1e-6)  # the correction starts at 0
        assert model.boxes(lat).shape == (2, 4, 2, 3) and base.boxes(lat) is None
        torch.nn.init.normal_(model.box_rule_head[-1].weight)  # once trained, the correction depends on the pair's boxes
        moved = model.relation_logits(lat)
        assert not torch.allclose(moved, full)
        pairs = torch.tensor([[0, 1], [2, 0], [3, 2]])
        assert torch.allclose(model.relation_logits(lat, pairs), moved[:, pairs[:, 0], pairs[:, 1]], atol=1e-5)
        model.box_head[-1].bias[:3] += 0.5  # every box moved alike: the rules, and so the logits, are unchanged
        assert torch.allclose(model.relation_logits(lat), moved, atol=1e-5)
