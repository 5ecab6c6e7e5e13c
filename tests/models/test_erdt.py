"""Tests of `tamp.models.erdt` (tamp/models/erdt.py)."""

import torch

from support.models import scene, small


def test_erdt_equivariant_to_segment_order():
    m = small("erdt")
    pts, mask, ids = scene(b=1, n=4)
    perm = torch.tensor([2, 0, 3, 1])
    with torch.no_grad():
        a = m.relation_logits(m.encode(pts, mask, ids))
        b = m.relation_logits(m.encode(pts[:, perm], mask, ids[:, perm]))  # same segments, same IDs, other order
    assert torch.allclose(a[:, perm][:, :, perm], b, atol=1e-5)

