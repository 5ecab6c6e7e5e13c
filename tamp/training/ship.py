"""Shipping a trained checkpoint: copy it to ``checkpoints/NAME`` and write its model card.

The card is generated from what the run recorded (data manifests, training
config, timing, hardware) and from a fresh evaluation on held-out test data,
with the exact commands that reproduce each step.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

from tamp.data.generate import MANIFEST, load_manifest
from tamp.inputs import read_text
from tamp.io import replace_folder, temporary_folder
from tamp.training.checkpoint import CONFIG, WEIGHTS, load_checkpoint, read_config
from tamp.training.data import load_sequences
from tamp.training.train import TrainConfig, evaluate

PAPER = {"prediction_f1": 0.917, "detection_f1": 0.959, "env_f1": 1.000}


def generate_command(manifest: dict[str, Any], out: str) -> str:
    """The ``tamp generate`` command line that recreates a dataset from its manifest."""
    c = manifest["config"]
    parts = [
        "tamp generate", f"--domain {c['domain']}", f"--episodes {manifest['episodes']}", f"--steps {c['steps']}",
        f"--seed {manifest['seed']}", f"--shard-size {manifest['shard_size']}", "--workers 2",
    ]
    if c["skills"] != ["push", "pick_place"]:
        parts.append(f"--skills {','.join(c['skills'])}")
    if c["viewpoint"] != "train":
        parts.append(f"--viewpoint {c['viewpoint']}")
    if c["shapes"] != "cuboid":
        parts.append(f"--shapes {c['shapes']}")
    if c["table_shapes"] != ["rect"]:
        parts.append(f"--table-shapes {','.join(c['table_shapes'])}")
    if c["n_boards"] != 2:
        parts.append(f"--boards {c['n_boards']}")
    if c["varied_boards"]:
        parts.append("--varied-boards")
    if (c["image_width"], c["image_height"]) != (320, 240):
        parts.append(f"--image {c['image_width']}x{c['image_height']}")
    if c["points_per_segment"] != 128:
        parts.append(f"--points {c['points_per_segment']}")
    if c["min_points"] != 20:
        parts.append(f"--min-points {c['min_points']}")
    if not c["carry_out_of_view"]:
        parts.append("--no-carry")
    if c.get("objects"):
        parts.append(f"--objects {c['objects'][0]}-{c['objects'][1]}")
    if c.get("arm_actions"):
        parts.append("--arm-actions")
    for skill, options in sorted(c.get("sample_options", {}).items()):
        parts += [f"--sample-option {skill}.{key}={value:g}" for key, value in sorted(options.items())]
    parts.append(f"--out {out}")
    return " ".join(parts)


def shown_path(path: str) -> str:
    """A path recorded in a run as a model card shows it: a dataset under ``data/`` (also where ``data`` is a link to
    another disk) as ``data/NAME``, anything else under the working folder relative to it, other paths as recorded.
    The runs record the paths they were given, and an absolute one names one machine's disks."""
    p = Path(path)
    if not p.is_absolute():
        return path
    for root, prefix in ((Path("data").resolve(), Path("data")), (Path.cwd().resolve(), Path("."))):
        try:
            return str(prefix / p.resolve().relative_to(root))
        except ValueError:
            continue
    return path


def train_command(cfg: TrainConfig, out: str, init: str | None = None) -> str:
    parts = ["tamp train", "--data " + " ".join(shown_path(d) for d in cfg.data), f"--model {cfg.model}", f"--epochs {cfg.epochs}",
             f"--batch-size {cfg.batch_size}", f"--lr {cfg.lr:g}", f"--lr-schedule {cfg.lr_schedule}", f"--seed {cfg.seed}"]
    if cfg.val_fraction != 0.1:
        parts.append(f"--val-fraction {cfg.val_fraction:g}")
    if cfg.latent_weight == 0:
        parts.append("--no-latent-loss")
    if cfg.pose_loss:
        parts.append("--pose-loss")
    parts += [f"--set {k}={json.dumps(v)}" for k, v in cfg.model_overrides.items()]
    if cfg.init:
        parts.append(f"--init {init or cfg.init}")
    if getattr(cfg, "add_skill", None):
        parts.append(f"--add-skill {cfg.add_skill}")
    parts.append(f"--out {out}")
    return " ".join(parts)


SHIP_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def check_destination(name: str, dest_root: str | Path = "checkpoints", force: bool = False) -> Path:
    """``dest_root/name`` if shipping there is safe: a plain name, and no checkpoint replaced without ``force``."""
    if not SHIP_NAME.fullmatch(name) or ".." in name:
        raise ValueError(f"--name {name[:40]!r}: a shipped name is letters, digits, '.', '_' or '-' (no path separators or '..')")
    root = Path(dest_root)
    if root.exists() and not root.is_dir():
        raise ValueError(f"--dest {root}: is a file, not a folder")
    dest = root / name
    if dest.exists() and not dest.is_dir():
        raise ValueError(f"{dest}: exists and is not a checkpoint folder; move it away first")
    if dest.exists() and not force:
        raise ValueError(f"{dest}: a checkpoint of that name exists; pass --force to replace it")
    return dest


def ship(run: str | Path, name: str, test: list[str], dest_root: str | Path = "checkpoints", which: str = "best", notes: str = "",
         force: bool = False) -> dict[str, Any]:
    """Copy ``run/which`` to ``dest_root/name``, evaluate it on ``test`` and write MODEL_CARD.md.

    The new folder is written beside the destination under a temporary name
    and swapped in by renames, so a failure leaves the old checkpoint (if any)
    as it was; an existing one is replaced only with ``force``.
    """
    dest = check_destination(name, dest_root, force)
    run = Path(run)
    src = run / which
    meta = read_config(src)
    cfg = _config(json.loads(read_text(run / "train_config.json", "training config")))
    model, _ = load_checkpoint(src)
    data = load_sequences(test, skills=model.config.skills, max_segments=model.config.max_segments)
    metrics = evaluate(model, data)
    tmp = temporary_folder(dest)
    try:
        shutil.copy2(src / WEIGHTS, tmp / WEIGHTS)
        meta["test_metrics"] = metrics
        meta["test_data"] = [str(t) for t in test]
        (tmp / CONFIG).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        size_mb = (tmp / WEIGHTS).stat().st_size / 1e6
        (tmp / "MODEL_CARD.md").write_text(model_card(name, run, meta, cfg, metrics, test, size_mb, notes))
        replace_folder(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)  # our own temporary folder, never the user's
        raise
    return metrics


def init_chain(meta: dict[str, Any]) -> list[dict[str, Any]]:
    """The checkpoints a fine-tuned run started from, oldest first (empty for a run trained from scratch)."""
    chain, i = [], meta.get("init")
    while i:
        chain.append(i)
        i = i.get("init")
    return chain[::-1]


def _config(saved: dict[str, Any]) -> TrainConfig:
    saved = dict(saved)
    saved.setdefault("lr_schedule", "constant")  # runs from before learning-rate schedules used a constant rate
    return TrainConfig(**saved)


def model_card(name: str, run: Path, meta: dict[str, Any], cfg: TrainConfig, metrics: dict[str, Any], test: list[str], size_mb: float,
               notes: str = "") -> str:
    """The MODEL_CARD.md text: results on the test data, how it was trained, and the commands that reproduce it."""
    lines = _card_results(name, meta["model"], metrics, test, size_mb) + _card_training(name, meta, cfg) + _card_reproduce(name, run, meta, cfg, test)
    if notes:
        lines += ["## Notes", "", notes.strip(), ""]
    return "\n".join(lines)


def _card_results(name: str, m: dict[str, Any], metrics: dict[str, Any], test: list[str], size_mb: float) -> list[str]:
    lines = [
        f"# {name}",
        "",
        f"Model `{m['model']}` for the relation vocabulary `{' '.join(m['relations'])}` and skills "
        f"{', '.join(f'`{s}`' for s in m['skills'])}; weights `{WEIGHTS}` ({size_mb:.1f} MB), config `{CONFIG}`.",
        f"Load with `tamp eval --checkpoint {name} ...` or `tamp.training.checkpoint.load_checkpoint('{name}')`.",
        "",
        "## Results on held-out test data",
        "",
        f"Test data ({metrics['transitions']} transitions, generated with a seed never used for training): "
        + ", ".join(f"`{t}`" for t in test),
        "",
        "| metric | this model | paper (eRDTransformer) |",
        "| --- | ---: | ---: |",
    ]
    for key, label in (("prediction_f1", "prediction F1"), ("detection_f1", "detection F1"), ("env_f1", "env detection F1")):
        v = metrics[key]
        lines.append(f"| {label} | {'n/a' if v is None else f'{v:.3f}'} | {PAPER[key]:.3f} |")
    targets = {"prediction_f1": 0.92, "detection_f1": 0.96, "env_f1": 0.99}
    verdict = [f"{k.replace('_f1', '')} {'meets' if (metrics[k] or 0) >= t else 'falls short of'} >= {t:.2f}" for k, t in targets.items()]
    lines += ["", "Against the project's targets: " + "; ".join(verdict) + "."]
    lines += ["", "Per relation (prediction / detection):", "", "| relation | prediction F1 | detection F1 |", "| --- | ---: | ---: |"]
    for rel, v in metrics["per_relation"].items():
        lines.append(f"| {rel} | {v['prediction']:.3f} | {v['detection']:.3f} |")
    return lines + [
        "",
        "F1 pools every (ordered pair, relation) decision at threshold 0.5; env detection F1 takes the fixed",
        "(environment) segments as the positive class. Definitions: `tamp/training/metrics.py`.",
        "",
    ]


def _card_training(name: str, meta: dict[str, Any], cfg: TrainConfig) -> list[str]:
    m = meta["model"]

    def source(path: str) -> str:  # the checkpoint this one replaces is named so, not by the folder it now holds
        shown = shown_path(path)
        return f"the previous `{name}`" if shown == f"checkpoints/{name}" else f"`{shown}`"

    return [
        "## Training",
        "",
        "- data: " + "; ".join(f"`{shown_path(d['path'])}` ({d['domain']}, {d['episodes']} episodes, {d['transitions']} transitions, seed {d['seed']})" for d in meta["data"]),
        f"- epochs: {meta['epoch']} of {cfg.epochs} (the checkpoint with the best validation score), batch size {cfg.batch_size}, Adam lr {cfg.lr:g}, seed {cfg.seed}, validation split {cfg.val_fraction:g} of episodes",
        f"- training time: {meta['training_time_s'] / 60:.1f} min on {meta['hardware']} (world size {meta.get('world_size', 1)})",
        *[f"- fine-tuned from {source(i['checkpoint'])} (code version {i.get('code_version', '?')}), itself trained {i.get('epoch', '?')} epochs on "
          + ", ".join(f"`{shown_path(d['path'])}`" for d in i.get("data", [])) + f" in {i.get('training_time_s', 0) / 60:.1f} min"
          for i in reversed(init_chain(meta))],
        "- hyperparameters: " + ", ".join(f"{k}={v}" for k, v in sorted(m.items()) if k not in ("relations", "skills", "model")),
        f"- code version: {meta['code_version']}",
        "",
    ]


def _card_reproduce(name: str, run: Path, meta: dict[str, Any], cfg: TrainConfig, test: list[str]) -> list[str]:
    lines = ["## Reproduce", "", "```"]
    chain = init_chain(meta)
    seen: set[str] = set()
    for d in [d for i in chain for d in i.get("data", [])] + meta["data"]:
        path = shown_path(d["path"])
        if path in seen:
            continue
        seen.add(path)
        if (Path(d["path"]) / MANIFEST).exists() or d in meta["data"]:
            lines.append(generate_command(load_manifest(Path(d["path"])), path))
        else:  # the initial weights' data need not be on the machine that ships the fine-tuned model
            lines.append(f"# {path}: {d['domain']}, {d['episodes']} episodes, seed {d['seed']} (its manifest is not on this machine)")
    for t in test:
        lines.append(generate_command(load_manifest(Path(t)), shown_path(t)))
    prev = None
    for k, i in enumerate(chain):
        init_run = f"runs/{name}-init{k + 1}" if len(chain) > 1 else f"runs/{name}-init"
        lines.append(train_command(_config(i["train"]), init_run, init=prev))
        prev = f"{init_run}/best"
    lines.append(train_command(cfg, str(run), init=prev))
    lines.append(f"tamp ship {run} --name {name} --test {' '.join(test)}")
    lines.append(f"tamp eval --checkpoint {name} --data {' '.join(test)}")
    return lines + ["```", ""]
