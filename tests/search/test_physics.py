"""Tests of `tamp.search.physics` (search/physics.py)."""

import numpy as np

from support.bench import seeded_scene


def test_physics_rollout_simulates_each_candidate_and_restores_the_state():
    from tamp.predicates import GroundAtom
    from tamp.search.cem import Operator
    from tamp.search.physics import PhysicsRollout
    from tamp.skills.registry import get_skill
    from tamp.world.sim import World

    rec, spec = seeded_scene()
    real, twin = World(spec), World(spec)
    try:
        real.settle()
        twin.restore(real.snapshot())
        roll = PhysicsRollout(twin, real.names)
        push = get_skill("push")
        target = int(np.nonzero(real.movable)[0][0])
        names = real.names
        other = next(n for k, n in enumerate(names) if k != target)
        atoms = [GroundAtom(r, (names[target], other)) for r in ("left", "behind", "contact")] + [GroundAtom("movable", (names[target],))]
        goal = roll.compile(atoms)
        rng = np.random.default_rng(3)
        thetas = np.stack([push.sample(real, target, rng) for _ in range(3)])
        start = roll.capture()
        nxt, probs = roll.rollout(start, [(Operator(push, 0, push.encoding_dim), target)], [thetas], goal)
        assert nxt.shape == (3, len(names), 7) and probs.shape == (3, len(atoms)) and roll.simulated == 3
        np.testing.assert_allclose(twin.snapshot(), start[0], atol=1e-6)  # the planning copy is back where it started
        executed = 0
        for k, th in enumerate(thetas):  # each candidate's literals equal what executing it in the real scene gives
            real.restore(start[0])
            ok = push.execute(real, target, th).ok
            real.settle()
            truth = real.relations()
            if not ok:  # a candidate whose execution fails scores every literal as improbable
                assert (probs[k].numpy() < 0.5).all(), probs[k]
                continue
            executed += 1
            for a, p in zip(atoms, probs[k].numpy()):
                if a.predicate == "movable":
                    assert p > 0.5
                    continue
                want = bool(truth[names.index(a.args[0]), names.index(a.args[1]), ["left", "right", "behind", "in-front", "above", "below",
                                                                                      "contact", "boundary"].index(a.predicate)])
                assert (p > 0.5) == want, (a, p)
            np.testing.assert_allclose(roll.probabilities(nxt[k:k + 1], goal)[0].numpy(), probs[k].numpy())
        assert executed >= 1  # the sampler's candidates start free: at least one is carried out and compared
    finally:
        real.close(), twin.close()

