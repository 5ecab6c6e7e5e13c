"""Tests of `tamp.world.sim` (tamp/world/sim.py)."""

import numpy as np
import pytest

from conftest import cuboid, make_world
from tamp.world.sampling import sample_scene
from tamp.world.sim import SimulationFault, World


def test_interpenetration_detected():
    w = make_world([cuboid("a", (0.5, 0.0, 0.05), (0.1, 0.1, 0.1)), cuboid("b", (0.53, 0.0, 0.05), (0.1, 0.1, 0.1))])
    try:
        pen = w.penetrations()
        assert pen and {pen[0][0], pen[0][1]} == {"a", "b"}
    finally:
        w.close()


def test_leaving_workspace_is_a_fault():
    import pybullet as p

    w = make_world([cuboid("a", (0.5, 0.0, 0.025), (0.05, 0.05, 0.05))])
    try:
        w.check_workspace()
        p.resetBasePositionAndOrientation(w.segments[0].body_id, [9.0, 0.0, 0.025], [0, 0, 0, 1], physicsClientId=w.client)
        with pytest.raises(SimulationFault) as exc:
            w.check_workspace()
        assert exc.value.reason == "left_workspace"
    finally:
        w.close()


def test_gui_without_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    spec = sample_scene("table", np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="needs a display"):
        World(spec, gui=True)

