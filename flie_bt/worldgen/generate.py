"""``generate_world``: a seeded world of 1-3 generated structures, as world-file data.

The result is the mapping a world YAML file holds (docs/worlds.md), blocks written one by one, with the
world's ``geofence`` and a ``generator`` record (seed, families asked for, and what each structure is).
:func:`world_yaml` writes it; the world loader reads it back like any hand-written world. Same seed and
families, same world: every random draw comes from one ``numpy`` generator seeded with both.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import yaml

from flie_bt.worldgen import block, footprint, hall, low, tower, wall
from flie_bt.worldgen.layout import geofence, place
from flie_bt.worldgen.names import FAMILY_NAMES, MAX_SEED
from flie_bt.worldgen.shapes import Shape

GENERATOR_VERSION = 1
#: Every family, by name: a function of a random generator returning a Shape.
FAMILIES: dict[str, Callable[[np.random.Generator], Shape]] = {
    "block": block.build,
    "l_shape": footprint.l_shape,
    "u_shape": footprint.u_shape,
    "t_shape": footprint.t_shape,
    "hall": hall.build,
    "wall": wall.build,
    "low": low.build,
    "tower": tower.build,
}
assert tuple(FAMILIES) == FAMILY_NAMES, "flie_bt.worldgen.names lists the families in this order"
#: How many structures a world gets, and how often (1, 2, 3).
COUNT_WEIGHTS = (0.4, 0.35, 0.25)
PLAIN_PROBABILITY = 0.3  # a structure without texture (ORB finds few features)


class UnknownFamilyError(ValueError):
    """A family name that is not in FAMILIES."""


def check_families(families: Sequence[str] | None) -> list[str]:
    """The family names (all when None), or UnknownFamilyError naming the nearest valid one."""
    from flie_bt.config.errors import suggest

    if not families:
        return list(FAMILIES)
    for name in families:
        if name not in FAMILIES:
            near = suggest(name, FAMILIES)
            hint = f"; did you mean '{near}'?" if near else ""
            raise UnknownFamilyError(f"unknown family '{name}'; expected one of {', '.join(FAMILIES)}{hint}")
    return list(dict.fromkeys(families))


def generate_world(
    seed: int, families: Sequence[str] | None = None, structures: int | None = None
) -> dict[str, Any]:
    """A world's data: 1-3 structures (``structures`` fixes the count), each of a family drawn uniformly
    from ``families`` (default all), so asking for one family gives a world of that family only."""
    if not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"seed {seed} out of range [0, {MAX_SEED}]")
    names = check_families(families)
    rng = np.random.default_rng([int(seed), zlib.crc32(",".join(names).encode())])
    count = structures if structures is not None else int(rng.choice([1, 2, 3], p=COUNT_WEIGHTS))
    if not 1 <= count <= 3:
        raise ValueError(f"structures must be 1, 2 or 3, got {count}")
    shapes = [FAMILIES[names[int(rng.integers(len(names)))]](rng) for _ in range(count)]
    placed = place(shapes, rng)
    start = np.zeros(3)
    start_yaw = round(float(rng.uniform(-180.0, 180.0)), 1)
    items, solids = [], []
    for i, p in enumerate(placed):
        name = f"{p.shape.family}{i}"
        texture = "plain" if rng.random() < PLAIN_PROBABILITY else "pattern"
        items.append(
            {
                "name": name,
                "texture": texture,
                "blocks": [
                    {
                        "center": [float(v) for v in b.center],
                        "size": [float(v) for v in b.size],
                        "yaw_deg": p.yaw_deg,
                    }
                    for b in p.boxes
                ],
            }
        )
        solids.append((name, p, texture))
    fence_lo, fence_hi = geofence([p.structure() for p in placed], start)
    half = max(15.0, max(abs(v) for v in (*fence_lo[:2], *fence_hi[:2])) + 1.0)
    return {
        "name": f"gen-{seed}",
        "seed": int(seed) % 100_000,
        "generator": {
            "version": GENERATOR_VERSION,
            "seed": int(seed),
            "families": names,
            "structures": [
                {
                    "name": n,
                    "family": p.shape.family,
                    "variant": p.shape.variant,
                    "texture": t,
                    "yaw_deg": p.yaw_deg,
                }
                for n, p, t in solids
            ],
        },
        "start": {"position": [0.0, 0.0], "yaw_deg": start_yaw},
        "ground": {"size": [round(2 * half, 1), round(2 * half, 1)]},
        "geofence": {"min": fence_lo, "max": fence_hi},
        "structures": items,
    }


def world_families(data: dict[str, Any]) -> list[str]:
    """The families of a generated world's structures (in order, once each); [] for a hand-made world."""
    generator = data.get("generator") if isinstance(data, dict) else None
    if not isinstance(generator, dict):
        return []
    return list(
        dict.fromkeys(str(s.get("family")) for s in generator.get("structures", []) if isinstance(s, dict))
    )


class _Dumper(yaml.SafeDumper):
    pass


def _flow_list(dumper: yaml.SafeDumper, data: list) -> Any:
    flow = all(isinstance(v, (int, float, str)) for v in data)  # numbers inline, structures in block style
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _flow_list)


def world_yaml(data: dict[str, Any]) -> str:
    """The world as YAML text, with a header saying how to make it again."""
    gen = data.get("generator", {})
    families = " ".join(f"--family {f}" for f in gen.get("families", [])) if gen else ""
    header = (
        f"# Generated by flie-bt (flie_bt.worldgen v{gen.get('version', GENERATOR_VERSION)}); the same "
        f"file again:\n#   flie-bt world generate --seed {gen.get('seed', '?')} {families}\n"
        "# Format: docs/worlds.md. Structures: "
        + "; ".join(f"{s['name']}: {s['variant']}" for s in gen.get("structures", []))
        + "\n"
    )
    return header + yaml.dump(data, Dumper=_Dumper, sort_keys=False, width=110)
