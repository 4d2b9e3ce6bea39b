"""Depth image to filtered cloud, nearest point of interest, ORB scene recognition (pure)."""
