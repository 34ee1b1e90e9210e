// The radix sort of the LBVH's (Morton code, triangle id) pairs: a stable
// MSD radix sort, parallel at the top, in cache below.
#pragma once

#include <cstddef>
#include <cstdint>

namespace canopy::lbvh {

// Orders `len` pairs in (ka, va) by key bits [0, hi_bit), the bits above
// being equal across them, with (kb, vb) as scratch of the same size;
// stable, so pairs whose ids start in order keep equal keys in id order.
// With copy_back false the result may instead be left in (kb, vb): the
// return value says where it is (true: in b).
bool sort_part(uint64_t* ka, uint32_t* va, uint64_t* kb, uint32_t* vb, size_t len, int hi_bit, bool copy_back = true);

}  // namespace canopy::lbvh
