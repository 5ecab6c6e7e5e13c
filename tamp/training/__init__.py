"""Training and evaluation: tensors from shards, losses, the loop, checkpoints, F1."""
