"""Tests of `tamp.training.metrics` (tamp/training/metrics.py): F1 counted by hand on small cases."""

import pytest
import torch

from tamp.training.metrics import F1Accumulator, f1


def test_f1_of_counts():
    assert f1(0, 0, 0) == 1.0  # nothing to find, nothing claimed
    assert f1(0, 3, 0) == 0.0 and f1(0, 0, 3) == 0.0
    assert f1(3, 1, 2) == pytest.approx(6 / 9)  # 2 tp / (2 tp + fp + fn)
    assert f1(5, 0, 0) == 1.0


def _pairs(n):
    valid = ~torch.eye(n, dtype=torch.bool)  # ordered pairs of distinct segments
    return valid


def test_accumulator_counts_only_valid_pairs_per_relation_and_pools_batches():
    rel = ("left", "contact")
    acc = F1Accumulator(rel)
    # 3 segments, 2 relations; the diagonal (i, i) is never counted
    truth = torch.zeros(3, 3, 2, dtype=torch.uint8)
    logits = torch.full((3, 3, 2), -1.0)
    truth[0, 1, 0] = truth[0, 2, 0] = 1  # left: two true pairs
    logits[0, 1, 0] = logits[1, 0, 0] = 1.0  # left claimed for (0,1) [tp] and (1,0) [fp]; (0,2) missed [fn]
    truth[1, 2, 1] = 1
    logits[1, 2, 1] = 2.0  # contact: one tp
    logits[2, 2, 1] = 5.0  # on the diagonal: ignored
    acc.add(logits, truth, _pairs(3))
    assert acc.tp.tolist() == [1, 1] and acc.fp.tolist() == [1, 0] and acc.fn.tolist() == [1, 0]
    assert acc.per_relation() == {"left": pytest.approx(0.5), "contact": 1.0}
    assert acc.micro() == pytest.approx(2 * 2 / (2 * 2 + 1 + 1))  # pooled: tp 2, fp 1, fn 1
    assert acc.macro() == pytest.approx(0.75)
    # a second batch adds to the counts: a false negative of contact
    t2 = torch.zeros(1, 2, 2, 2, dtype=torch.uint8)
    t2[0, 0, 1, 1] = 1
    acc.add(torch.full((1, 2, 2, 2), -1.0), t2, _pairs(2)[None])
    assert acc.tp.tolist() == [1, 1] and acc.fn.tolist() == [1, 1]
    assert acc.per_relation()["contact"] == pytest.approx(2 / 3)
    assert acc.micro() == pytest.approx(4 / 7)


def test_logit_zero_is_not_a_claim():
    acc = F1Accumulator(("left",))
    truth = torch.zeros(2, 2, 1, dtype=torch.uint8)
    acc.add(torch.zeros(2, 2, 1), truth, _pairs(2))  # p = 0.5 exactly: below the threshold's strict ">"
    assert acc.fp.tolist() == [0] and acc.micro() == 1.0


def test_a_mask_per_decision_counts_each_relation_on_its_own_and_the_error_rate_counts_true_negatives():
    acc = F1Accumulator(("left", "contact"))
    truth = torch.zeros(2, 2, 2, dtype=torch.uint8)
    logits = torch.full((2, 2, 2), -1.0)
    truth[0, 1, 0] = 1
    logits[0, 1, 0] = logits[0, 1, 1] = logits[1, 0, 1] = 1.0  # left: tp; contact: two fp
    valid = torch.zeros(2, 2, 2, dtype=torch.bool)
    valid[0, 1, 0] = valid[0, 1, 1] = valid[1, 0, 0] = True  # (1, 0)'s contact claim is not counted
    acc.add(logits, truth, valid)
    assert acc.tp.tolist() == [1, 0] and acc.fp.tolist() == [0, 1] and acc.fn.tolist() == [0, 0]
    assert acc.decisions.tolist() == [2, 1]
    assert acc.error_rate() == pytest.approx(1 / 3)
    assert F1Accumulator(("left",)).error_rate() != F1Accumulator(("left",)).error_rate()  # NaN: nothing decided
