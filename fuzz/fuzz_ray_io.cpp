// libFuzzer target for the ray and hit file readers of `canopy trace`
// (canopy::read_rays / read_hits, src/trace/ray_io.h).
//
// The input is the file itself, read all four ways: rays and hits, binary and
// text. Bad input may only throw InputError. What reads must also survive the
// round trip through the writers: binary back to the same bytes; text written
// and read again to the same values (bit for bit; any NaN stays a NaN).
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "fuzz_common.h"
#include "trace/ray_io.h"

namespace {

using canopy::fuzz::bug;

bool same(float a, float b) { return std::memcmp(&a, &b, 4) == 0 || (std::isnan(a) && std::isnan(b)); }

bool same(const canopy::Ray& a, const canopy::Ray& b) {
    return same(a.origin.x, b.origin.x) && same(a.origin.y, b.origin.y) && same(a.origin.z, b.origin.z) &&
           same(a.tmin, b.tmin) && same(a.dir.x, b.dir.x) && same(a.dir.y, b.dir.y) && same(a.dir.z, b.dir.z) &&
           same(a.tmax, b.tmax);
}
bool same(const canopy::Hit& a, const canopy::Hit& b) {
    return same(a.t, b.t) && a.triangle == b.triangle && same(a.u, b.u) && same(a.v, b.v);
}

std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

template <class Record, class Read, class Write>
void check(const char* what, const std::string& in, const std::string& out, const uint8_t* data, size_t size,
           bool text, Read read, Write write) {
    std::vector<Record> v;
    if (!canopy::fuzz::expect_ok_or_input_error(what, in, [&] { v = read(in, text); })) return;
    if (!text && v.size() * sizeof(Record) != size) bug(what, "binary read gave the wrong number of records");
    write(out, v, text);
    if (!text) {
        const std::string back = slurp(out);
        if (back.size() != size || std::memcmp(back.data(), data, size) != 0)
            bug(what, "binary file does not write back to the same bytes");
        return;
    }
    std::vector<Record> again;
    if (!canopy::fuzz::expect_ok_or_input_error(what, out, [&] { again = read(out, true); }))
        bug(what, "cannot read back the text file written from what it read");
    if (again.size() != v.size()) bug(what, "text round trip changed the number of records");
    for (size_t i = 0; i < v.size(); ++i)
        if (!same(v[i], again[i])) bug(what, "text round trip changed record " + std::to_string(i));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::filesystem::path& dir = canopy::fuzz::scratch_dir();
    const std::string in = (dir / "in").string(), out = (dir / "out").string();
    canopy::fuzz::write_file(in, data, size);
    for (bool text : {false, true}) {
        check<canopy::Ray>(text ? "read_rays(text)" : "read_rays(binary)", in, out, data, size, text,
                           canopy::read_rays, canopy::write_rays);
        check<canopy::Hit>(text ? "read_hits(text)" : "read_hits(binary)", in, out, data, size, text,
                           canopy::read_hits, canopy::write_hits);
    }
    return 0;
}
