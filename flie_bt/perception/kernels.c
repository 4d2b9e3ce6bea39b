/* Perception's compiled kernels (flie_bt/perception/kernels.py loads them with ctypes).

   flie_voxel_filter: flie_bt.perception.cloud's depth filter in one pass over the frame.
   flie_hamming_matches: flie_bt.perception.scene's unique matches, from the descriptors.
   Both compute what the numpy paths compute, in the same float32 arithmetic where those decide
   (bounds, voxel keys, the ratio test); compiled with -ffp-contract=off so no product is fused. */

#include <stdint.h>
#include <string.h>

/* On x86-64 Linux each kernel is compiled three times, for x86-64-v3 (AVX2, POPCNT: most CPUs since
   2013), for POPCNT alone and for the baseline, and the loader picks one for the CPU it runs on (an
   ifunc): the vectorised loops run ~2x faster on 8 lanes, the popcounts ~4x (without POPCNT the
   matcher is slower than numpy's), and a cached library stays right on any x86-64 machine. All three
   compute bit for bit the same (no float reduction is vectorised; -ffp-contract=off, so no FMA
   either); -DFLIE_NO_CLONES builds the baseline alone (the tests compare; kernels.py falls back to it
   for a compiler without target_clones). */
#if defined(__x86_64__) && defined(__linux__) && defined(__GNUC__) && !defined(FLIE_NO_CLONES)
#define FLIE_CLONES __attribute__((target_clones("arch=x86-64-v3", "popcnt", "default")))
#else
#define FLIE_CLONES
#endif

/* floor of a float known to lie well inside int range, exact, and vectorisable (no SSE4.1 needed). */
static inline int32_t floor_i(float x) {
  int32_t t = (int32_t)x;
  return t - (x < (float)t);
}

/* One row's voxel keys, image order: the bin of each kept pixel, a trash slot nbins + (u & 15) for
   the others (rejected, NaN, Inf, 0). ground: test world z > ground (z * g > c, g = g_row + ga[u] in
   float32) on this row. Branch-free, so the compiler vectorises it. */
static inline void row_keys(const float *restrict src, int32_t w, const float *restrict ax,
    const float *restrict hi, float lo, float byv, float inv_leaf, int ground, double grow,
    const double *restrict ga, float c, int32_t wx, int32_t wy, int32_t konst, int32_t nbins,
    int32_t *restrict key, float *restrict xs, float *restrict ys, float *restrict zs) {
  for (int32_t u = 0; u < w; ++u) {
    float z = src[u];
    int32_t ok = (z >= lo) & (z <= hi[u]);
    if (ground) ok &= z * (float)(grow + ga[u]) > c;
    float zk = ok ? z : 0.0f;
    float x = zk * ax[u], y = zk * byv;
    int32_t k = floor_i(x) * wx + floor_i(y) * wy + floor_i(zk * inv_leaf) + konst;
    ok &= (uint32_t)k < (uint32_t)nbins;  /* always, by the key ranges; kept for memory safety */
    key[u] = ok ? k : nbins + (u & 15);
    xs[u] = x;
    ys[u] = y;
    zs[u] = zk;
  }
}

/* The centroids of the occupied voxels of a (h, w) float32 depth frame, optical frame, in bin order:
   out[i] = (sum x * leaf / n, sum y * leaf / n, sum z / n), x and y in voxels (float32 z * ax, z * by).
   row_mode[v]: 0 the ground mask rejects the row, 1 accepts it, 2 test its pixels. Pixels are summed
   in the scatter order of cloud._scatter_block (block columns; consecutive adds hit different voxels,
   so none waits on the one before), as cloud._centroids sums them, and into the same float64 sums
   (z + pack, the count riding on the sum of z; x; y): the same centroids, bit for bit. acc
   ((nbins + 16) x 3 doubles) and occupied ((nbins + 16 + 63) / 64 words) are all zero on entry and
   are left so. Returns the count. */
FLIE_CLONES int64_t flie_voxel_filter(const float *depth, int32_t h, int32_t w, const float *ax, const float *hi,
    float lo, const float *by, float inv_leaf, const uint8_t *row_mode, const double *g_row,
    const double *ga, float c, int32_t wx, int32_t wy, int32_t konst, int32_t nbins, int32_t block,
    double *restrict acc, uint64_t *restrict occupied, int32_t *key, float *xs, float *ys, float *zs,
    double leaf, double pack, double *restrict out) {
  const int32_t nq = w / block;
  for (int32_t v = 0; v < h; ++v) {
    if (row_mode[v] == 0) continue;
    if (row_mode[v] == 2)
      row_keys(depth + (int64_t)v * w, w, ax, hi, lo, by[v], inv_leaf, 1, g_row[v], ga, c, wx, wy,
          konst, nbins, key, xs, ys, zs);
    else
      row_keys(depth + (int64_t)v * w, w, ax, hi, lo, by[v], inv_leaf, 0, 0.0, ga, c, wx, wy, konst,
          nbins, key, xs, ys, zs);
    for (int32_t q = 0; q < nq; ++q) {
      for (int32_t r = 0; r < block; ++r) {
        const int32_t u = r * nq + q;
        const int32_t k = key[u];
        double *a = acc + 3 * (int64_t)k;
        if (a[0] == 0.0) occupied[k >> 6] |= (uint64_t)1 << (k & 63);
        a[0] += (double)zs[u] + pack;
        a[1] += xs[u];
        a[2] += ys[u];
      }
    }
  }
  int64_t m = 0;
  const int32_t nwords = (nbins + 16 + 63) / 64;
  for (int32_t i = 0; i < nwords; ++i) {
    uint64_t bits = occupied[i];
    if (!bits) continue;
    occupied[i] = 0;
    while (bits) {
      const int64_t k = (int64_t)i * 64 + __builtin_ctzll(bits);
      bits &= bits - 1;
      double *a = acc + 3 * k;
      if (k < nbins) {
        const double n = (double)(int64_t)(a[0] / pack + 0.25); /* floor: positive */
        out[3 * m] = a[1] * leaf / n;
        out[3 * m + 1] = a[2] * leaf / n;
        out[3 * m + 2] = (a[0] - n * pack) / n;
        ++m;
      }
      a[0] = a[1] = a[2] = 0.0;
    }
  }
  return m;
}

/* scene.SceneRecognizer's unique matches between ORB descriptors (32 bytes a row; n candidates, m
   query rows), computed from the Hamming distances themselves (popcount of the XOR) in one pass, no
   n x m matrix: a candidate row i counts when its nearest query row j (the first of the row's nearest)
   has no nearer candidate (the cross-check), d <= max_distance and, with ratio > 0 and m > 1,
   2 d < ratio * 2 d2 in float32 (d2 the distance of the row's second nearest, another query row);
   each query row counts once. colmin, dist (m), best, second (n) and seen (m) are work space.
   scene._unique_matches counts the same from the float32 products of the numpy path. */
FLIE_CLONES int32_t flie_hamming_matches(const uint8_t *restrict cand, int32_t n,
    const uint8_t *restrict query, int32_t m, int32_t max_distance, float ratio,
    int32_t *restrict colmin, int32_t *restrict dist, int32_t *restrict best, int32_t *restrict second,
    uint8_t *restrict seen) {
  for (int32_t j = 0; j < m; ++j) colmin[j] = 257;
  for (int32_t i = 0; i < n; ++i) {
    uint64_t c[4];
    memcpy(c, cand + 32 * (int64_t)i, 32);
    for (int32_t j = 0; j < m; ++j) {
      uint64_t q[4];
      memcpy(q, query + 32 * (int64_t)j, 32);
      const int32_t d = __builtin_popcountll(c[0] ^ q[0]) + __builtin_popcountll(c[1] ^ q[1]) +
                        __builtin_popcountll(c[2] ^ q[2]) + __builtin_popcountll(c[3] ^ q[3]);
      dist[j] = d;
      colmin[j] = d < colmin[j] ? d : colmin[j];
    }
    int32_t low = 1 << 30; /* d << 15 | j: the smallest is the nearest, leftmost */
    for (int32_t j = 0; j < m; ++j) {
      const int32_t code = (dist[j] << 15) | j;
      low = code < low ? code : low;
    }
    const int32_t jbest = low & 0x7FFF;
    int32_t next = 1 << 30; /* the other rows' nearest (two loops: both vectorise) */
    for (int32_t j = 0; j < jbest; ++j) next = dist[j] < next ? dist[j] : next;
    for (int32_t j = jbest + 1; j < m; ++j) next = dist[j] < next ? dist[j] : next;
    best[i] = low;
    second[i] = next;
  }
  memset(seen, 0, (size_t)m);
  int32_t count = 0;
  for (int32_t i = 0; i < n; ++i) {
    const int32_t d = best[i] >> 15, j = best[i] & 0x7FFF;
    if (d > colmin[j] || d > max_distance) continue;
    if (ratio > 0.0f && m > 1 && !((float)(2 * d) < ratio * (float)(2 * second[i]))) continue;
    count += !seen[j];
    seen[j] = 1;
  }
  return count;
}
