// The order in which a trace kernel's invocations take their rays
// (RangeParams::image_width, layout.h). Invocation g of a dispatch of `count`
// rays takes ray g, except in the complete bands of kCoherentRows rows of an
// image `width` pixels wide, where band b's invocations go down its columns:
// the k-th of the band takes the ray at row k % kCoherentRows, column
// k / kCoherentRows. A permutation of [0, count), so every ray is traced once.
// The rays need not start on a row (an image tile, a dispatch of a large one):
// a band's step of `width` rays is still one row down, so its lanes still
// take 2x4 blocks of pixels, only straddling a row end where it wraps.
uint coherent_ray(uint g, uint count, uint width) {
    if (width == 0u) return g;
    uint band = width * kCoherentRows;
    if (g >= (count / band) * band) return g;  // the incomplete band at the end: in order
    uint b = g / band, k = g - b * band;
    return b * band + (k % kCoherentRows) * width + k / kCoherentRows;
}
