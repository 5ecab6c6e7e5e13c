"""Tests of `tamp.skills._stacking` (skills/_stacking.py) through `PickPlace.repair`."""

from __future__ import annotations

import numpy as np
import pytest

from tamp.geometry import inside_depth
from tamp.perception.observation import Geometry
from tamp.skills._stacking import STEADY_DEPTH, resting, stack_above, stack_below
from tamp.skills.pick_place import PickPlace

H = 0.05  # the blocks' size (m)


def _scene(lean: float) -> Geometry:
    """A table (top 0.6); block a on it at x 0.6; block b on a, ``lean`` along +x; a lone block c; the target."""
    centres = {"a": (0.60, 0.0, 0.6), "b": (0.60 + lean, 0.0, 0.6 + H), "c": (0.80, 0.2, 0.6), "target": (0.40, -0.2, 0.6)}
    lo = [[0.3, -0.3, 0.0]] + [[x - H / 2, y - H / 2, z] for x, y, z in centres.values()]
    hi = [[1.0, 0.3, 0.6]] + [[x + H / 2, y + H / 2, z + H] for x, y, z in centres.values()]
    return Geometry(["table", *centres], np.array(lo), np.array(hi), movable=np.array([False, True, True, True, True]))


def test_the_stack_under_and_over_a_block():
    geo = _scene(0.012)
    mov, rest = geo.movable_mask(), resting(geo)
    assert stack_below(rest, 2, mov) == [1]  # b rests on a, a on the table (a fixture: not part of the stack)
    assert stack_below(rest, 1, mov) == [] and stack_above(rest, 1, set()) == [2] and stack_above(rest, 2, set()) == []


def test_a_placement_leaning_a_stack_out_moves_back_and_one_that_does_not_stays():
    geo = _scene(0.012)
    theta = np.array([[0.622, 0.0, 0.8, 0.0],    # 1 cm past b's centre, the way b leans: over a, b and it lean 1.7 cm
                      [0.602, 0.0, 0.8, 0.0],    # 1 cm the other way: over a they lean 0.7 cm
                      [0.81, 0.2, 0.8, 0.0],     # 1 cm off the lone block's centre
                      [0.45, 0.1, 0.65, 0.0]])   # on the table, nowhere near a stack
    out = PickPlace().repair(geo, 4, theta)
    a = geo.top_outline(1)
    need = STEADY_DEPTH * H / 2
    com = (out[0, :2] + np.array([0.612, 0.0])) / 2  # the placed block and b over a, equal volumes
    assert inside_depth(com[None], a)[0] >= need - 1e-9
    assert 0.612 <= out[0, 0] < 0.622 and out[0, 1] == pytest.approx(0.0)  # towards b's centre, no further than needed
    assert out[0, 2] == pytest.approx(0.6 + 2 * H + H / 2 + 0.005)  # still on b
    assert out[1:, :2] == pytest.approx(theta[1:, :2])  # every other placement as it was
    # without the rule (as before it), the first placement passed: 1.5 cm inside b, more than the edge margin
    assert inside_depth(theta[:1, :2], geo.top_outline(2))[0] > 0.5 * H / 2
