// The radix sort of the LBVH's Morton codes (step 2 of the LBVH after T.
// Karras, "Maximizing Parallelism in the Construction of BVHs, Octrees, and
// k-d Trees", High Performance Graphics 2012, which sorts the codes by
// radix too).
//
// A stable MSD radix sort of (code, id) pairs (sort_part): the whole array
// scattered once by the codes' top 11 bits (histograms and scatters per
// chunk in parallel, chunk-major offsets keeping it stable), then each
// bucket, a 1/2048 of the centroid box, sorted by the next bits where it
// lies, in cache, in parallel (8-bit digits, insertion sort below 33
// pairs; a digit equal for all skipped; a bucket still large, as a tiny
// dense mesh in a huge box gives, takes another parallel level). Ids start
// in order, so equal codes end up ordered by id. Keys and ids are separate
// arrays; the sorted ids are Bvh::prim_indices.
#include "accel/lbvh/radix_sort.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace canopy::lbvh {
namespace {

// Stable MSD radix sort of (63-bit key, id) pairs by the key. sort_part
// orders `len` pairs in (ka, va) by key bits [0, hi_bit), the bits above
// being equal across them, with (kb, vb) as scratch of the same size: it
// distributes them into kb, vb by their next digit (11 bits for a part of
// more than kParallelSort pairs, counted and scattered in parallel chunks
// whose chunk-major offsets keep it stable; 8 bits, in cache, below), sorts
// each bucket the same way (in parallel for a large part) and copies the
// result back. A digit equal for every pair is skipped without a scatter;
// at most kInsertionRun pairs take an insertion sort (stable: an element
// moves only past greater keys). So the whole array is scattered once by the
// top 11 bits, and each bucket (a 1/2048 of the centroid box) is sorted
// where it lies, in cache; a part still large (a tiny dense mesh inside a
// huge box) gets another parallel level.
constexpr size_t kInsertionRun = 32;
constexpr size_t kParallelSort = size_t(1) << 15;

}  // namespace

// With copy_back false the result may instead be left in (kb, vb): the
// return value says where it is (true: in b).
bool sort_part(uint64_t* ka, uint32_t* va, uint64_t* kb, uint32_t* vb, size_t len, int hi_bit, bool copy_back) {
    if (len <= kInsertionRun) {
        for (size_t a = 1; a < len; ++a) {
            const uint64_t key = ka[a];
            const uint32_t id = va[a];
            size_t b = a;
            for (; b > 0 && ka[b - 1] > key; --b) {
                ka[b] = ka[b - 1];
                va[b] = va[b - 1];
            }
            ka[b] = key;
            va[b] = id;
        }
        return false;
    }
    const bool parallel = len > kParallelSort;
    for (;;) {
        if (hi_bit <= 0) return false;  // equal keys: already in id order
        const int bits = std::min(parallel ? 11 : 8, hi_bit);
        const int shift = hi_bit - bits;
        const size_t buckets = size_t(1) << bits;
        const uint64_t mask = buckets - 1;
        const int threads = std::max(1, tbb::this_task_arena::max_concurrency());
        const size_t chunks = parallel ? std::min<size_t>(size_t(2) * threads, len / 8192) : 1;
        auto chunk_begin = [&](size_t c) { return len * c / chunks; };
        auto per_chunk = [&](auto&& f) {
            if (chunks == 1) {
                f(size_t(0));
            } else {
                tbb::parallel_for(size_t(0), chunks, [&](size_t c) { f(c); }, tbb::simple_partitioner());
            }
        };
        // Chunk c's count of digit value d: count[c * buckets + d], then its offset.
        std::vector<uint32_t> count(chunks * buckets, 0);
        per_chunk([&](size_t c) {
            uint32_t* h = count.data() + c * buckets;
            for (size_t i = chunk_begin(c), e = chunk_begin(c + 1); i < e; ++i) ++h[(ka[i] >> shift) & mask];
        });
        std::vector<uint32_t> start(buckets + 1);
        uint32_t sum = 0;
        bool one_bucket = false;
        for (size_t d = 0; d < buckets; ++d) {
            start[d] = sum;
            for (size_t c = 0; c < chunks; ++c) {
                const uint32_t k = count[c * buckets + d];
                count[c * buckets + d] = sum;
                sum += k;
            }
            one_bucket = one_bucket || sum - start[d] == len;
        }
        start[buckets] = sum;
        if (one_bucket) {
            hi_bit = shift;  // this digit orders nothing
            continue;
        }
        per_chunk([&](size_t c) {
            uint32_t* off = count.data() + c * buckets;
            for (size_t i = chunk_begin(c), e = chunk_begin(c + 1); i < e; ++i) {
                const uint32_t at = off[(ka[i] >> shift) & mask]++;
                kb[at] = ka[i];
                vb[at] = va[i];
            }
        });
        auto bucket = [&](size_t d) {
            const size_t first = start[d], size = start[d + 1] - first;
            if (size > 1) sort_part(kb + first, vb + first, ka + first, va + first, size, shift);
        };
        if (parallel) {
            tbb::parallel_for(size_t(0), buckets, bucket);
            if (!copy_back) return true;
            tbb::parallel_for(tbb::blocked_range<size_t>(0, len, 1 << 15), [&](const tbb::blocked_range<size_t>& r) {
                std::memcpy(ka + r.begin(), kb + r.begin(), r.size() * sizeof(uint64_t));
                std::memcpy(va + r.begin(), vb + r.begin(), r.size() * sizeof(uint32_t));
            });
        } else {
            for (size_t d = 0; d < buckets; ++d) bucket(d);
            if (!copy_back) return true;
            std::memcpy(ka, kb, len * sizeof(uint64_t));
            std::memcpy(va, vb, len * sizeof(uint32_t));
        }
        return false;
    }
}

}  // namespace canopy::lbvh
