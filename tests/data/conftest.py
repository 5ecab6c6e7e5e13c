"""Fixtures of the tests of tamp.data."""

import pytest

from tamp.data.episode import GenerationConfig
from tamp.data.generate import generate


@pytest.fixture(scope="module")
def table_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("d") / "table"
    cfg = GenerationConfig(domain="table", steps=2)
    manifest = generate(cfg, out, episodes=6, seed=11, workers=1, shard_size=2)
    return out, manifest
