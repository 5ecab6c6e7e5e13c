"""latent-tamp: task and motion planning with learned relational predicates."""

__version__ = "0.1.0"
