"""The world generator: every world loads, starts clear, is fenced and is the same for the same seed.

Seeded property tests over many seeds (hypothesis, derandomised): what docs/worlds.md promises of a
generated world holds for every seed and family choice, checked with the world loader's own geometry.
"""

from __future__ import annotations

import numpy as np
import pytest
from fuzz_yaml import fuzz_settings
from hypothesis import given
from hypothesis import strategies as st

from flie_bt.backends.pybullet.world import MAX_BLOCKS, world_from_text
from flie_bt.cli import main
from flie_bt.trees import MissionErrors
from flie_bt.worldgen import FAMILIES, generate_world, world_families, world_yaml
from flie_bt.worldgen.layout import TAKEOFF_COLUMN, gap

D_SAFETY = 1.0
SEEDS = st.integers(min_value=0, max_value=2**31 - 1)
FAMILY_SETS = st.one_of(
    st.none(), st.lists(st.sampled_from(sorted(FAMILIES)), min_size=1, max_size=3, unique=True)
)


def _world(seed, families=None, structures=None):
    data = generate_world(seed, families, structures)
    return data, world_from_text(world_yaml(data), f"gen{seed}.yaml")


@fuzz_settings(40)
@given(seed=SEEDS, families=FAMILY_SETS)
def test_every_generated_world_is_valid_clear_and_fenced(seed, families):
    data, world = _world(seed, families)
    assert 1 <= len(world.structures) <= 3
    assert len(world.boxes) <= MAX_BLOCKS
    for s in world.structures:
        assert s.distance(TAKEOFF_COLUMN).min() >= 2.0 - 1e-9, s.name  # the start is >= 2 m clear
        assert 0.6 - 1e-9 <= s.height <= 3.5 + 1e-9
    assert world.geofence is not None
    lower, upper = (np.asarray(c) for c in world.geofence)
    assert np.all(lower <= world.start.position) and np.all(world.start.position <= upper)
    for s in world.structures:  # the structure and the standoff round it, one level above its top
        lo, hi = s.bounds
        assert np.all(lo[:2] - D_SAFETY >= lower[:2]) and np.all(hi[:2] + D_SAFETY <= upper[:2])
        assert hi[2] + D_SAFETY <= upper[2] and lower[2] < 0.0
    assert world_families(data) == list(dict.fromkeys(s["family"] for s in data["generator"]["structures"]))
    if families:
        assert set(world_families(data)) <= set(families)


@fuzz_settings(15)
@given(seed=SEEDS, families=FAMILY_SETS)
def test_the_same_seed_gives_the_same_world(seed, families):
    assert world_yaml(generate_world(seed, families)) == world_yaml(generate_world(seed, families))


def test_different_seeds_give_different_worlds():
    assert len({world_yaml(generate_world(s)) for s in range(6)}) == 6


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_family_is_reachable_alone(family):
    data, world = _world(11, [family], structures=2)
    assert world_families(data) == [family]
    assert len(world.structures) >= 1


def test_every_family_and_count_turns_up_in_the_default_mix():
    seen, counts, close = set(), set(), False
    for seed in range(30):
        data, world = _world(seed)
        seen |= set(world_families(data))
        counts.add(len(world.structures))
        structures = list(world.structures)
        close |= any(gap(a, b) < 2 * D_SAFETY for i, a in enumerate(structures) for b in structures[i + 1 :])
    assert seen == set(FAMILIES)
    assert counts == {1, 2, 3}
    assert close  # some structures stand closer together than 2·d_safety


def test_heights_span_below_the_take_off_altitude_to_3_5_m():
    lows = [_world(s, ["low"], 1)[1].structures[0].height for s in range(4)]
    towers = [_world(s, ["tower"], 1)[1].structures[0].height for s in range(4)]
    assert max(lows) < 1.0 and min(lows) >= 0.6
    assert min(towers) >= 2.7 and max(towers) <= 3.5


def test_yaw_and_textures_vary():
    yaws, textures = set(), set()
    for seed in range(12):
        data = generate_world(seed)
        yaws |= {s["yaw_deg"] for s in data["generator"]["structures"]}
        textures |= {s["texture"] for s in data["structures"]}
    assert textures == {"plain", "pattern"}
    assert min(yaws) < -90 and max(yaws) > 90


def test_the_command_writes_the_same_world(tmp_path, capsys):
    out = tmp_path / "w.yaml"
    assert main(["world", "generate", "--seed", "5", "--family", "u_shape", "-o", str(out)]) == 0
    assert out.read_text() == world_yaml(generate_world(5, ["u_shape"]))
    assert "flie-bt world generate --seed 5 --family u_shape" in out.read_text()
    world_from_text(out.read_text(), str(out))


def test_the_command_refuses_an_unknown_family(capsys):
    assert main(["world", "generate", "--seed", "5", "--family", "u_shap"]) == 2
    assert "did you mean 'u_shape'?" in capsys.readouterr().err


def test_a_world_geofence_is_checked_with_located_errors():
    text = world_yaml(generate_world(3))
    bad = text.replace("geofence:\n  min: [", "geofence:\n  min: [99, ")
    with pytest.raises(MissionErrors) as err:
        world_from_text(bad, "bad.yaml")
    assert "bad.yaml:" in str(err.value) and "geofence" in str(err.value)
    outside = text.replace("position: [0.0, 0.0]", "position: [900.0, 0.0]")
    with pytest.raises(MissionErrors, match="outside the geofence"):
        world_from_text(outside, "bad.yaml")
