"""Adding a skill to a trained model: its dynamics learnt on the frozen encoder, decoders and other skills.

``tamp train --init CHECKPOINT --data NEW_DATA --add-skill NAME`` builds the
checkpoint's model with one more skill, copies every weight the checkpoint
has, and trains only the new skill's own modules (its action encoder and
dynamics: the per-skill entries of the model's ``ModuleDict``s). Everything
else is frozen, so the old skills' predictions, and their F1, are what they
were, to the bit. The new data may hold the old skills too (their steps
train nothing but are part of each sequence).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from tamp.models import LatentModel, build_model, model_config
from tamp.training.checkpoint import CheckpointError, load_checkpoint, resolve_checkpoint


class AddSkillError(ValueError):
    pass


def model_with_skill(init: str, skill: str, data_skills: dict[str, int], device: torch.device) -> tuple[LatentModel, dict[str, int], dict[str, Any]]:
    """(the checkpoint's model with ``skill`` added and its weights copied, the skills in model order, where they came from)."""
    try:
        loaded, meta = load_checkpoint(init, device=str(device))
    except CheckpointError as exc:
        raise AddSkillError(f"--init: {exc}") from None
    old = dict(loaded.config.skills)
    if skill in old:
        raise AddSkillError(f"--add-skill {skill}: checkpoint {init} already has it (skills: {', '.join(old)}); fine-tune with --init alone")
    if skill not in data_skills:
        raise AddSkillError(f"--add-skill {skill}: the data hold no steps of it (their skills: {', '.join(data_skills)})")
    extra = sorted(set(data_skills) - set(old) - {skill})
    if extra:
        raise AddSkillError(f"the data use skill(s) {extra} that neither {init} nor --add-skill {skill} provides")
    skills = {**old, skill: data_skills[skill]}
    cfg = loaded.config.to_dict()
    name = cfg.pop("model")
    cfg.pop("skills")
    model = build_model(model_config(name, skills=skills, **{k: v for k, v in cfg.items() if k != "relations"})).to(device)
    missing, unexpected = model.load_state_dict(loaded.state_dict(), strict=False)
    if unexpected or any(_owner(k) != skill for k in missing):
        raise AddSkillError(f"--init {init}: weights do not fit the model with {skill} added ({(unexpected or missing)[:3]})")
    freeze_all_but(model, skill)
    return model, skills, {"checkpoint": str(resolve_checkpoint(init)), "added_skill": skill, "skills_before": list(old),
                           **{k: meta[k] for k in ("code_version", "data", "train", "epoch", "training_time_s", "hardware", "init") if k in meta}}


def _owner(key: str) -> str | None:
    """The skill a parameter belongs to (``action_mlp.push.0.weight`` -> ``push``), or None for a shared one."""
    parts = key.split(".")
    return parts[1] if len(parts) > 2 and parts[0] in PER_SKILL else None


PER_SKILL = ("action_mlp", "dyn", "dyn_out")  # the per-skill ModuleDicts of the models


def freeze_all_but(model: nn.Module, skill: str) -> list[str]:
    """Let only ``skill``'s own parameters learn; the names of those that do."""
    trainable = []
    for name, p in model.named_parameters():
        p.requires_grad_(_owner(name) == skill)
        if p.requires_grad:
            trainable.append(name)
    if not trainable:
        raise AddSkillError(f"model {type(model).__name__} has no per-skill modules for {skill!r}")
    return trainable
