"""flie-bt: First-Look Inspect-Explore missions as py_trees behaviour trees."""

__version__ = "0.1.0"
