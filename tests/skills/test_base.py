"""Tests of `tamp.skills.base` (skills/base.py)."""

import numpy as np
import pytest

from conftest import cuboid
from support.skills import table_world
from tamp.skills import get_skill
from tamp.world.sampling import sample_scene
from tamp.world.sim import World


def test_fixture_target_rejected():
    w = table_world([cuboid("block_0", (0.6, 0.0, 0.63), (0.06, 0.06, 0.06))])
    try:
        with pytest.raises(ValueError, match="'table' is not movable"):
            get_skill("push").execute(w, 0, np.array([0.5, 0.0, 0.0, 0.1]))
    finally:
        w.close()


def test_validate_names_bad_parameter():
    push = get_skill("push")
    with pytest.raises(ValueError, match="length=0.9 outside"):
        push.validate(np.array([0.5, 0.0, 0.0, 0.9]))
    with pytest.raises(ValueError, match="expected 4 parameters"):
        push.validate(np.zeros(3))


def test_encoding_is_bounded_and_periodic():
    push = get_skill("push")
    rng = np.random.default_rng(0)
    thetas = np.stack([push.uniform(rng) for _ in range(100)])
    enc = push.encode(thetas)
    assert enc.shape == (100, push.encoding_dim) == (100, 5)
    assert np.all(np.abs(enc) <= 1 + 1e-6)
    a, b = thetas[0].copy(), thetas[0].copy()
    a[2], b[2] = np.pi - 1e-9, -np.pi + 1e-9
    assert np.allclose(push.encode(a), push.encode(b), atol=1e-6)


def test_parameters_change_frame_like_geometry():
    pp = get_skill("pick_place")
    yaw = np.pi / 2
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    origin = np.array([1.0, 0.0, 0.5])
    th = np.array([1.5, 0.0, 0.7, 0.1])
    v = pp.to_frame(th, rot, origin)
    assert np.allclose(v[:3], rot @ (th[:3] - origin)) and v[3] == pytest.approx(0.1 + yaw)
    enc = pp.encode(v)
    assert enc.shape == (5,) and np.allclose(enc[:3], v[:3], atol=1e-6)  # positions stay in metres
    push = get_skill("push")
    pv = push.to_frame(np.array([0.5, 0.0, 3.0, 0.1]), rot, origin)
    assert pv[2] == pytest.approx(3.0 + yaw - 2 * np.pi) and pv[3] == 0.1


def test_samplers_stay_in_bounds(rng):
    spec = sample_scene("table", np.random.default_rng(1))
    with World(spec) as w:
        w.settle()
        for name in ("push", "pick_place"):
            sk = get_skill(name)
            lo, hi = sk.bounds()
            for _ in range(10):
                th = sk.sample(w, 1, rng)
                assert np.all(th >= lo - 1e-9) and np.all(th <= hi + 1e-9)

