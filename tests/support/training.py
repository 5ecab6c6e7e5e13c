"""The training tests' small TrainConfig."""

from conftest import SMALL_ERDT
from tamp.training.train import TrainConfig


def cfg(data, **kw):
    base = dict(data=[str(data)], model="erdt", epochs=2, batch_size=4, lr=1e-3, val_fraction=0.34, model_overrides=dict(SMALL_ERDT))
    base.update(kw)
    return TrainConfig(**base)

