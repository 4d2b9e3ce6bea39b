"""Backends: the Backend protocol and its implementations (simulation, real vehicle)."""
