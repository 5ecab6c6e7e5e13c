"""Datasets: episode generation, HDF5 shards, manifests, inspection."""
