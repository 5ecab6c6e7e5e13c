"""Small model configurations and a random scene, for the model and training tests."""

import torch

from tamp.models import build_model, model_config

SKILLS = {"push": 5, "pick_place": 5}


SMALL = {"erdt": dict(point_feature=32, id_dim=32, ffn=64, decoder_hidden=64),
         "gnn": dict(point_feature=32, node_dim=32, edge_dim=32, hidden=64, action_dim=16),
         "mlp": dict(point_feature=32, pair_dim=32, hidden=64, action_dim=16)}


def small(name, **kw):
    fam = "erdt" if name.startswith("erdt") else ("mlp" if name == "mlp" else "gnn")
    torch.manual_seed(0)
    return build_model(model_config(name, skills=SKILLS, **SMALL[fam], **kw)).eval()


def scene(b=2, n=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    pts = torch.randn(b, n, 128, 3, generator=g) * 0.03 + torch.randn(b, n, 1, 3, generator=g) * 0.3
    return pts, torch.ones(b, n, dtype=torch.bool), torch.arange(n).expand(b, n)

