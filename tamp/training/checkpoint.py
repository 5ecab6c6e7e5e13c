"""Checkpoints: a folder with ``model.safetensors`` and ``config.json``; nothing is unpickled.

``config.json`` holds the format tag, the model config (name, hyperparameters,
relation vocabulary, skills with their encoding widths), each skill's full
parameter layout, the training data's statistics, the training config and
metrics, and the code version. Shipped checkpoints live in ``checkpoints/NAME``
and resolve by name.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from tamp.models import LatentModel, build_model, config_from_dict
from tamp.relations import RELATIONS
from tamp.skills.registry import get_skill
from tamp.version import code_version

FORMAT = "latent-tamp-checkpoint"
FORMAT_VERSION = 1
WEIGHTS = "model.safetensors"
CONFIG = "config.json"
SHIPPED = Path(__file__).resolve().parent.parent.parent / "checkpoints"


class CheckpointError(ValueError):
    """A checkpoint that cannot be used here; the message names what differs."""


def resolve_checkpoint(name_or_path: str | Path) -> Path:
    """A folder path, or the name of a shipped checkpoint (``erdt-shelf``)."""
    p = Path(name_or_path)
    if p.is_dir():
        return p
    shipped = SHIPPED / str(name_or_path)
    if not p.is_absolute() and shipped.is_dir():
        return shipped
    known = sorted(d.name for d in SHIPPED.iterdir() if (d / CONFIG).exists()) if SHIPPED.is_dir() else []
    raise CheckpointError(f"checkpoint {str(name_or_path)!r} is neither a folder nor a shipped name (shipped: {', '.join(known) or 'none'})")


def save_checkpoint(
    path: str | Path,
    model: LatentModel,
    extra: dict[str, Any],
    optimizer: torch.optim.Optimizer | None = None,
    train_state: dict[str, Any] | None = None,
) -> None:
    """Write weights and config (and, for resuming, optimizer and loop state) into ``path``.

    Everything goes into a temporary folder that then replaces ``path``, so a
    kill leaves either the old checkpoint or the new one, never a mix.
    """
    from tamp.io import replace_folder, temporary_folder

    path = Path(path)
    tmp = temporary_folder(path)
    try:
        _write_checkpoint(tmp, model, extra, optimizer, train_state)
        replace_folder(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)  # our own temporary folder
        raise


def _write_checkpoint(tmp: Path, model: LatentModel, extra: dict[str, Any], optimizer: torch.optim.Optimizer | None,
                      train_state: dict[str, Any] | None) -> None:
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    save_file(state, str(tmp / WEIGHTS), metadata={"format": FORMAT})
    cfg = model.config
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "code_version": code_version(),
        "model": cfg.to_dict(),
        "skills": {s: get_skill(s).describe() for s in cfg.skills},
        **extra,
    }
    (tmp / CONFIG).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    if optimizer is not None:
        save_training_state(tmp, optimizer, train_state or {})


def read_config(path: str | Path) -> dict[str, Any]:
    from tamp.inputs import InputError, read_json_object

    path = resolve_checkpoint(path)
    cfg_path = path / CONFIG
    try:
        meta = read_json_object(cfg_path, "checkpoint config", missing=f"{path}: no {CONFIG}; not a latent-tamp checkpoint")
    except InputError as exc:
        raise CheckpointError(str(exc)) from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{cfg_path}: format {str(meta.get('format'))[:40]!r} is not {FORMAT!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{cfg_path}: format_version {str(meta.get('format_version'))[:20]} unsupported (expected {FORMAT_VERSION})")
    if not isinstance(meta.get("model"), dict):
        raise CheckpointError(f"{cfg_path}: no 'model' object (the model's name, hyperparameters, relations and skills)")
    return meta


def checkpoint_domains(meta: dict[str, Any]) -> list[str]:
    """The domains a checkpoint's training data came from (empty when its config does not record them)."""
    return sorted({str(d.get("domain")) for d in meta.get("data", []) if isinstance(d, dict) and d.get("domain")})


def load_checkpoint(path: str | Path, model_name: str | None = None, device: str = "cpu") -> tuple[LatentModel, dict[str, Any]]:
    """Build the model a checkpoint describes and load its weights.

    ``model_name`` (when given) must match the checkpoint's model. The relation
    vocabulary must be this code's, and every skill it names must be registered
    with the same encoding width.
    """
    folder = resolve_checkpoint(path)
    meta = read_config(folder)
    mcfg = meta["model"]
    if model_name is not None and mcfg.get("model") != model_name:
        raise CheckpointError(f"{folder}: holds model {mcfg.get('model')!r}, not {model_name!r}")
    if list(mcfg.get("relations", [])) != list(RELATIONS):
        raise CheckpointError(f"{folder}: relation vocabulary {mcfg.get('relations')} differs from this code's {list(RELATIONS)}")
    skills = mcfg.get("skills", {})
    if not isinstance(skills, dict):
        raise CheckpointError(f"{folder / CONFIG}: model.skills must map skill names to encoding widths")
    for s, width in skills.items():
        try:
            have = get_skill(s).encoding_dim
        except KeyError as exc:
            raise CheckpointError(f"{folder}: needs skill {s!r}, which is not registered ({exc.args[0]})") from None
        if have != width:
            raise CheckpointError(f"{folder}: skill {s!r} encodes to {width} values there but {have} here")
    try:
        config = config_from_dict(mcfg)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{folder}: bad model config ({exc})") from None
    model = build_model(config)
    from tamp.inputs import MAX_OBSERVATION_BYTES, InputError, regular_file

    try:
        regular_file(folder / WEIGHTS, "weights file", MAX_OBSERVATION_BYTES)
        state = load_file(str(folder / WEIGHTS), device=device)
    except InputError as exc:
        raise CheckpointError(str(exc)) from None
    except FileNotFoundError:
        raise CheckpointError(f"{folder}: no {WEIGHTS}") from None
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{folder / WEIGHTS}: unreadable ({exc}); truncated or corrupt") from None
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    if missing or unexpected:
        raise CheckpointError(f"{folder / WEIGHTS}: weights do not fit {config.model} (missing {missing[:4]}, unexpected {unexpected[:4]})")
    bad = [k for k in own if tuple(own[k].shape) != tuple(state[k].shape)]
    if bad:
        raise CheckpointError(f"{folder / WEIGHTS}: tensor {bad[0]} has shape {tuple(state[bad[0]].shape)}, model needs {tuple(own[bad[0]].shape)}")
    model.load_state_dict(state)
    model.to(device)
    model.eval()
    return model, meta


def save_training_state(path: Path, optimizer: torch.optim.Optimizer, state: dict[str, Any]) -> None:
    """Optimizer moments (safetensors) and loop state (JSON) next to a checkpoint."""
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, Any] = {}
    for pid, st in optimizer.state_dict()["state"].items():
        for k, v in st.items():
            if torch.is_tensor(v):
                tensors[f"{pid}.{k}"] = v.detach().cpu().contiguous()
            else:
                scalars[f"{pid}.{k}"] = v
    tmp = path / "optimizer.safetensors.tmp"
    save_file(tensors, str(tmp))
    os.replace(tmp, path / "optimizer.safetensors")
    data = dict(state, optimizer_scalars=scalars, param_groups=[{k: v for k, v in g.items() if k != "params"} for g in optimizer.state_dict()["param_groups"]])
    tmp = path / "train_state.json.tmp"
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path / "train_state.json")


def load_training_state(path: Path, optimizer: torch.optim.Optimizer) -> dict[str, Any]:
    try:
        data = json.loads((path / "train_state.json").read_text())
        tensors = load_file(str(path / "optimizer.safetensors"))
    except (FileNotFoundError, json.JSONDecodeError, SafetensorError) as exc:
        raise CheckpointError(f"{path}: cannot resume ({exc})") from None
    sd = optimizer.state_dict()
    state: dict[int, dict[str, Any]] = {}
    for key, v in tensors.items():
        pid, name = key.split(".", 1)
        state.setdefault(int(pid), {})[name] = v
    for key, v in data.pop("optimizer_scalars", {}).items():
        pid, name = key.split(".", 1)
        state.setdefault(int(pid), {})[name] = v
    groups = data.pop("param_groups", None)
    if groups is not None:
        for g, saved in zip(sd["param_groups"], groups):
            g.update(saved)
    sd["state"] = state
    optimizer.load_state_dict(sd)
    return data
