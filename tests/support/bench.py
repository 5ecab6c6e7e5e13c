"""A seeded table scene, for the benchmark, search and execution tests."""


def seeded_scene(seed=90000, objects=None):
    from tamp.data.episode import GenerationConfig, run_episode
    from tamp.world.spec import SceneSpec

    rec = run_episode(GenerationConfig(domain="table", steps=1, carry_out_of_view=False, objects=objects), seed, 0).record
    return rec, SceneSpec.from_dict(rec.scene)


