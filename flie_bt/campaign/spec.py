"""Campaign files: which missions to fly on which worlds, with which seeds and faults.

::

    version: 1
    name: smoke                      # optional (default: the file name)
    missions: [../missions/single_structure.yaml]       # relative to this file
    worlds:
      - file: ../missions/worlds/single_structure.yaml  # a world file
      - generate: {seed: 3}                             # one generated world (flie_bt.worldgen)
      - generate: {seeds: [1, 2], families: [u_shape, wall], structures: 1}
    seeds: [0, 1]                    # each run's backend seed (default [0])
    faults:                          # named faults: sections (default: the missions' own)
      none: {}
      drift: {mocap_drift: {rate: 0.1}}
    max_time: 300                    # s, overrides the missions' backend.max_time
    geofence: world                  # world (default): a world's fence replaces the mission's; mission
    plots: false                     # draw each run's plots/*.png (default false)
    mcap: false                      # write each run's run.mcap (default false: ~30 MB a mission)

Errors are located like a mission file's (``file:line:col: error: key: ...; did you mean ...``): each
mapping is checked against its fields by flie_bt.config.fields, as a mission's sections are; each mission
is checked by the mission loader and each ``faults:`` entry by its fault checks.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flie_bt.config.backends import RUN_LOOP_FIELDS
from flie_bt.config.errors import FileErrors, Mark, MissionError, MissionErrors, suggest
from flie_bt.config.fields import Field, check_fields, check_value, item_mark, value_mark
from flie_bt.config.marked_yaml import load_yaml

VERSION = 1
GEOFENCE_CHOICES = ("world", "mission")
MAX_RUNS = 100_000
_MAX_TIME = next(f for f in RUN_LOOP_FIELDS if f.name == "max_time")  # the key it replaces
#: The keys of a campaign file (``missions``, ``worlds``, ``seeds`` and ``faults`` are read further below).
FIELDS = (
    Field("version", int, VERSION, choices=(VERSION,), doc="the campaign format"),
    Field("name", str, None, doc="default: the file's name; the default directory campaigns/<name>"),
    Field("missions", object, doc="pybullet mission files (or one), relative to this file"),
    Field("worlds", list, doc="world files and generated worlds"),
    Field("seeds", object, None, doc="each run's backend seed (or a list); default [0]"),
    Field("faults", dict, None, doc="named faults: sections, one run per name"),
    dataclasses.replace(_MAX_TIME, default=None, maximum=86_400.0, doc="replaces backend.max_time"),
    Field("geofence", str, "world", choices=GEOFENCE_CHOICES, doc="whose fence a run flies in"),
    Field("plots", bool, False, doc="draw each run's plots/*.png"),
    Field("mcap", bool, False, doc="write each run's run.mcap"),
)
#: One entry of ``worlds:``: a world file or a generator spec (exactly one of them).
WORLD_FIELDS = (Field("file", str, None), Field("generate", dict, None))
_WORLD = "{file: world.yaml} or {generate: {seed: N, families: [...]}}"
GENERATE_FIELDS = (
    Field("seed", object, None, doc="one generator seed"),
    Field("seeds", object, None, doc="a list of generator seeds"),
    Field("families", list, None, doc="families to draw the structures from (default all)"),
    Field("structures", int, None, minimum=1, maximum=3, doc="structures a world (default drawn)"),
)
SEED = Field("seed", int, minimum=0, maximum=2**31 - 1)


@dataclass(frozen=True)
class WorldSource:
    """One world of the matrix: a file, or a generator spec (seed, families, structures)."""

    id: str
    file: Path | None = None
    seed: int | None = None
    families: tuple[str, ...] = ()
    structures: int | None = None


@dataclass(frozen=True)
class CampaignSpec:
    """A checked campaign file."""

    path: Path
    name: str
    missions: tuple[Path, ...]
    worlds: tuple[WorldSource, ...]
    seeds: tuple[int, ...] = (0,)
    faults: dict[str, dict[str, Any]] | None = None  # None: each mission's own faults
    max_time: float | None = None
    geofence: str = "world"
    plots: bool = False
    mcap: bool = False
    raw_faults: dict[str, Any] = field(default_factory=dict)

    @property
    def size(self) -> int:
        """Runs in the matrix."""
        return len(self.missions) * len(self.worlds) * len(self.seeds) * max(1, len(self.faults or {}))


class _Check(FileErrors):
    """The errors found so far in one campaign file, and its seed lists' check."""

    def seeds(self, node: Any, key: str, path: str) -> tuple[int, ...]:
        """``node[key]``: a seed or a non-empty list of distinct seeds."""
        value, mark = node[key], value_mark(node, key, self.top)
        items = [value] if isinstance(value, int) and not isinstance(value, bool) else value
        if not isinstance(items, list) or not items:
            self.error(
                f"expected a list of seeds, got {value!r}",
                mark,
                path,
                f"a seed or a non-empty list of seeds, each {SEED.expected}",
            )
            return ()
        out = []
        for i, item in enumerate(items):
            seed, problem = check_value(item, SEED)
            if problem is not None:
                self.error(f"expected {SEED.expected}, {problem}", item_mark(items, i, mark), f"{path}[{i}]")
                return ()
            out.append(seed)
        if len(set(out)) != len(out):
            self.error(f"repeated seeds in {out}", mark, path, "each seed once")
        return tuple(out)


def _file(c: _Check, base: Path, value: Any, mark: Mark | None, path: str, what: str) -> Path | None:
    if not isinstance(value, str) or not value:
        c.error(
            f"expected a file path, got {value!r}",
            mark,
            path,
            f"a {what} file, relative to the campaign file",
        )
        return None
    target = (base / value).resolve()
    if not target.is_file():
        c.error(
            f"{what} file '{value}' not found (looked for {target})", mark, path, f"an existing {what} file"
        )
        return None
    return target


def _families(c: _Check, gen: Any, path: str) -> list[str]:
    from flie_bt.worldgen import FAMILIES

    fam = gen["families"]
    if not fam:
        c.error(
            "expected a list of families, got []",
            value_mark(gen, "families", c.top),
            f"{path}.families",
            "a list of " + ", ".join(FAMILIES),
        )
    out = []
    for j, name in enumerate(fam):
        if name in FAMILIES:
            out.append(name)
            continue
        c.error(
            f"unknown family {name!r}",
            item_mark(fam, j, c.top),
            f"{path}.families[{j}]",
            "one of " + ", ".join(FAMILIES),
            suggestion=suggest(str(name), FAMILIES),
        )
    return out


def _generated(c: _Check, gen: Any, path: str, mark: Mark | None) -> list[WorldSource]:
    """The worlds of one ``generate:`` spec (every problem of it reported)."""
    values = check_fields(gen, GENERATE_FIELDS, path, getattr(gen, "mark", mark) or c.top, c.errors)
    if not isinstance(gen, dict):
        return []
    if ("seed" in gen) == ("seeds" in gen):
        c.error("give 'seed' or 'seeds' (one of them)", mark, path, "seed: N or seeds: [N, ...]")
        return []
    seeds = c.seeds(gen, "seed" if "seed" in gen else "seeds", f"{path}.seeds")
    families = _families(c, gen, path) if values.get("families") is not None else []
    structures = values.get("structures")
    tag = ("-" + "+".join(families)) if families else ""
    tag += f"-n{structures}" if structures else ""
    return [
        WorldSource(f"gen{s}{tag}", seed=s, families=tuple(families), structures=structures) for s in seeds
    ]


def _worlds(c: _Check, base: Path, node: Any, mark: Mark | None) -> list[WorldSource]:
    if not node:
        c.error("expected a list of worlds, got []", mark, "worlds", "[{file: ...}, {generate: {seed: N}}]")
        return []
    out: list[WorldSource] = []
    for i, item in enumerate(node):
        path, imark = f"worlds[{i}]", item_mark(node, i, mark)
        if isinstance(item, str):  # just the path
            item = {"file": item}
        if not isinstance(item, dict):
            c.error(f"expected a world file or a generator spec, got {item!r:.80}", imark, path, _WORLD)
            continue
        found = len(c.errors)
        values = check_fields(item, WORLD_FIELDS, path, getattr(item, "mark", imark) or c.top, c.errors)
        if len(c.errors) > found:
            continue
        if (values["file"] is None) == (values["generate"] is None):
            c.error(
                f"give 'file' or 'generate' (one of them), got {item!r:.80}",
                imark,
                path,
                _WORLD,
            )
        elif values["file"] is not None:
            target = _file(c, base, item["file"], value_mark(item, "file", imark), f"{path}.file", "world")
            if target is not None:
                c.errors += _world_errors(target)
                out.append(WorldSource(target.stem, file=target))
        else:
            out += _generated(c, item["generate"], f"{path}.generate", value_mark(item, "generate", imark))
    seen: dict[str, int] = {}
    unique = []
    for w in out:  # two world files with one stem: number them
        n = seen.get(w.id, 0)
        seen[w.id] = n + 1
        unique.append(
            w if n == 0 else WorldSource(f"{w.id}-{n + 1}", w.file, w.seed, w.families, w.structures)
        )
    return unique


def _world_errors(path: Path) -> list[MissionError]:
    """The world file's own located errors (the world loader's)."""
    from flie_bt.backends.pybullet.world import load_world

    try:
        load_world(path)
    except MissionErrors as exc:
        return list(exc.errors)
    return []


def _faults(c: _Check, node: Any, mark: Mark | None) -> dict[str, dict[str, Any]] | None:
    from flie_bt.trees.loader import check_faults_section

    if not node:
        c.error(
            "expected a mapping of named fault sections, got {}",
            mark,
            "faults",
            "faults: {none: {}, drift: {mocap_drift: {rate: 0.1}}}",
        )
        return None
    out = {}
    for name, section in node.items():
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
            c.error(
                f"bad fault configuration name {name!r}", mark, f"faults.{name}", "letters, digits, _ and -"
            )
            continue
        checked, errors = check_faults_section(section, value_mark(node, name, c.top), f"faults.{name}")
        c.errors += errors
        out[name] = checked
    return out


def _missions(c: _Check, base: Path, node: Any, mark: Mark | None) -> list[Path]:
    """The mission files (a list, or one path), each checked by the mission loader."""
    from flie_bt.trees import check_mission

    items = [node] if isinstance(node, str) else node
    if not isinstance(items, list) or not items:
        c.error(f"expected a list of mission files, got {node!r}", mark, "missions", "a non-empty list")
        return []
    missions = []
    for i, item in enumerate(items):
        imark = item_mark(items, i, mark) if items is node else mark
        target = _file(c, base, item, imark, f"missions[{i}]", "mission")
        if target is None:
            continue
        mission, errors, _ = check_mission(target)
        c.errors += errors
        if mission is not None and mission.backend.get("type") != "pybullet":
            c.error(
                f"mission '{item}' runs on backend '{mission.backend.get('type')}'",
                imark,
                f"missions[{i}]",
                "a pybullet mission (a campaign flies in simulation)",
            )
        missions.append(target)
    return missions


def check_campaign(path: str | Path) -> tuple[CampaignSpec | None, list[MissionError]]:
    """(spec or None, errors) for a campaign file; every mission it names is checked too."""
    file = Path(path)
    display = str(path)
    if not file.is_file():
        return None, [
            MissionError(f"campaign file '{path}' not found", Mark(display, 1, 1), "", "an existing file")
        ]
    data, problems = load_yaml(file, display)
    c = _Check(display)
    c.errors += problems
    if problems:
        return None, c.errors
    values = check_fields(data, FIELDS, "", getattr(data, "mark", c.top), c.errors)
    if not isinstance(data, dict):
        return None, c.errors
    base = file.resolve().parent
    name = values.get("name")
    if name is None:
        name = file.stem
    elif not name or "/" in name:
        mark = value_mark(data, "name", c.top)
        c.error(f"bad campaign name {name!r}", mark, "name", "a non-empty string without '/'")
        name = file.stem

    # the keys read further, as written (with their marks), when given with the right type
    read = ("missions", "worlds", "faults")
    given = {k: (data[k], value_mark(data, k, c.top)) for k in read if k in data and k in values}
    missions = _missions(c, base, *given["missions"]) if "missions" in given else []
    worlds = _worlds(c, base, *given["worlds"]) if "worlds" in given else []
    seeds = c.seeds(data, "seeds", "seeds") if "seeds" in data else (0,)
    faults = _faults(c, *given["faults"]) if "faults" in given else None
    spec = CampaignSpec(
        file.resolve(),
        name,
        tuple(missions),
        tuple(worlds),
        seeds,
        faults,
        values.get("max_time"),
        values.get("geofence", "world"),
        values.get("plots", False),
        values.get("mcap", False),
    )
    if not c.errors and spec.size > MAX_RUNS:
        c.error(f"the matrix has {spec.size} runs", c.top, "", f"at most {MAX_RUNS} runs a campaign")
    return (None if c.errors else spec), sorted(
        c.errors, key=lambda e: (e.file or "", e.line or 0, e.column or 0)
    )


def load_campaign(path: str | Path) -> CampaignSpec:
    """The checked campaign; raises MissionErrors with every problem found."""
    spec, errors = check_campaign(path)
    if spec is None:
        raise MissionErrors(errors)
    return spec
