"""Backends: implementations of the Backend protocol (flie_bt.platform): simulation, real vehicle."""
