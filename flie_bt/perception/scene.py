"""ORB scene recognition: has the MAV come back to the view it started the inspection loop from?

The paper (section 2, "Scene Recognition") takes a query image I_q at the start of each inspection loop and
scores every later candidate I_c with

    γ_similarity = n_matches / n_descriptors(I_c)  ≥  γ̄_threshold,

where γ̄_threshold starts at 0.6 and becomes the arithmetic mean of the first N (= 6) scores of the loop.
A revisit tells the planner to add the vertical step (the loop is closed). The paper leaves three things
open; this module fixes them as follows (all are constructor parameters).

*Unique matches.* Candidate and query descriptors are matched one-to-one: a pair counts when each is the
other's nearest neighbour in Hamming distance (a cross-check), the distance is at most ``max_distance``
bits, and, when ``ratio`` is set, the candidate's best match is clearly better than its second best
(Lowe's ratio test). The cross-check makes n_matches <= n_descriptors, so γ lies in [0, 1], and an image
scored against itself gives γ = 1; the distance cap and the ratio test keep the chance matches between
unrelated textures (a random 256-bit pair differs in ~128 bits) out of the count.

*The departure guard.* The frames right after I_q look like I_q and would fire at once. A revisit can only
fire once the view has *left* the start: at least ``min_departure_frames`` scored candidates since I_q (by
default the horizon, so the threshold has settled first) and some candidate since I_q (or since the last
revisit) scored below ``departure_ratio`` x threshold. The margin below the threshold is a hysteresis:
a vehicle hovering at the start, whose scores jitter around the threshold, does not count as having left.
After a revisit fires the guard closes again until the view leaves once more, so one return to the start
fires once.

*Textureless frames.* A candidate with fewer than ``min_descriptors`` descriptors (a blank wall, a dark
or blurred frame; ORB finds nothing), or any candidate while the query itself has too few, carries no
evidence about the scene: it is reported with similarity 0.0 (when it has no descriptors at all) and
revisit False, and it is *not* recorded, so it neither moves the threshold nor opens the guard. The rule
lives in one method, ``SceneRecognizer._featureless``, which marks the result ``featureless``: the
fallback for a dark or blurred camera (a full turn of the heading since I_q, issue 7) is SceneRecog's, which
knows the capture poses.

The module is pure (numpy and OpenCV, and a C kernel). The matches are counted in one compiled pass
(``flie_hamming_matches`` in ``kernels.c``): each candidate descriptor's Hamming distance to every query
descriptor by popcount of their XOR, its nearest and second nearest and every query descriptor's nearest
tracked on the way, no distance matrix stored. Without a C compiler (or with ``compiled=False``) numpy
counts the same matches from one float32 matrix product (BLAS runs it near the core's peak, about three
times faster than OpenCV's brute-force Hamming matcher with cross-check on a single core; the kernel
twice as fast again), the descriptors' 256 bits packed two to a float, so the product is half as long as
one over ±1-unpacked bits; see ``SceneRecognizer._packed_product`` for why it is exact.

Feed it one candidate per view pose (the paper scores each inspection view), not one per control tick:
the horizon counts candidates, so twenty frames of hovering would fill it with copies of one view.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from flie_bt.perception import kernels

__all__ = ["SceneRecognizer", "SceneResult"]


@dataclass(frozen=True)
class SceneResult:
    """One candidate's verdict: its score, the threshold it was compared with, and the guard's state.

    ``departed`` is whether the departure guard was open when this candidate was judged (a revisit implies
    it); ``n_descriptors`` and ``n_matches`` are the candidate's counts behind ``similarity``.
    """

    similarity: float
    threshold: float
    revisit: bool
    n_descriptors: int
    n_matches: int
    departed: bool
    featureless: bool = False  # too few descriptors on the candidate or the query: no evidence either way


@dataclass(frozen=True)
class _Features:
    """ORB descriptors of one image: (n, 32) uint8, 256 bits a row."""

    descriptors: np.ndarray

    @property
    def count(self) -> int:
        return int(self.descriptors.shape[0])


# A descriptor's 256 bits in np.unpackbits order, taken in pairs (h, l) = bits (2k, 2k + 1): the h bits
# of a byte are 0xAA, the l bits 0x55.
_PAIR_BITS = (0xAA, 0x55)
_POPCOUNT = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(axis=1).astype(np.float32)
_PACKED_WIDTH = 128 + 2  # a packed row: the bit pairs, then two popcount columns
_DIGIT_MASK = 0x1FF << 7  # bits 7-15 of a packed product: 128 (256 - Hamming distance)
_MAX_KERNEL_QUERY = 1 << 15  # the kernel codes a query row in 15 bits


class SceneRecognizer:
    """Scores candidate images against the loop's query image and decides when the loop has closed.

    Parameters (paper table 1 for the first three):
        n_features: ORB keypoints per image (``cv2.ORB_create(nfeatures=...)``).
        horizon: N, the number of scores whose mean becomes the threshold.
        initial_threshold: the threshold until N scores exist.
        min_departure_frames: scored candidates after I_q before a revisit may fire (None: ``horizon``).
        departure_ratio: the view has left the start once a score falls below this fraction of the
            threshold (1.0 is "below the threshold"; less adds hysteresis against jitter at the start).
        max_distance: largest Hamming distance (bits, of 256) of a counted match.
        ratio: Lowe's ratio: best distance must be < ratio x second best (None disables the test).
        min_descriptors: fewer descriptors than this on the candidate or the query make it featureless.
        orb_options: further keyword arguments for ``cv2.ORB_create`` (e.g. ``nlevels``, ``fastThreshold``).
        packed: match on the packed product (:meth:`_packed_product`); False multiplies ±1-unpacked bits
            (the previous path, twice the work: ``benchmarks/perception.py`` times one against the other).
        compiled: count the matches in the C kernel when it builds; False runs the numpy path, the
            product ``packed`` selects (the same matches).
    """

    def __init__(
        self,
        n_features: int = 1000,
        horizon: int = 6,
        initial_threshold: float = 0.6,
        *,
        min_departure_frames: int | None = None,
        departure_ratio: float = 0.75,
        max_distance: int = 64,
        ratio: float | None = 0.8,
        min_descriptors: int = 10,
        orb_options: Mapping[str, Any] | None = None,
        packed: bool = True,
        compiled: bool = True,
    ) -> None:
        if n_features < 1:
            raise ValueError(f"n_features must be >= 1, got {n_features}")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if not 0.0 <= initial_threshold <= 1.0:
            raise ValueError(f"initial_threshold must be in [0, 1], got {initial_threshold}")
        if min_departure_frames is None:
            min_departure_frames = horizon
        if min_departure_frames < 1:
            raise ValueError(f"min_departure_frames must be >= 1, got {min_departure_frames}")
        if not 0.0 < departure_ratio <= 1.0:
            raise ValueError(f"departure_ratio must be in (0, 1], got {departure_ratio}")
        if not 0 <= max_distance <= 256:
            raise ValueError(f"max_distance must be in [0, 256], got {max_distance}")
        if ratio is not None and not 0.0 < ratio <= 1.0:
            raise ValueError(f"ratio must be in (0, 1] or None, got {ratio}")
        if min_descriptors < 1:
            raise ValueError(f"min_descriptors must be >= 1, got {min_descriptors}")
        self.n_features = int(n_features)
        self.horizon = int(horizon)
        self.initial_threshold = float(initial_threshold)
        self.min_departure_frames = int(min_departure_frames)
        self.departure_ratio = float(departure_ratio)
        self.max_distance = int(max_distance)
        self.ratio = None if ratio is None else float(ratio)
        self.min_descriptors = int(min_descriptors)
        self._orb = cv2.ORB_create(nfeatures=self.n_features, **dict(orb_options or {}))
        self.packed = bool(packed)
        self.compiled = bool(compiled)
        self._query: _Features | None = None
        self._query_rows = np.empty((0, _PACKED_WIDTH), np.float32)
        self._query_bit_counts = (0, 0)
        self._product = np.empty(0, np.float32)  # reused (n_candidate x n_query) buffer
        self._work = np.empty(0, np.int32)  # the kernel's work space, reused
        self._scores: list[float] = []
        self._threshold = self.initial_threshold
        self._departed = False
        self._lowest_since_armed = math.inf

    # ------------------------------------------------------------------ loop state

    @property
    def has_query(self) -> bool:
        """Whether a loop has been started with :meth:`set_query`."""
        return self._query is not None

    @property
    def n_query_descriptors(self) -> int:
        """Descriptors found on the query image (0 before :meth:`set_query` or on a blank query)."""
        return 0 if self._query is None else self._query.count

    @property
    def threshold(self) -> float:
        """γ̄_threshold now: the initial value until ``horizon`` scores exist, then their mean."""
        return self._threshold

    @property
    def departed(self) -> bool:
        """Whether the departure guard is open: the view left the start since I_q (or the last revisit)."""
        return self._departed

    @property
    def scores(self) -> tuple[float, ...]:
        """The similarities recorded in this loop, oldest first (featureless candidates are not recorded)."""
        return tuple(self._scores)

    def set_query(self, image: np.ndarray) -> None:
        """Start a loop: ``image`` becomes I_q; the threshold, the history and the guard are reset."""
        self._start_loop(self._features(image))

    def _start_loop(self, query: _Features) -> None:
        self._query = query
        # I_q's side of the product, made once a loop: packed rows, or ±1 rows for packed=False.
        self._query_rows = (_query_rows if self.packed else _signs)(query.descriptors)
        self._query_bit_counts = _bit_counts(query.descriptors)
        self._scores = []
        self._threshold = self.initial_threshold
        self._departed = False
        self._lowest_since_armed = math.inf

    # ------------------------------------------------------------------ scoring

    def score(self, image: np.ndarray) -> tuple[float, int, int]:
        """(γ_similarity, n_matches, n_descriptors of the candidate) against I_q; changes no state.

        A candidate without descriptors scores 0.0. Raises RuntimeError before :meth:`set_query`.
        """
        query = self._require_query()
        candidate = self._features(image)
        n_matches = self._count_matches(candidate, query)
        n_descriptors = candidate.count
        similarity = n_matches / n_descriptors if n_descriptors else 0.0
        return similarity, n_matches, n_descriptors

    def update(self, image: np.ndarray) -> SceneResult:
        """Score one candidate, update the dynamic threshold and the departure guard, report a revisit.

        The candidate's score joins the history first, so the N-th score is already compared with the mean
        of the first N. Raises RuntimeError before :meth:`set_query`; never raises on a blank image.
        """
        similarity, n_matches, n_descriptors = self.score(image)
        if n_descriptors < self.min_descriptors or self.n_query_descriptors < self.min_descriptors:
            return self._featureless(similarity, n_matches, n_descriptors)

        self._scores.append(similarity)
        if len(self._scores) == self.horizon:
            self._threshold = math.fsum(self._scores) / self.horizon
        self._lowest_since_armed = min(self._lowest_since_armed, similarity)
        if (
            not self._departed
            and len(self._scores) >= self.min_departure_frames
            and self._lowest_since_armed < self.departure_ratio * self._threshold
        ):
            self._departed = True

        departed = self._departed
        revisit = departed and similarity >= self._threshold
        if revisit:  # close the guard: the next revisit needs the view to leave the start again
            self._departed = False
            self._lowest_since_armed = math.inf
        return SceneResult(similarity, self._threshold, revisit, n_descriptors, n_matches, departed)

    def _featureless(self, similarity: float, n_matches: int, n_descriptors: int) -> SceneResult:
        """Verdict on a candidate that carries no evidence (too few descriptors on it or on I_q).

        It never fires and is not recorded: the threshold and the guard stay as they are; the result is
        marked ``featureless`` so that the caller can apply a rule that needs more than images
        (SceneRecog closes the loop on geometry: the heading turned through a full loop since I_q).
        """
        return SceneResult(
            similarity, self._threshold, False, n_descriptors, n_matches, self._departed, featureless=True
        )

    # ------------------------------------------------------------------ ORB and matching

    def _require_query(self) -> _Features:
        if self._query is None:
            raise RuntimeError("SceneRecognizer: call set_query() before scoring candidates")
        return self._query

    def _features(self, image: np.ndarray) -> _Features:
        """ORB descriptors of an RGB/RGBA/grayscale uint8 image (none for a blank image)."""
        gray = _to_gray(image)
        descriptors = None
        if gray.size:  # OpenCV asserts on an empty image; an empty frame is simply featureless
            _, descriptors = self._orb.detectAndCompute(gray, None)
        if descriptors is None or len(descriptors) == 0:
            return _Features(np.empty((0, 32), np.uint8))
        return _Features(descriptors)

    def _count_matches(self, candidate: _Features, query: _Features) -> int:
        """Unique matches: mutual nearest neighbours within ``max_distance``, passing the ratio test."""
        if candidate.count == 0 or query.count == 0:
            return 0
        lib = kernels.library() if self.compiled and query.count < _MAX_KERNEL_QUERY else None
        if lib is not None:
            return self._kernel_matches(lib, candidate.descriptors, query.descriptors)
        if self.packed and self._packing_is_exact(candidate.descriptors):
            keys = self._packed_product(candidate.descriptors).view(np.int32)
            keys, top, scale = np.bitwise_and(keys, _DIGIT_MASK, out=keys), 128 * 256, 128
        else:
            signs_q = _signs(query.descriptors) if self.packed else self._query_rows
            keys = _signs(candidate.descriptors) @ signs_q.T  # 256 - 2 x distance, exact in float32
            top, scale = 256, 2
        return _unique_matches(keys, top, scale, self.max_distance, self.ratio)

    def _packing_is_exact(self, candidate: np.ndarray) -> bool:
        """Whether the packed product's junk sums stay in their digits: Z <= 127 and X <= 126 (see
        :meth:`_packed_product`). Z is at most the candidate's count of set h bits and the query row's of
        set l bits, X the same with h and l swapped; only rows with (almost) all 128 set reach the bounds,
        which ORB never makes (about half its bits are set), and then the ±1 product is used."""
        query_low, query_high = self._query_bit_counts
        if query_low <= 127 and query_high <= 126:
            return True
        high, low = (_POPCOUNT[np.bitwise_and(candidate, bits)].sum(axis=1).max() for bits in _PAIR_BITS)
        return min(high, query_low) <= 127 and min(low, query_high) <= 126

    def _kernel_matches(self, lib: Any, candidate: np.ndarray, query: np.ndarray) -> int:
        """The unique matches of :meth:`_count_matches`, counted in C (``flie_hamming_matches``)."""
        n, m = len(candidate), len(query)
        if self._work.size < 4 * (n + m):
            self._work = np.empty(4 * (n + m), np.int32)
        work = self._work.ctypes.data
        colmin, dist, best, second = (work + 4 * k for k in (0, m, 2 * m, 2 * m + n))
        seen = work + 4 * (2 * m + 2 * n)
        ratio = 0.0 if self.ratio is None else self.ratio
        cand, qry = np.ascontiguousarray(candidate), np.ascontiguousarray(query)
        return int(
            lib.flie_hamming_matches(
                cand.ctypes.data,
                n,
                qry.ctypes.data,
                m,
                self.max_distance,
                ratio,
                colmin,
                dist,
                best,
                second,
                seen,
            )
        )

    def _packed_product(self, candidate: np.ndarray) -> np.ndarray:
        """The packed product of every candidate x query pair, float32, in a reused buffer: bits 7-15
        of each float's bit pattern are 128 (256 - Hamming distance).

        Two bits (h, l) of a candidate row become one float ``h + 256 l``; the query's matching pair
        becomes ``256 h' + l'``, and two more columns carry the popcounts p, p' and a bias. A row of the
        product is then, per pair, 65536 l h' + 256 (h h' + l l') + h l' summed, plus 2^23 + 128 (256 - p')
        - 128 p:

            2^23 + 65536 X + 128 (256 - d) + Z,   d = p + p' - 2 (h h' + l l' summed) = Hamming distance,

        with X = sum l h' <= 126 and Z = sum h l' <= 127 (:meth:`_packing_is_exact`). Every partial sum
        is an integer below 2^24, so float32 holds it exactly in any summation order; the result lies in
        [2^23, 2^24), where a float32's low 23 bits are the integer's own, so bits 7-15 of the float's bit
        pattern are 128 (256 - d) (256 - d <= 256 < 512): one mask, no conversion. Half the multiply-adds
        of the ±1 product.
        """
        n, m = len(candidate), len(self._query_rows)
        if self._product.size < n * m:
            self._product = np.empty(n * m, np.float32)
        return np.matmul(
            _candidate_rows(candidate), self._query_rows.T, out=self._product[: n * m].reshape(n, m)
        )


def _candidate_rows(descriptors: np.ndarray) -> np.ndarray:
    """The candidate side of the packed product: ``h + 256 l`` per bit pair, 1, p."""
    rows = np.empty((len(descriptors), _PACKED_WIDTH), np.float32)
    bits = np.unpackbits(descriptors, axis=1)
    rows[:, :-2] = bits.view("<u2")  # h + 256 l
    rows[:, -2] = 1.0
    rows[:, -1] = _popcounts(bits)
    return rows


def _query_rows(descriptors: np.ndarray) -> np.ndarray:
    """The query side of the packed product: ``256 h + l`` per bit pair, 2^23 + 128 (256 - p), -128."""
    rows = np.empty((len(descriptors), _PACKED_WIDTH), np.float32)
    bits = np.unpackbits(descriptors, axis=1)
    rows[:, :-2] = bits.view(">u2")  # 256 h + l
    rows[:, -2] = 2.0**23 + 128.0 * (256.0 - _popcounts(bits))
    rows[:, -1] = -128.0
    return rows


_BYTES, _SHORTS, _EIGHT, _FORTY_EIGHT = (
    np.uint64(x) for x in (0x00FF00FF00FF00FF, 0x0001000100010001, 8, 48)
)


def _popcounts(bits: np.ndarray) -> np.ndarray:
    """Set bits per row of np.unpackbits' (n, 256) 0/1 bytes, as uint64: the rows' 32 words summed (each
    byte lane counts to <= 32), the lanes paired into 16 bits (<= 64) and summed by one multiply (<= 256).
    A third of ``_POPCOUNT[descriptors].sum(axis=1)``'s time."""
    lanes = bits.view(np.uint64).sum(axis=1, dtype=np.uint64)
    return (((lanes & _BYTES) + ((lanes >> _EIGHT) & _BYTES)) * _SHORTS) >> _FORTY_EIGHT


def _bit_counts(descriptors: np.ndarray) -> tuple[int, int]:
    """The most l bits and the most h bits set in any row (0, 0 without rows)."""
    if len(descriptors) == 0:
        return 0, 0
    high, low = (int(_POPCOUNT[np.bitwise_and(descriptors, bits)].sum(axis=1).max()) for bits in _PAIR_BITS)
    return low, high


def _signs(descriptors: np.ndarray) -> np.ndarray:
    """Descriptors unpacked to ±1 float32 rows: their product is 256 - 2 x Hamming distance."""
    return 2.0 * np.unpackbits(descriptors, axis=1).astype(np.float32) - 1.0


def _unique_matches(keys: np.ndarray, top: int, scale: int, max_distance: int, ratio: float | None) -> int:
    """Unique matches from ``keys = top - scale x Hamming distance`` per candidate x query pair (the ±1
    product: 256 - 2 d; the packed one: 128 (256 - d)); ``keys`` is overwritten."""
    rows = np.arange(keys.shape[0])
    best = np.argmax(keys, axis=1)  # candidate -> its nearest query descriptor
    best_key = keys[rows, best]
    # Cross-check: the query descriptor's own nearest candidate is this one. A column maximum (cheaper
    # than a column argmax) and a final count of distinct query descriptors keep ties one-to-one.
    keep = best_key >= keys.max(axis=0)[best]
    half_scale = scale // 2
    twice_best = ((top - best_key) // half_scale).astype(np.float32)  # 2 d, exact
    keep &= twice_best / 2.0 <= max_distance
    if ratio is not None and keys.shape[1] > 1:
        keys[rows, best] = np.iinfo(keys.dtype).min if keys.dtype.kind == "i" else -np.inf
        twice_second = ((top - keys.max(axis=1)) // half_scale).astype(np.float32)
        keep &= twice_best < ratio * twice_second  # in float32, as the ±1 product always did
    return int(np.unique(best[keep]).size)


def _to_gray(image: np.ndarray) -> np.ndarray:
    """8-bit grayscale view of an HxW, HxWx1, HxWx3 (RGB) or HxWx4 (RGBA) uint8 image."""
    array = np.asarray(image)
    if array.dtype != np.uint8:
        raise TypeError(f"SceneRecognizer expects a uint8 image, got dtype {array.dtype}")
    if array.ndim in (2, 3) and array.size == 0:
        return np.zeros((0, 0), np.uint8)
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim == 2:
        return np.ascontiguousarray(array)
    if array.ndim == 3 and array.shape[2] == 3:
        return cv2.cvtColor(np.ascontiguousarray(array), cv2.COLOR_RGB2GRAY)
    if array.ndim == 3 and array.shape[2] == 4:
        return cv2.cvtColor(np.ascontiguousarray(array), cv2.COLOR_RGBA2GRAY)
    raise ValueError(f"SceneRecognizer expects an HxW or HxWx{{1,3,4}} image, got shape {array.shape}")
