"""Relation rules on hand-built boxes: each relation, touching, rotated, stacked, out of view."""

import numpy as np
import pytest

from conftest import cuboid, make_world
from support.relations import boxes
from tamp.relations import RELATION_INDEX, RELATIONS, compute_relations, rule_margins


def rel(b, name, i, j, contact=None):
    n = b.n
    r = compute_relations(b, np.zeros((n, n), bool) if contact is None else contact)
    return bool(r[i, j, RELATION_INDEX[name]])


def test_vocabulary_order():
    assert RELATIONS == ("left", "right", "behind", "in-front", "above", "below", "contact", "boundary")


def test_left_right_side_by_side():
    b = boxes(((0.0, 0, 0.05), (0.05, 0.05, 0.1)), ((0.2, 0, 0.05), (0.05, 0.05, 0.1)))
    assert rel(b, "left", 0, 1) and rel(b, "right", 1, 0)
    assert not rel(b, "left", 1, 0) and not rel(b, "right", 0, 1)
    assert not rel(b, "above", 0, 1) and not rel(b, "behind", 0, 1) and not rel(b, "in-front", 0, 1)


def test_behind_in_front_by_depth():
    b = boxes(((0, 0.5, 0.05), (0.05, 0.05, 0.1)), ((0, 0.2, 0.05), (0.05, 0.05, 0.1)))
    assert rel(b, "behind", 0, 1) and rel(b, "in-front", 1, 0)
    assert not rel(b, "left", 0, 1) and not rel(b, "right", 0, 1)


def test_wedge_rejects_far_diagonal():
    # 0.2 m to the left but 0.5 m deeper: outside the 45 degree wedge, so not left, but behind.
    b = boxes(((0.0, 0.6, 0.05), (0.05, 0.05, 0.1)), ((0.2, 0.0, 0.05), (0.05, 0.05, 0.1)))
    assert not rel(b, "left", 0, 1)
    assert rel(b, "behind", 0, 1)


def test_touching_side_by_side_is_left_and_not_overlapping():
    b = boxes(((0.0, 0, 0.05), (0.1, 0.1, 0.1)), ((0.1, 0, 0.05), (0.1, 0.1, 0.1)))  # faces touch at x=0.05
    assert rel(b, "left", 0, 1)
    # a box reaching past the other's centre is not left of it
    c = boxes(((0.0, 0, 0.05), (0.3, 0.1, 0.1)), ((0.12, 0, 0.05), (0.05, 0.1, 0.1)))
    assert not rel(c, "left", 0, 1)


def test_stacked_above_below_and_table():
    table = ((0.0, 0.0, 0.35), (0.8, 0.6, 0.7))
    bottom = ((0.0, 0.0, 0.75), (0.1, 0.1, 0.1))
    top = ((0.01, 0.0, 0.85), (0.08, 0.08, 0.1))
    b = boxes(table, bottom, top)
    assert rel(b, "above", 1, 0) and rel(b, "below", 0, 1)
    assert rel(b, "above", 2, 1) and rel(b, "below", 1, 2)
    assert rel(b, "above", 2, 0)
    assert not rel(b, "above", 1, 2) and not rel(b, "left", 2, 1)


def test_tall_neighbour_is_not_above():
    b = boxes(((0.0, 0, 0.10), (0.05, 0.05, 0.2)), ((0.06, 0, 0.02), (0.04, 0.04, 0.04)))
    assert not rel(b, "above", 0, 1)


def test_converse_pairs_agree():
    rng = np.random.default_rng(1)
    c = rng.uniform(-0.5, 0.5, size=(7, 3))
    s = rng.uniform(0.03, 0.3, size=(7, 3))
    b = boxes(*zip(c, s))
    r = compute_relations(b, np.zeros((7, 7), bool))
    for a, o in (("left", "right"), ("behind", "in-front"), ("above", "below")):
        assert np.array_equal(r[..., RELATION_INDEX[a]], r[..., RELATION_INDEX[o]].T)
    assert not r[np.arange(7), np.arange(7)].any()


def test_boundary_near_edge_of_large_support_only():
    table = ((0.0, 0.0, 0.35), (0.8, 0.6, 0.7))
    near = ((0.35, 0.0, 0.75), (0.05, 0.05, 0.1))  # 5 cm from the right edge
    middle = ((0.0, 0.0, 0.75), (0.05, 0.05, 0.1))  # 30 cm from every edge
    b = boxes(table, near, middle)
    assert rel(b, "boundary", 1, 0)
    assert not rel(b, "boundary", 2, 0)
    # the same geometry on a support narrower than 20 cm: never boundary
    small = boxes(((0.0, 0.0, 0.35), (0.18, 0.6, 0.7)), ((0.05, 0.0, 0.75), (0.05, 0.05, 0.1)))
    assert rel(small, "above", 1, 0) and not rel(small, "boundary", 1, 0)


def test_boundary_needs_above():
    table = ((0.0, 0.0, 0.35), (0.8, 0.6, 0.7))
    beside = ((0.45, 0.0, 0.05), (0.05, 0.05, 0.1))  # on the floor next to the table edge
    b = boxes(table, beside)
    assert not rel(b, "boundary", 1, 0)


def test_contact_matrix_shape_checked():
    b = boxes(((0, 0, 0), (0.1, 0.1, 0.1)), ((1, 0, 0), (0.1, 0.1, 0.1)))
    with pytest.raises(ValueError, match="contact matrix"):
        compute_relations(b, np.zeros((3, 3), bool))


def test_physics_contact_touching_vs_apart():
    w = make_world([
        cuboid("a", (0.5, 0.0, 0.025), (0.05, 0.05, 0.05)),
        cuboid("b", (0.55, 0.0, 0.025), (0.05, 0.05, 0.05)),  # touching a
        cuboid("c", (0.65, 0.0, 0.025), (0.05, 0.05, 0.05)),  # 5 cm from b
    ])
    try:
        r = w.relations()
        k = RELATION_INDEX["contact"]
        assert r[0, 1, k] and r[1, 0, k]
        assert not r[1, 2, k] and not r[0, 2, k]
    finally:
        w.close()


def test_rotated_box_uses_corner_extent():
    # The camera looks along world +x, so view-frame x (right) is world -y and depth is world +x.
    # b is 20 cm long. Unrotated it is 4 cm wide on screen and a (8 cm to its left) is left of it;
    # turned 90 degrees it spans 20 cm on screen, a is no longer beside it but in front of it.
    a = cuboid("a", (0.4, 0.08, 0.025), (0.04, 0.04, 0.05))
    for yaw, width, left, in_front in ((0.0, 0.04, True, False), (np.pi / 2, 0.2, False, True)):
        b = cuboid("b", (0.5, 0.0, 0.025), (0.2, 0.04, 0.05), yaw=yaw)
        w = make_world([a, b])
        try:
            bx = w.segment_boxes()
            assert bx.hi[1, 0] - bx.lo[1, 0] == pytest.approx(width, abs=1e-6)
            r = w.relations()
            assert bool(r[0, 1, RELATION_INDEX["left"]]) is left
            assert bool(r[0, 1, RELATION_INDEX["in-front"]]) is in_front
        finally:
            w.close()


def test_relations_hold_for_segments_out_of_view():
    # camera looks away from b: it is not visible, yet its ground-truth relations are defined from its box
    w = make_world(
        [cuboid("a", (0.5, 0.0, 0.025), (0.05, 0.05, 0.05)), cuboid("b", (0.5, 0.3, 0.025), (0.05, 0.05, 0.05))],
        eye=(0.5, -0.5, 0.3), target=(0.5, -2.0, 0.3),
    )
    try:
        frame = w.render()
        assert not np.any(frame.seg == w.segments[1].body_id)
        r = w.relations()
        # looking towards -y, view-frame x (right) is world -x and depth is -y: b (at +y) is nearer
        assert r[1, 0, RELATION_INDEX["in-front"]] and r[0, 1, RELATION_INDEX["behind"]]
    finally:
        w.close()



def test_rule_margins_are_positive_exactly_where_a_directional_relation_holds():
    rng = np.random.default_rng(7)
    for _ in range(20):
        c = rng.uniform(-0.4, 0.4, size=(6, 3))
        s = rng.uniform(0.03, 0.3, size=(6, 3))
        b = boxes(*zip(c, s))
        r = compute_relations(b, np.zeros((6, 6), bool))
        m = rule_margins(b.lo, b.hi)
        off = ~np.eye(6, dtype=bool)
        for name in ("left", "right", "behind", "in-front", "above", "below"):
            k = RELATION_INDEX[name]
            assert np.array_equal(m[..., k][off] > 0, r[..., k][off]), name
        assert np.isnan(m[..., RELATION_INDEX["boundary"]]).all() and np.isnan(m[np.arange(6), np.arange(6)]).all()


def test_rule_margin_measures_the_distance_to_the_decision_boundary():
    # two blocks 3 cm apart side by side: left holds by 5.5 cm, the gap from the first one's centre to the second's
    # face (and from its face to the second's centre); a block resting on the first is in contact by the rule's 2 mm
    b = boxes(((0.0, 0, 0.05), (0.05, 0.05, 0.1)), ((0.08, 0, 0.05), (0.05, 0.05, 0.1)), ((0.0, 0, 0.125), (0.05, 0.05, 0.05)))
    m = rule_margins(b.lo, b.hi)
    assert m[0, 1, RELATION_INDEX["left"]] == pytest.approx(0.055)
    assert m[1, 0, RELATION_INDEX["right"]] == pytest.approx(0.055)
    assert m[0, 1, RELATION_INDEX["contact"]] == pytest.approx(0.002 - 0.03)
    assert m[2, 0, RELATION_INDEX["contact"]] == pytest.approx(0.002)
    assert m[2, 0, RELATION_INDEX["above"]] > 0 > m[0, 2, RELATION_INDEX["above"]]
