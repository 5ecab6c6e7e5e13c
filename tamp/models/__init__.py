"""Model registry: every family and the paper's comparison rows, chosen by name."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from tamp.models.common import LatentModel, ModelConfig
from tamp.models.erdt import ERDTConfig, ERDTransformer
from tamp.models.gnn import GNNConfig, RelationalGNN
from tamp.models.mlp import PairMLPConfig, PairwiseMLP

# name -> (config class, model class, overrides that define the row)
MODELS: dict[str, tuple[type[ModelConfig], Callable[[Any], LatentModel], dict[str, Any]]] = {
    "erdt": (ERDTConfig, ERDTransformer, {}),
    "erdt-trans-dec": (ERDTConfig, ERDTransformer, {"decoder_layers": 2}),
    "erdt-mlp-dyn": (ERDTConfig, ERDTransformer, {"dynamics": "mlp"}),
    "ergnn": (GNNConfig, RelationalGNN, {}),
    "rdgnn": (GNNConfig, RelationalGNN, {"movable_head": False}),
    "mlp": (PairMLPConfig, PairwiseMLP, {}),
}


def model_config(name: str, **kw: Any) -> ModelConfig:
    """The config of row ``name`` with extra fields ``kw`` (skills, points, pose_head, ...)."""
    if name not in MODELS:
        raise KeyError(f"unknown model {name!r}; known models: {', '.join(MODELS)}")
    cls, _, overrides = MODELS[name]
    known = {f.name for f in dataclasses.fields(cls)} - {"model"}
    unknown = sorted(set(kw) - known)
    if unknown:
        raise ValueError(f"model {name!r} has no hyperparameter {', '.join(map(repr, unknown))}; it has: {', '.join(sorted(known))}")
    return cls(model=name, **{**overrides, **kw})


def config_from_dict(d: dict[str, Any]) -> ModelConfig:
    name = d.get("model")
    if name not in MODELS:
        raise KeyError(f"unknown model {name!r}; known models: {', '.join(MODELS)}")
    return MODELS[name][0].from_dict(d)


def build_model(config: ModelConfig) -> LatentModel:
    if config.model not in MODELS:
        raise KeyError(f"unknown model {config.model!r}; known models: {', '.join(MODELS)}")
    return MODELS[config.model][1](config)


__all__ = ["MODELS", "LatentModel", "ModelConfig", "build_model", "config_from_dict", "model_config"]
