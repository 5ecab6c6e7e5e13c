"""Tests of `tamp.skills.registry` (skills/registry.py)."""

import sys
import textwrap

import numpy as np
import pytest

from tamp.skills import Skill, available_skills, get_skill


def test_builtin_skills_registered_with_layouts():
    skills = available_skills(refresh=True)
    assert {"push", "pick_place"} <= set(skills)
    push = get_skill("push")
    assert [q.name for q in push.params] == ["height", "offset", "direction", "length"]
    assert [q.unit for q in push.params] == ["1", "m", "rad", "m"]
    lo, hi = push.bounds()
    assert np.all(lo < hi)
    d = get_skill("pick_place").describe()
    assert d["target"] == "movable" and [p["name"] for p in d["params"]] == ["x", "y", "z", "yaw"]


def test_unknown_skill_lists_known():
    with pytest.raises(KeyError, match="registered skills: .*pick_place.*push"):
        get_skill("juggle")


def test_plugin_skill_from_entry_point(tmp_path, monkeypatch):
    pkg = tmp_path / "nudge_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent('''
        import numpy as np
        from tamp.skills import Param, Skill, SkillOutcome

        class Nudge(Skill):
            name = "nudge"
            params = (Param("dx", "m", -0.05, 0.05),)

            def sample(self, world, target, rng):
                return self.uniform(rng)

            def execute(self, world, target, theta):
                return SkillOutcome(True, info={"dx": float(theta[0])})
    '''))
    dist = tmp_path / "nudge_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: nudge-pkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[tamp.skills]\nnudge = nudge_pkg:Nudge\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        skills = available_skills(refresh=True)
        assert "nudge" in skills and issubclass(skills["nudge"], Skill)
        assert get_skill("nudge").execute(None, 0, np.array([0.01])).info == {"dx": 0.01}
    finally:
        sys.modules.pop("nudge_pkg", None)
        monkeypatch.undo()
        available_skills(refresh=True)

