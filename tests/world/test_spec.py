"""Tests of `tamp.world.spec` (tamp/world/spec.py)."""

import numpy as np
import pytest

from tamp.world.sampling import sample_scene
from tamp.world.spec import SceneSpec


def test_scene_spec_roundtrip_and_validation():
    spec = sample_scene("shelf", np.random.default_rng(0))
    again = SceneSpec.from_dict(spec.to_dict())
    assert again.to_dict() == spec.to_dict()
    d = spec.to_dict()
    d["bodies"][1]["name"] = d["bodies"][0]["name"]
    with pytest.raises(ValueError, match="duplicate body names"):
        SceneSpec.from_dict(d)
    d = spec.to_dict()
    d["bodies"][0]["kind"] = "sofa"
    with pytest.raises(ValueError, match="kind 'sofa'"):
        SceneSpec.from_dict(d)

