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



@pytest.mark.parametrize("answer, needle", [(b"H", "no X server answers there"), (None, "does not answer")])
def test_a_stale_or_foreign_display_fails_at_once(monkeypatch, answer, needle):
    """A DISPLAY whose server is not an X server, or never answers, is refused within the check's timeout (pybullet's
    GUI would wait)."""
    import socket
    import threading
    import time

    from tamp.world.display import check_display

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)

    def serve():
        conn, _ = server.accept()
        if answer is not None:
            conn.sendall(answer)
        time.sleep(2.0)
        conn.close()

    threading.Thread(target=serve, daemon=True).start()
    monkeypatch.setenv("DISPLAY", f"127.0.0.1:{server.getsockname()[1] - 6000}")
    t0 = time.perf_counter()
    with pytest.raises(RuntimeError, match=needle):
        check_display(timeout_s=0.5)
    assert time.perf_counter() - t0 < 1.5
    server.close()


def test_a_reused_client_simulates_exactly_as_a_fresh_one():
    """Closed worlds hand their reset client to the next world; nothing of the old scene may leak into the new one."""
    import pybullet as p

    import tamp.world.sim as sim
    from tamp.data.episode import GenerationConfig, run_episode

    cfg = GenerationConfig(domain="table", steps=2)
    saved = sim.MAX_SPARE_CLIENTS
    try:
        sim.MAX_SPARE_CLIENTS = 0  # every world connects anew
        fresh = run_episode(cfg, 5, 0).record
        sim.MAX_SPARE_CLIENTS = 2
        w = make_world([cuboid("left_over", (0.4, 0.1, 0.3), (0.05, 0.05, 0.05))])
        p.setGravity(0, 0, -1.0, physicsClientId=w.client)
        w.step(10)
        client = w.client
        w.close()
        assert sim._SPARE_CLIENTS[-1] == client and p.getNumBodies(physicsClientId=client) == 0
        reused = run_episode(cfg, 5, 0).record
    finally:
        sim.MAX_SPARE_CLIENTS = saved
    for name in ("poses", "points_world", "relations", "n_visible"):
        assert np.array_equal(getattr(fresh, name), getattr(reused, name)), name
