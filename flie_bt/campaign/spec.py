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

Errors are located like a mission file's (``file:line:col: error: key: ...; did you mean ...``): the
same marks (flie_bt.config.marked_yaml) and errors (flie_bt.config.errors); each mission is checked by the
mission loader and each ``faults:`` entry by its fault checks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flie_bt.config.errors import Mark, MissionError, MissionErrors, suggest
from flie_bt.config.marked_yaml import MarkedDict, MarkedList, load_yaml

VERSION = 1
_TOP = ("version", "name", "missions", "worlds", "seeds", "faults", "max_time", "geofence", "plots", "mcap")
_REQUIRED = ("missions", "worlds")
_GENERATE = ("seed", "seeds", "families", "structures")
GEOFENCE_CHOICES = ("world", "mission")
MAX_RUNS = 100_000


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


class _Check:
    def __init__(self, file: str) -> None:
        self.file = file
        self.errors: list[MissionError] = []

    def error(
        self, message: str, mark: Mark | None, path: str, expected: str | None = None, **kw: Any
    ) -> None:
        self.errors.append(MissionError(message, mark or Mark(self.file, 1, 1), path, expected, **kw))

    @staticmethod
    def vmark(node: Any, key: Any) -> Mark | None:
        if isinstance(node, MarkedDict):
            return node.value_marks.get(key, node.mark)
        if isinstance(node, MarkedList) and isinstance(key, int) and key < len(node.item_marks):
            return node.item_marks[key]
        return getattr(node, "mark", None)

    def keys(self, node: Any, allowed: tuple[str, ...], path: str) -> None:
        for key in node:
            if key not in allowed:
                mark = node.key_marks.get(key) if isinstance(node, MarkedDict) else None
                where = f"{path}.{key}" if path else str(key)
                self.error(
                    f"unknown key '{key}'",
                    mark,
                    where,
                    "one of " + ", ".join(allowed),
                    suggestion=suggest(str(key), allowed),
                )

    def integer(
        self, value: Any, mark: Mark | None, path: str, low: int = 0, high: int = 2**31 - 1
    ) -> int | None:
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            self.error(
                f"expected a whole number, got {value!r}", mark, path, f"an integer in [{low}, {high}]"
            )
            return None
        return value

    def int_list(self, node: Any, key: str, path: str) -> tuple[int, ...]:
        value, mark = node[key], self.vmark(node, key)
        if isinstance(value, int) and not isinstance(value, bool):
            value = [value]
        if not isinstance(value, list) or not value:
            self.error(
                f"expected a list of seeds, got {value!r}", mark, path, "a non-empty list of integers >= 0"
            )
            return ()
        out = [self.integer(v, self.vmark(value, i), f"{path}[{i}]") for i, v in enumerate(value)]
        if any(v is None for v in out):
            return ()
        if len(set(out)) != len(out):
            self.error(f"repeated seeds in {out}", mark, path, "each seed once")
        return tuple(v for v in out if v is not None)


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


def _worlds(c: _Check, base: Path, node: Any, mark: Mark | None) -> list[WorldSource]:
    from flie_bt.worldgen import FAMILIES

    if not isinstance(node, list) or not node:
        c.error(
            f"expected a list of worlds, got {node!r}", mark, "worlds", "[{file: ...}, {generate: {seed: N}}]"
        )
        return []
    out: list[WorldSource] = []
    for i, item in enumerate(node):
        path, imark = f"worlds[{i}]", c.vmark(node, i)
        if isinstance(item, str):
            item = MarkedDict(file=item)
            item.mark, item.value_marks = imark, {"file": imark}
        if not isinstance(item, dict) or len(item) != 1 or next(iter(item)) not in ("file", "generate"):
            keys = list(item) if isinstance(item, dict) else []
            near = suggest(str(keys[0]), ("file", "generate")) if len(keys) == 1 else None
            c.error(
                f"expected one of 'file' or 'generate', got {item!r:.80}",
                imark,
                path,
                "{file: world.yaml} or {generate: {seed: N, families: [...]}}",
                suggestion=near,
            )
            continue
        if "file" in item:
            target = _file(c, base, item["file"], c.vmark(item, "file"), f"{path}.file", "world")
            if target is not None:
                c.errors += _world_errors(target)
                out.append(WorldSource(target.stem, file=target))
            continue
        gen, gmark = item["generate"], c.vmark(item, "generate")
        if not isinstance(gen, dict):
            c.error(
                f"expected a mapping, got {gen!r}", gmark, f"{path}.generate", "{seed: N} or {seeds: [...]}"
            )
            continue
        c.keys(gen, _GENERATE, f"{path}.generate")
        if ("seed" in gen) == ("seeds" in gen):
            c.error(
                "give 'seed' or 'seeds' (one of them)",
                gmark,
                f"{path}.generate",
                "seed: N or seeds: [N, ...]",
            )
            continue
        seeds = c.int_list(gen, "seed" if "seed" in gen else "seeds", f"{path}.generate.seeds")
        families: list[str] = []
        if "families" in gen:
            fam, fmark = gen["families"], c.vmark(gen, "families")
            if not isinstance(fam, list) or not fam:
                c.error(
                    f"expected a list of families, got {fam!r}",
                    fmark,
                    f"{path}.generate.families",
                    "a list of " + ", ".join(FAMILIES),
                )
            else:
                for j, name in enumerate(fam):
                    if name not in FAMILIES:
                        c.error(
                            f"unknown family {name!r}",
                            c.vmark(fam, j),
                            f"{path}.generate.families[{j}]",
                            "one of " + ", ".join(FAMILIES),
                            suggestion=suggest(str(name), FAMILIES),
                        )
                    else:
                        families.append(name)
        structures = None
        if "structures" in gen:
            structures = c.integer(
                gen["structures"], c.vmark(gen, "structures"), f"{path}.generate.structures", 1, 3
            )
        tag = ("-" + "+".join(families)) if families else ""
        tag += f"-n{structures}" if structures else ""
        out += [
            WorldSource(f"gen{s}{tag}", seed=s, families=tuple(families), structures=structures)
            for s in seeds
        ]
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

    if not isinstance(node, dict) or not node:
        c.error(
            f"expected a mapping of named fault sections, got {node!r}",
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
        checked, errors = check_faults_section(
            section, c.vmark(node, name) or Mark(c.file, 1, 1), f"faults.{name}"
        )
        c.errors += errors
        out[name] = checked
    return out


def check_campaign(path: str | Path) -> tuple[CampaignSpec | None, list[MissionError]]:
    """(spec or None, errors) for a campaign file; every mission it names is checked too."""
    from flie_bt.trees import check_mission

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
    top = Mark(display, 1, 1)
    if not isinstance(data, dict):
        c.error(f"expected a mapping of campaign keys, got {data!r:.80}", top, "", "keys " + ", ".join(_TOP))
        return None, c.errors
    c.keys(data, _TOP, "")
    for key in _REQUIRED:
        if key not in data:
            c.error(f"missing required key '{key}'", getattr(data, "mark", top), key)
    if "version" in data and data["version"] != VERSION:
        c.error(f"unsupported version {data['version']!r}", c.vmark(data, "version"), "version", f"{VERSION}")
    base = file.resolve().parent
    name = data.get("name", file.stem)
    if not isinstance(name, str) or not name or "/" in name:
        c.error(
            f"bad campaign name {name!r}", c.vmark(data, "name"), "name", "a non-empty string without '/'"
        )
        name = file.stem
    missions: list[Path] = []
    if "missions" in data:
        node, mark = data["missions"], c.vmark(data, "missions")
        if isinstance(node, str):
            node = MarkedList([node])
            node.item_marks = [mark]
        if not isinstance(node, list) or not node:
            c.error(f"expected a list of mission files, got {node!r}", mark, "missions", "a non-empty list")
        else:
            for i, item in enumerate(node):
                target = _file(c, base, item, c.vmark(node, i), f"missions[{i}]", "mission")
                if target is None:
                    continue
                mission, errors, _ = check_mission(target)
                c.errors += errors
                if mission is not None and mission.backend.get("type") != "pybullet":
                    c.error(
                        f"mission '{item}' runs on backend '{mission.backend.get('type')}'",
                        c.vmark(node, i),
                        f"missions[{i}]",
                        "a pybullet mission (a campaign flies in simulation)",
                    )
                missions.append(target)
    worlds = _worlds(c, base, data["worlds"], c.vmark(data, "worlds")) if "worlds" in data else []
    seeds = c.int_list(data, "seeds", "seeds") if "seeds" in data else (0,)
    faults = _faults(c, data["faults"], c.vmark(data, "faults")) if "faults" in data else None
    max_time = None
    if "max_time" in data:
        value = data["max_time"]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 86_400:
            c.error(
                f"expected a time in seconds, got {value!r}",
                c.vmark(data, "max_time"),
                "max_time",
                "a number in (0, 86400] s",
            )
        else:
            max_time = float(value)
    geofence = data.get("geofence", "world")
    if geofence not in GEOFENCE_CHOICES:
        c.error(
            f"bad geofence {geofence!r}",
            c.vmark(data, "geofence"),
            "geofence",
            "one of " + ", ".join(GEOFENCE_CHOICES),
            suggestion=suggest(str(geofence), GEOFENCE_CHOICES),
        )
    flags = {}
    for key in ("plots", "mcap"):
        flags[key] = data.get(key, False)
        if not isinstance(flags[key], bool):
            c.error(f"expected true or false, got {flags[key]!r}", c.vmark(data, key), key, "true or false")
    spec = CampaignSpec(
        file.resolve(),
        name,
        tuple(missions),
        tuple(worlds),
        seeds,
        faults,
        max_time,
        geofence if geofence in GEOFENCE_CHOICES else "world",
        bool(flags["plots"]),
        bool(flags["mcap"]),
    )
    if not c.errors and spec.size > MAX_RUNS:
        c.error(f"the matrix has {spec.size} runs", top, "", f"at most {MAX_RUNS} runs a campaign")
    return (None if c.errors else spec), sorted(
        c.errors, key=lambda e: (e.file or "", e.line or 0, e.column or 0)
    )


def load_campaign(path: str | Path) -> CampaignSpec:
    """The checked campaign; raises MissionErrors with every problem found."""
    spec, errors = check_campaign(path)
    if spec is None:
        raise MissionErrors(errors)
    return spec
