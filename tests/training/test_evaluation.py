"""Tests of `tamp.training.evaluation` (tamp/training/evaluation.py)."""

from tamp.training.checkpoint import load_checkpoint
from tamp.training.data import load_sequences
from tamp.training.evaluation import breakdown, evaluate, prediction_breakdown


def test_the_breakdown_splits_the_detection_pairs_without_losing_any(tiny_table, tiny_checkpoint):
    model, _ = load_checkpoint(tiny_checkpoint)
    data = load_sequences([str(tiny_table)], skills=model.config.skills, max_segments=model.config.max_segments)
    groups = breakdown(model, data)
    seen, hidden = groups["pairs both seen"], groups["pairs with a hidden segment"]
    sizes = [g for name, g in groups.items() if name.startswith("scenes of")]
    assert sizes and sum(g["pairs"] for g in sizes) == seen["pairs"] + hidden["pairs"]  # every positive pair in one size group
    few = groups["pairs both seen, one with few points"]
    assert 0 < few["pairs"] < seen["pairs"]  # small blocks are seen by fewer than 128 points, the table by more
    all_pairs = evaluate(model, data)
    assert 0.0 <= seen["f1"] <= 1.0 and set(seen["per_relation"]) == set(all_pairs["per_relation"])


def test_the_breakdown_bands_by_rule_margin_partition_the_decisions_of_pairs_both_seen(tiny_table, tiny_checkpoint):
    model, _ = load_checkpoint(tiny_checkpoint)
    data = load_sequences([str(tiny_table)], skills=model.config.skills, max_segments=model.config.max_segments)
    assert data.boxes is not None and data.boxes.shape[:3] == data.points.shape[:3]
    groups = breakdown(model, data)
    bands = [g for name, g in groups.items() if "from the rule's boundary" in name]
    assert len(bands) == 4
    seen = groups["pairs both seen"]
    # every decision of a pair both seen falls in one band, except boundary's (no margin): 7 of the 8 relations
    assert sum(g["decisions"] for g in bands) == seen["decisions"] * 7 // 8
    assert all(0.0 <= g["error_rate"] <= 1.0 for g in bands if g["decisions"])
    assert "pairs of a stacked object and a fixture" in groups


def test_the_prediction_breakdown_splits_the_predicted_pairs_by_the_moved_object_and_by_skill(tiny_table, tiny_checkpoint):
    model, _ = load_checkpoint(tiny_checkpoint)
    data = load_sequences([str(tiny_table)], skills=model.config.skills, max_segments=model.config.max_segments)
    groups = prediction_breakdown(model, data)
    whole = evaluate(model, data)
    moved, others = groups["pairs with the moved object"], groups["other pairs"]
    total = moved["decisions"] + others["decisions"]
    pairs = moved["pairs"] + others["pairs"]
    # the two groups split every predicted decision; so do the skills' groups
    assert total == sum(g["decisions"] for name, g in groups.items() if ":" in name)
    assert pairs == sum(g["pairs"] for name, g in groups.items() if ":" in name) > 0
    assert {name.split(":")[0] for name in groups if ":" in name} == set(model.config.skills)
    # the knock-ons are a part of the other pairs' decisions, and the reference decodes the same decisions
    assert groups["other pairs, the step changed the relation"]["decisions"] <= others["decisions"]
    assert groups["other pairs, no change predicted (the state before)"]["decisions"] == others["decisions"]
    assert min(moved["f1"], others["f1"]) <= whole["prediction_f1"] + 1e-9 <= max(moved["f1"], others["f1"]) + 2e-9
