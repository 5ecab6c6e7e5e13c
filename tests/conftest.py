import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

REPO_ROOT = Path(__file__).resolve().parent.parent  # the checkout: domains/, benchmarks/, examples/


def cuboid(name, pos, size, yaw=0.0, movable=True, mass=0.1):
    from tamp.geometry import yaw_quat
    from tamp.world.spec import BodySpec

    return BodySpec(name=name, kind="cuboid", movable=movable, position=tuple(pos), orientation=tuple(yaw_quat(yaw)), size=tuple(size), mass=mass)


def make_world(bodies, eye=(-0.6, 0.0, 1.2), target=(0.5, 0.0, 0.3)):
    """A World with the given bodies and a camera behind the robot looking +x."""
    from tamp.world.sim import World
    from tamp.world.spec import CameraSpec, SceneSpec

    spec = SceneSpec(domain="table", bodies=list(bodies), camera=CameraSpec(eye=eye, target=target))
    return World(spec)


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def tamp_exe() -> list[str]:
    exe = Path(sys.executable).with_name("tamp")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "tamp"]


def tamp(*args, timeout: float = 600, **kw) -> subprocess.CompletedProcess:
    """Run the ``tamp`` command in a subprocess, its output captured as text."""
    return subprocess.run(tamp_exe() + [str(a) for a in args], capture_output=True, text=True, timeout=timeout, **kw)


@pytest.fixture(scope="session")
def tiny_table(tmp_path_factory):
    """A small table dataset (6 episodes, 2 steps) shared by the training tests."""
    from tamp.data.episode import GenerationConfig
    from tamp.data.generate import generate

    out = tmp_path_factory.mktemp("tiny") / "table"
    generate(GenerationConfig(domain="table", steps=2), out, episodes=6, seed=21, workers=1, shard_size=3)
    return out


SMALL_ERDT = {"point_feature": 32, "id_dim": 32, "ffn": 64, "decoder_hidden": 64}


@pytest.fixture(scope="session")
def tiny_checkpoint(tiny_table, tmp_path_factory):
    """A small erdt trained for one epoch on tiny_table: exercises the planner's plumbing, not its skill."""
    from tamp.training.train import TrainConfig, train

    run = tmp_path_factory.mktemp("tinyrun") / "run"
    train(TrainConfig(data=[str(tiny_table)], model="erdt", epochs=1, batch_size=4, val_fraction=0.0,
                      model_overrides=dict(SMALL_ERDT)), run)
    return run / "last"
