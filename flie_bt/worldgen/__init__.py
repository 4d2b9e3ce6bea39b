"""Generated worlds: EverBlock-like structures of several families, written as ordinary world files.

``generate_world(seed, families=...)`` returns a world file's data; ``world_yaml`` writes it. One module
per family (``block``, ``footprint``: L/U/T, ``hall``, ``wall``, ``low``, ``tower``), placement and the
geofence in ``layout``. See docs/worlds.md ("Generated worlds").
"""

from typing import Any

from flie_bt.worldgen.names import FAMILY_NAMES, MAX_SEED

__all__ = [
    "FAMILIES",
    "FAMILY_NAMES",
    "MAX_SEED",
    "UnknownFamilyError",
    "check_families",
    "generate_world",
    "world_families",
    "world_yaml",
]


def __getattr__(name: str) -> Any:
    """The generator loads on first use: it needs the world format (and so PyBullet's package), which the
    ``flie-bt`` command's parser must not pay for."""
    if name in __all__:
        from flie_bt.worldgen import generate

        return getattr(generate, name)
    raise AttributeError(f"module 'flie_bt.worldgen' has no attribute {name!r}")
