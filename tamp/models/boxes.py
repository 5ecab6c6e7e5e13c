"""Boxes and the relation rules, for a model that decodes relations with the rules' own arithmetic.

Six of the eight relations are rules on view-frame boxes (``tamp.relations``): ``behind(a, b)`` holds when a's
centre lies past b's far face, within a 45-degree wedge, and a does not reach back past b's centre. A relation head
that reads two pooled latent vectors has to learn that arithmetic, and near the rule's boundary it does not: on the
shelf's held-out data the shipped model's detection F1 for ``left`` (0.97) is below what the rule gives on the boxes
of the points as seen (0.98), and for ``behind`` (0.93) hardly above it (0.92), those boxes being shallower than the
objects (the far face is never seen; ``benchmarks/box_rules.py``, docs/results.md). A model built with
``box_rules=True`` therefore has a box head, which predicts each segment's whole box (trained on the ground truth's
boxes, so it learns what the camera did not see), and adds to every relation logit a small MLP's correction from
the rules' signed margins on those boxes, the six directional ones and the boxes' gap for ``contact``. The
correction's last layer starts at zero, so that a checkpoint without it decodes as before until trained.

Shapes: ``lo``, ``hi`` (..., 3) network-frame box corners (m); margins (..., 7) in the order of ``RULES``.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

from tamp.relations import CONTACT_DISTANCE, DEFAULT_THETA

RULES: tuple[str, ...] = ("left", "right", "behind", "in-front", "above", "below", "contact")
MIN_SIZE = 1e-3  # m: the smallest side a predicted box has
SCALES = (0.01, 0.05)  # m: each margin enters the correction as tanh(margin / scale) at these scales


def head_boxes(out: Tensor) -> tuple[Tensor, Tensor]:
    """Box head output (..., 6): centre and pre-softplus size -> (lo, hi) (..., 3)."""
    centre, size = out[..., :3], F.softplus(out[..., 3:]) + MIN_SIZE
    return centre - 0.5 * size, centre + 0.5 * size


def _directional(lo_a: Tensor, hi_a: Tensor, lo_b: Tensor, hi_b: Tensor, axis: int, sign: int, tan_t: float) -> Tensor:
    """(...,) signed slack of subject a against reference b along ``axis`` (the slack of ``tamp.relations``' rule)."""
    ca, cb = 0.5 * (lo_a + hi_a), 0.5 * (lo_b + hi_b)
    if sign < 0:
        gap, clear = lo_b[..., axis] - ca[..., axis], cb[..., axis] - hi_a[..., axis]
    else:
        gap, clear = ca[..., axis] - hi_b[..., axis], lo_a[..., axis] - cb[..., axis]
    slack = torch.minimum(gap, clear)
    for other in range(3):
        if other != axis:
            outside = torch.clamp_min(torch.maximum(lo_b[..., other] - ca[..., other], ca[..., other] - hi_b[..., other]), 0.0)
            slack = torch.minimum(slack, gap * tan_t - outside)
    return slack


def rule_margins(lo_a: Tensor, hi_a: Tensor, lo_b: Tensor, hi_b: Tensor, theta: float = DEFAULT_THETA) -> Tensor:
    """(..., 7) signed margins (m) of the pairs (a, b), positive where the rule holds, in the order of ``RULES``.

    The directional ones are exact for boxes (``tamp.relations.rule_margins`` on the same boxes agrees);
    ``contact`` is ``CONTACT_DISTANCE`` minus the distance between the two boxes."""
    tan_t = math.tan(theta)
    out = []
    for axis in range(3):
        sign = -1 if axis == 0 else +1  # left is the -x side, behind the +y side, above the +z side
        out.append(_directional(lo_a, hi_a, lo_b, hi_b, axis, sign, tan_t))
        out.append(_directional(lo_b, hi_b, lo_a, hi_a, axis, sign, tan_t))  # the converse
    sep = torch.clamp_min(torch.maximum(lo_a - hi_b, lo_b - hi_a), 0.0)
    out.append(CONTACT_DISTANCE - (sep.square().sum(-1) + 1e-12).sqrt())
    return torch.stack(out, dim=-1)


def margin_features(margins: Tensor) -> Tensor:
    """(..., 7) margins (m) -> (..., 7 * len(SCALES)) features, each margin squashed at every scale."""
    return torch.cat([torch.tanh(margins / s) for s in SCALES], dim=-1)
