"""ORB scene recognition on rendered-like facades: similarity, dynamic threshold, departure guard, loops."""

import itertools
import math

import numpy as np
import pytest
from scene_images import (
    HEIGHT,
    METRES_PER_TEXEL,
    WIDTH,
    blobs,
    bricks,
    loop_strip,
    rectangles,
    render_view,
    view_width_m,
)

from flie_bt.perception import kernels
from flie_bt.perception.scene import SceneRecognizer, SceneResult, _Features

TEXTURE_SHAPE = (640, 3200)  # 1.28 m x 6.4 m of facade at 2 mm a texel
STEP_M = 0.373  # O_h at d = 1 m with the paper's table: one inspection step along the facade
FAMILIES = {"blobs": blobs, "bricks": bricks, "rectangles": rectangles}
START_M = 0.5 * view_width_m()  # the first view starts at the facade's left edge


@pytest.fixture(scope="module")
def textures():
    return {name: make(TEXTURE_SHAPE, seed=1) for name, make in FAMILIES.items()}


@pytest.fixture(scope="module")
def query_views(textures):
    return {name: render_view(texture, START_M, noise_seed=0) for name, texture in textures.items()}


def _recognizer_with_query(image, **kwargs):
    recognizer = SceneRecognizer(**kwargs)
    recognizer.set_query(image)
    return recognizer


# ---------------------------------------------------------------------------------------------- matcher


def _reference_matches(candidate, query, max_distance, ratio):
    """Unique matches written plainly: XOR popcount distances, first-index nearest neighbours."""
    distance = np.unpackbits(candidate[:, None, :] ^ query[None, :, :], axis=2).sum(axis=2)
    matched = set()
    for row in distance:
        j = int(np.argmin(row))
        if row[j] > max_distance or distance[:, j].min() < row[j]:
            continue
        if (
            ratio is not None
            and len(row) > 1
            and not 2 * row[j] < np.float32(ratio) * np.float32(2 * np.partition(row, 1)[1])
        ):
            continue
        matched.add(j)
    return len(matched)


def _descriptor_sets(rng):
    """Query and candidate descriptors: related (bits flipped from query rows), duplicated rows (ties),
    biased bit densities, and the all-ones rows that the packed product leaves to the ±1 product."""
    for case in range(40):
        n_query, n_candidate = (int(n) for n in rng.integers(1, 50, 2))
        query = rng.random((n_query, 256)) < rng.uniform(0.05, 0.95)
        source = query[rng.integers(0, n_query, n_candidate)]
        candidate = source ^ (rng.random((n_candidate, 256)) < rng.uniform(0.0, 0.4))
        query, candidate = np.packbits(query, axis=1), np.packbits(candidate, axis=1)
        if case % 4 == 1:
            candidate[-1] = candidate[0]  # two candidates tie for one query row
            query[-1] = query[0]
        if case % 4 == 2:
            candidate[0], query[-1] = 0xAA, 0x55  # every h bit / every l bit set: the guard
        if case % 4 == 3:
            candidate[0], query[0] = 0xFF, 0xFF
        yield query, candidate


def _needs_kernel():
    if kernels.library() is None:
        pytest.skip("no working C compiler on this machine")


@pytest.mark.parametrize("ratio", [0.8, 1.0, None])
@pytest.mark.parametrize("max_distance", [0, 64, 256])
def test_packed_and_unpacked_products_count_the_reference_matches(ratio, max_distance):
    _needs_kernel()
    rng = np.random.default_rng(7)
    compiled = SceneRecognizer(max_distance=max_distance, ratio=ratio)
    packed = SceneRecognizer(max_distance=max_distance, ratio=ratio, compiled=False)
    unpacked = SceneRecognizer(max_distance=max_distance, ratio=ratio, packed=False, compiled=False)
    for query, candidate in _descriptor_sets(rng):
        expected = _reference_matches(candidate, query, max_distance, ratio)
        for recognizer in (compiled, packed, unpacked):
            recognizer._start_loop(_Features(query))
            assert recognizer._count_matches(_Features(candidate), recognizer._query) == expected


@pytest.mark.parametrize("flags", [(kernels.NO_CLONES,), (kernels.NO_CLONES, "-mpopcnt")])
def test_each_build_of_the_kernels_counts_the_reference_matches(monkeypatch, flags):
    """The kernels' baseline code alone, and with POPCNT alone (x86-64), as the CPU picks them from the
    default library's clones where it has no x86-64-v3."""
    build = kernels.library
    if build() is None:
        pytest.skip("no working C compiler on this machine")
    if build(flags) is None:
        pytest.skip(f"the compiler takes no {flags} (not x86-64)")
    monkeypatch.setattr(kernels, "library", lambda: build(flags))
    recognizer = SceneRecognizer()
    for query, candidate in _descriptor_sets(np.random.default_rng(8)):
        recognizer._start_loop(_Features(query))
        expected = _reference_matches(candidate, query, recognizer.max_distance, recognizer.ratio)
        assert recognizer._count_matches(_Features(candidate), recognizer._query) == expected


@pytest.mark.parametrize(
    "candidate_byte, query_byte, distance", [(0xAA, 0x55, 256), (0xAA, 0xFF, 128), (0xFF, 0xAA, 128)]
)
def test_full_bit_pairs_are_left_to_the_unpacked_product(candidate_byte, query_byte, distance):
    # Every h bit of one side and every l bit of the other set: the packed product's junk sums reach 128
    # and would carry into the distance's bits (Z) or past float32's 24 bits (X).
    recognizer = SceneRecognizer(max_distance=distance - 1, ratio=None, compiled=False)
    recognizer._start_loop(_Features(np.full((1, 32), query_byte, np.uint8)))
    candidate = _Features(np.full((1, 32), candidate_byte, np.uint8))
    assert recognizer._count_matches(candidate, recognizer._query) == 0
    recognizer.max_distance = distance
    assert recognizer._count_matches(candidate, recognizer._query) == 1


@pytest.mark.parametrize("name", FAMILIES)
def test_packed_and_unpacked_products_score_views_alike(textures, query_views, name):
    _needs_kernel()
    compiled = _recognizer_with_query(query_views[name])
    packed = _recognizer_with_query(query_views[name], compiled=False)
    unpacked = _recognizer_with_query(query_views[name], packed=False, compiled=False)
    for k, offset in enumerate((0.0, 0.1, STEP_M, 1.0)):
        view = render_view(textures[name], START_M + offset, noise_seed=10 + k)
        assert compiled.score(view) == packed.score(view) == unpacked.score(view)


# ---------------------------------------------------------------------------------------------- similarity


@pytest.mark.parametrize("name", FAMILIES)
def test_same_image_scores_one(query_views, name):
    recognizer = _recognizer_with_query(query_views[name])
    similarity, n_matches, n_descriptors = recognizer.score(query_views[name])
    assert n_descriptors > 300
    assert n_matches <= n_descriptors
    assert similarity >= 0.99


@pytest.mark.parametrize("name", FAMILIES)
def test_shifted_and_warped_views_score_high_unrelated_texture_low(textures, query_views, name):
    recognizer = _recognizer_with_query(query_views[name])
    texture = textures[name]
    shifted = recognizer.score(render_view(texture, START_M + STEP_M, noise_seed=1))[0]
    warped = recognizer.score(
        render_view(texture, START_M + 0.1, distance_m=1.1, yaw_rad=math.radians(10.0), noise_seed=2)
    )[0]
    unrelated = max(
        recognizer.score(render_view(other, START_M, noise_seed=3))[0]
        for other_name, other in textures.items()
        if other_name != name
    )
    assert shifted >= 0.35
    assert warped >= 0.15
    assert unrelated <= 0.05
    assert shifted >= 8.0 * unrelated and warped >= 3.0 * unrelated


@pytest.mark.parametrize("name", ["blobs", "rectangles"])
def test_same_kind_of_surface_elsewhere_scores_low(textures, query_views, name):
    recognizer = _recognizer_with_query(query_views[name])
    far_along = recognizer.score(render_view(textures[name], START_M + 3.0, noise_seed=4))[0]
    other_seed = recognizer.score(render_view(FAMILIES[name](TEXTURE_SHAPE, seed=2), START_M, noise_seed=5))[
        0
    ]
    assert far_along <= 0.05
    assert other_seed <= 0.05


def test_periodic_bricks_look_alike_everywhere_but_a_shifted_view_still_wins(textures, query_views):
    """A known limit: a regular brick wall gives ~0.15 anywhere on it, yet a real shift scores far more."""
    recognizer = _recognizer_with_query(query_views["bricks"])
    shifted = recognizer.score(render_view(textures["bricks"], START_M + STEP_M, noise_seed=1))[0]
    elsewhere = recognizer.score(render_view(textures["bricks"], START_M + 3.0, noise_seed=4))[0]
    assert 0.05 < elsewhere < 0.25
    assert shifted >= 2.0 * elsewhere


@pytest.mark.parametrize("name", ["blobs", "rectangles"])
def test_similarity_falls_as_the_view_moves_away(textures, query_views, name):
    recognizer = _recognizer_with_query(query_views[name])
    width = view_width_m()
    scores = [
        recognizer.score(render_view(textures[name], START_M + fraction * width, noise_seed=6))[0]
        for fraction in (0.1, 0.2, 0.4, 0.6, 1.0)
    ]
    assert all(a > b for a, b in itertools.pairwise(scores)), scores
    assert all(0.0 <= s <= 1.0 for s in scores)


def test_grey_rgb_and_rgba_inputs_agree(query_views):
    rgb = query_views["rectangles"]
    grey = (rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)).round().astype(np.uint8)
    rgba = np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])
    recognizer = _recognizer_with_query(rgb)
    assert recognizer.score(rgba) == recognizer.score(rgb)
    assert recognizer.score(grey)[0] >= 0.9
    assert recognizer.score(grey[:, :, None])[0] == recognizer.score(grey)[0]


def test_score_is_pure(textures, query_views):
    recognizer = _recognizer_with_query(query_views["blobs"])
    recognizer.update(render_view(textures["blobs"], START_M + STEP_M, noise_seed=1))
    before = (recognizer.scores, recognizer.threshold)
    first = recognizer.score(render_view(textures["blobs"], START_M + 2 * STEP_M, noise_seed=2))
    again = recognizer.score(render_view(textures["blobs"], START_M + 2 * STEP_M, noise_seed=2))
    assert first == again
    assert (recognizer.scores, recognizer.threshold) == before


# ----------------------------------------------------------------------------------- dynamic threshold


def test_threshold_is_initial_until_horizon_then_the_mean_of_the_first_n(textures, query_views):
    texture = textures["rectangles"]
    recognizer = _recognizer_with_query(query_views["rectangles"])
    assert recognizer.threshold == 0.6
    results = [
        recognizer.update(render_view(texture, START_M + k * 0.25, noise_seed=k)) for k in range(1, 10)
    ]
    similarities = [r.similarity for r in results]
    assert recognizer.scores == tuple(similarities)
    for r in results[:5]:
        assert r.threshold == 0.6
    expected = math.fsum(similarities[:6]) / 6
    assert expected != pytest.approx(0.6, abs=0.05)  # the scores really moved it
    for r in results[5:]:
        assert r.threshold == expected  # set at the N-th score, then fixed for the loop
    assert recognizer.threshold == expected


def test_horizon_and_initial_threshold_are_parameters(textures, query_views):
    recognizer = _recognizer_with_query(query_views["blobs"], horizon=3, initial_threshold=0.4)
    results = [
        recognizer.update(render_view(textures["blobs"], START_M + k * 0.2, noise_seed=k)) for k in (1, 2, 3)
    ]
    assert [r.threshold for r in results[:2]] == [0.4, 0.4]
    assert results[2].threshold == math.fsum(r.similarity for r in results) / 3


# ------------------------------------------------------------------------------------- departure guard


def test_frames_right_after_the_query_never_fire(textures, query_views):
    """Hovering at the start (jitter of a few cm, fresh noise each frame) is not a revisit."""
    rng = np.random.default_rng(7)
    recognizer = _recognizer_with_query(query_views["blobs"])
    results = [
        recognizer.update(render_view(textures["blobs"], START_M + rng.uniform(-0.03, 0.03), noise_seed=k))
        for k in range(12)
    ]
    assert all(r.similarity >= 0.6 for r in results)  # they all look like I_q ...
    assert not any(r.revisit for r in results)  # ... and none fires
    assert not any(r.departed for r in results)


def test_revisit_needs_min_departure_frames_and_a_drop(textures, query_views):
    texture = textures["blobs"]
    query = query_views["blobs"]
    recognizer = _recognizer_with_query(query)  # min_departure_frames defaults to the horizon (6)
    away = [recognizer.update(render_view(texture, START_M + 3.0 + 0.4 * k, noise_seed=k)) for k in range(3)]
    back = [recognizer.update(render_view(texture, START_M, noise_seed=10 + k)) for k in range(4)]
    assert all(r.similarity < 0.1 for r in away)
    assert all(r.similarity >= 0.6 for r in back)
    # frames 4 and 5 look like I_q but come too early; the 6th settles the threshold and fires
    assert [r.revisit for r in away + back] == [False] * 5 + [True, False]
    assert back[2].departed and not back[0].departed
    assert back[3].departed is False  # the guard closed after firing: one return, one revisit

    patient = _recognizer_with_query(query, min_departure_frames=9)
    results = [patient.update(render_view(texture, START_M + 3.0, noise_seed=k)) for k in range(3)]
    results += [patient.update(render_view(texture, START_M, noise_seed=10 + k)) for k in range(7)]
    assert [i for i, r in enumerate(results) if r.revisit] == [8]


def test_departure_ratio_is_a_hysteresis(textures, query_views):
    """Scores just under the threshold do not open the guard unless departure_ratio says so."""
    texture = textures["rectangles"]
    offsets = [START_M + 0.05 * k for k in range(1, 7)] + [START_M] * 2
    frames = [render_view(texture, x, noise_seed=i) for i, x in enumerate(offsets)]
    verdicts = {}
    for ratio in (0.1, 0.75, 1.0):  # 0.75 is the default
        recognizer = _recognizer_with_query(query_views["rectangles"], departure_ratio=ratio)
        verdicts[ratio] = [recognizer.update(frame).revisit for frame in frames]
    assert not any(verdicts[0.1]) and not any(verdicts[0.75])
    assert any(verdicts[1.0])  # a plain "once below the threshold": a few cm of drift at the start fires


def test_n_features_bounds_the_descriptors(query_views):
    recognizer = _recognizer_with_query(query_views["rectangles"], n_features=200)
    similarity, _, n_descriptors = recognizer.score(query_views["rectangles"])
    assert 150 <= n_descriptors <= 210 and recognizer.n_query_descriptors == n_descriptors
    assert similarity >= 0.99


# ---------------------------------------------------------------------------------------- whole loops


def _fly_loop(strip, perimeter_m, **kwargs):
    recognizer = _recognizer_with_query(render_view(strip, START_M, noise_seed=0), **kwargs)
    results = []
    k = 1
    while k * STEP_M <= perimeter_m + 0.5 * view_width_m():
        results.append(recognizer.update(render_view(strip, START_M + k * STEP_M, noise_seed=k)))
        k += 1
    return recognizer, results


@pytest.mark.parametrize("name", ["blobs", "bricks"])  # rectangles fly in the mixed loop below
def test_a_loop_around_the_structure_fires_once_near_its_end(name):
    perimeter = 8.0  # a 2 m x 2 m block at 1 m standoff, unrolled
    texture = FAMILIES[name]((640, round(perimeter / METRES_PER_TEXEL)), seed=3)
    recognizer, results = _fly_loop(loop_strip(texture, perimeter), perimeter)
    fired = [k for k, r in enumerate(results, start=1) if r.revisit]
    steps_per_loop = perimeter / STEP_M
    assert len(fired) == 1, [round(r.similarity, 3) for r in results]
    assert steps_per_loop - 4 <= fired[0] <= steps_per_loop + 1
    assert 0.05 < recognizer.threshold < 0.6
    assert all(isinstance(r, SceneResult) and 0.0 <= r.similarity <= 1.0 for r in results)


def test_a_loop_of_mixed_surfaces_fires_once_near_its_end():
    faces = [
        blobs((640, 1000), 21),
        rectangles((640, 1000), 22),
        bricks((640, 1000), 23),
        blobs((640, 1000), 24),
    ]
    perimeter = 8.0
    _, results = _fly_loop(loop_strip(np.concatenate(faces, axis=1), perimeter), perimeter)
    fired = [k for k, r in enumerate(results, start=1) if r.revisit]
    assert len(fired) == 1
    assert fired[0] >= perimeter / STEP_M - 4


def test_set_query_starts_a_new_loop(textures, query_views):
    texture = textures["blobs"]
    recognizer = _recognizer_with_query(query_views["blobs"])
    for k in range(1, 8):
        recognizer.update(render_view(texture, START_M + 0.25 * k, noise_seed=k))
    assert recognizer.threshold != 0.6 and recognizer.update(query_views["blobs"]).revisit

    recognizer.set_query(render_view(texture, START_M + 1.5, noise_seed=30))
    assert recognizer.has_query and recognizer.scores == () and recognizer.threshold == 0.6
    result = recognizer.update(render_view(texture, START_M + 1.5, noise_seed=31))
    assert result.similarity > 0.6 and not result.departed and not result.revisit
    assert recognizer.scores == (result.similarity,)


# ------------------------------------------------------------------------------- blank and bad inputs


@pytest.mark.parametrize(
    "blank",
    [
        np.full((HEIGHT, WIDTH, 3), 128, np.uint8),
        np.zeros((HEIGHT, WIDTH), np.uint8),
        np.full((8, 8, 3), 200, np.uint8),
        np.zeros((0, 0, 3), np.uint8),
    ],
    ids=["grey", "black", "tiny", "empty"],
)
def test_textureless_candidate_scores_zero_and_is_not_recorded(textures, query_views, blank):
    recognizer = _recognizer_with_query(query_views["blobs"])
    recognizer.update(render_view(textures["blobs"], START_M + STEP_M, noise_seed=1))
    before = (recognizer.scores, recognizer.threshold)
    assert recognizer.score(blank) == (0.0, 0, 0)
    result = recognizer.update(blank)
    assert result == SceneResult(0.0, 0.6, False, 0, 0, False, featureless=True)
    assert (recognizer.scores, recognizer.threshold) == before


def test_a_handful_of_descriptors_counts_as_featureless(query_views):
    speck = np.full((HEIGHT, WIDTH, 3), 128, np.uint8)
    speck[200:204, 400:404] = 20  # one tiny dark square: a few keypoints across the pyramid
    recognizer = _recognizer_with_query(query_views["blobs"])
    result = recognizer.update(speck)
    assert 0 < result.n_descriptors < recognizer.min_descriptors
    assert not result.revisit and recognizer.scores == ()
    trusting = _recognizer_with_query(query_views["blobs"], min_descriptors=1)
    assert trusting.update(speck).n_descriptors == result.n_descriptors
    assert len(trusting.scores) == 1


def test_textureless_query_never_fires(textures):
    recognizer = _recognizer_with_query(np.full((HEIGHT, WIDTH, 3), 90, np.uint8))
    assert recognizer.has_query and recognizer.n_query_descriptors == 0
    results = [recognizer.update(render_view(textures["blobs"], START_M, noise_seed=k)) for k in range(8)]
    assert all(r.similarity == 0.0 and r.n_matches == 0 and not r.revisit for r in results)
    assert results[0].n_descriptors > 300
    assert recognizer.scores == () and recognizer.threshold == 0.6


def test_misuse_raises_clear_errors(query_views):
    recognizer = SceneRecognizer()
    assert not recognizer.has_query
    with pytest.raises(RuntimeError, match="set_query"):
        recognizer.update(query_views["blobs"])
    with pytest.raises(RuntimeError, match="set_query"):
        recognizer.score(query_views["blobs"])
    with pytest.raises(TypeError, match="uint8"):
        recognizer.set_query(query_views["blobs"].astype(np.float32))
    with pytest.raises(ValueError, match="shape"):
        recognizer.set_query(np.zeros((4, 4, 2), np.uint8))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_features": 0},
        {"horizon": 0},
        {"initial_threshold": 1.5},
        {"min_departure_frames": 0},
        {"departure_ratio": 0.0},
        {"max_distance": 300},
        {"ratio": 1.5},
        {"min_descriptors": 0},
    ],
)
def test_bad_parameters_are_rejected(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        SceneRecognizer(**kwargs)
