"""Generated worlds: EverBlock-like structures of several families, written as ordinary world files.

``generate_world(seed, families=...)`` returns a world file's data; ``world_yaml`` writes it. One module
per family (``block``, ``footprint``: L/U/T, ``hall``, ``wall``, ``low``, ``tower``), placement and the
geofence in ``layout``. See docs/worlds.md ("Generated worlds").
"""

from flie_bt.worldgen.generate import (
    FAMILIES,
    UnknownFamilyError,
    check_families,
    generate_world,
    world_families,
    world_yaml,
)

__all__ = [
    "FAMILIES",
    "UnknownFamilyError",
    "check_families",
    "generate_world",
    "world_families",
    "world_yaml",
]
