"""Perception: the RGB-D camera and segmented, fixed-size point clouds."""
