"""A table world with blocks, for the skill tests."""

from conftest import make_world


def table_world(objects):
    from tamp.world.spec import BodySpec

    table = BodySpec(name="table", kind="table", movable=False, position=(0.6, 0.0, 0.3), size=(0.8, 0.8, 0.6), mass=0.0)
    w = make_world([table, *objects], target=(0.6, 0.0, 0.6))
    w.settle()
    return w

