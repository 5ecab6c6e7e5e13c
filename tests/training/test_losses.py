"""Tests of `tamp.training.losses` (tamp/training/losses.py)."""

import torch

from conftest import SMALL_ERDT


def test_latent_consistency_skips_segments_the_camera_did_not_see():
    from tamp.models import build_model, model_config
    from tamp.models.common import latent_index
    from tamp.training.losses import compute_losses, observed

    torch.manual_seed(0)
    model = build_model(model_config("erdt", skills={"push": 5}, **SMALL_ERDT))
    for p in model.dyn_out.parameters():  # away from the identity start, so the rollout differs from the encoding
        torch.nn.init.normal_(p, std=0.1)
    g = torch.Generator().manual_seed(1)
    n = 3
    pts = torch.randn(1, 2, n, 128, 3, generator=g) * 0.03 + torch.randn(1, 2, n, 1, 3, generator=g) * 0.3
    pts[0, 1, 2] = 0.0  # segment 2 left the view after the action (--no-carry)
    batch = {"points": pts, "mask": torch.ones(1, n, dtype=torch.bool),
             "relations": torch.zeros(1, 2, n, n, 8, dtype=torch.uint8), "movable": torch.ones(1, n, dtype=torch.bool),
             "skill": torch.zeros(1, 1, dtype=torch.long), "target": torch.zeros(1, 1, dtype=torch.long),
             "action": torch.randn(1, 1, 5, generator=g), "pose": torch.zeros(1, 2, n, 9)}
    ids = torch.arange(n)[None]
    with torch.no_grad():
        got = compute_losses(model, batch, ids, latent_weight=1.0, pose_weight=0.0)["latent"]
        lat = model.encode(pts[0], batch["mask"].expand(2, n), ids.expand(2, n))
        nxt = model.step(latent_index(lat, torch.tensor([0])), torch.tensor([0]), torch.tensor([0]), batch["action"][0])
        seen = observed(pts[0, 1:], batch["mask"])
        want = model.latent_sq_error(nxt, latent_index(lat, torch.tensor([1])), seen)
        everyone = model.latent_sq_error(nxt, latent_index(lat, torch.tensor([1])), batch["mask"])
    assert seen.tolist() == [[True, True, False]]
    assert torch.allclose(got, want.mean()) and not torch.allclose(got, everyone.mean())

