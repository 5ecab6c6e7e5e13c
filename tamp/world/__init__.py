"""Simulated worlds: scene specs, seeded scene families, the pybullet world."""
