// Unit tests of the ray and hit file formats (src/trace/ray_io.h): bit-exact
// binary round trips, exact text round trips, the on-disk field order and
// record sizes, and the InputError messages for malformed files.
#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "scene/scene.h"
#include "trace/ray_io.h"
#include "test_support.h"

namespace fs = std::filesystem;
using canopy::Hit;
using canopy::InputError;
using canopy::Ray;

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

uint32_t bits(float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}
float from_bits(uint32_t u) {
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}

// A fresh directory per test, removed afterwards.
class RayIo : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = canopy::test::fresh_test_dir("canopy_test_ray_io");
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(dir_, ec);
    }
    std::string path(const std::string& name) const { return (dir_ / name).string(); }

    std::string write_bytes(const std::string& name, const std::string& bytes) const {
        const std::string p = path(name);
        std::ofstream out(p, std::ios::binary);
        out.write(bytes.data(), std::streamsize(bytes.size()));
        EXPECT_TRUE(out.good()) << p;
        return p;
    }
    static std::string read_bytes(const std::string& p) {
        std::ifstream in(p, std::ios::binary);
        EXPECT_TRUE(in.good()) << p;
        std::ostringstream ss;
        ss << in.rdbuf();
        return ss.str();
    }

    fs::path dir_;
};

// Runs `f`, which must throw canopy::InputError; returns its message.
std::string input_error_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const InputError& e) {
        return e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << "threw a std::exception that is not canopy::InputError: " << e.what();
        return {};
    }
    ADD_FAILURE() << "did not throw";
    return {};
}

// The message names the file and is a single line.
void expect_good_message(const std::string& msg, const std::string& file) {
    EXPECT_NE(msg.find(file), std::string::npos) << "message does not name " << file << ": " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "message has a newline: " << msg;
    EXPECT_EQ(msg.find('\r'), std::string::npos) << "message has a carriage return: " << msg;
}

Ray ray(float ox, float oy, float oz, float dx, float dy, float dz, float tmin, float tmax) {
    Ray r{};
    r.origin.x = ox, r.origin.y = oy, r.origin.z = oz;
    r.dir.x = dx, r.dir.y = dy, r.dir.z = dz;
    r.tmin = tmin, r.tmax = tmax;
    return r;
}

std::vector<uint32_t> ray_bits(const Ray& r) {
    return {bits(r.origin.x), bits(r.origin.y), bits(r.origin.z), bits(r.dir.x),
            bits(r.dir.y),    bits(r.dir.z),    bits(r.tmin),     bits(r.tmax)};
}
std::vector<uint32_t> hit_bits(const Hit& h) { return {bits(h.t), h.triangle, bits(h.u), bits(h.v)}; }

// Awkward values: signed zeros, infinities, NaNs with payloads, subnormals, extremes.
std::vector<float> special_floats() {
    return {0.0f,
            -0.0f,
            kInf,
            -kInf,
            from_bits(0x7fc00000u),  // quiet NaN
            from_bits(0x7fc12345u),  // quiet NaN with payload
            from_bits(0xffc00001u),  // negative NaN with payload
            std::numeric_limits<float>::denorm_min(),
            -std::numeric_limits<float>::denorm_min(),
            from_bits(0x007fffffu),  // largest subnormal
            std::numeric_limits<float>::min(),
            std::numeric_limits<float>::max(),
            -std::numeric_limits<float>::max(),
            std::numeric_limits<float>::epsilon(),
            1.0f,
            0.1f,
            -1.0f / 3.0f,
            16777217.0f,
            1e-30f};
}

// Rays whose every field cycles through the special values, then random bit patterns.
std::vector<Ray> awkward_rays(bool finite_only_nan_free) {
    std::vector<float> v = special_floats();
    if (finite_only_nan_free) {
        std::vector<float> keep;
        for (float f : v)
            if (!std::isnan(f)) keep.push_back(f);
        v = keep;
    }
    std::vector<Ray> rays;
    for (size_t i = 0; i < v.size(); ++i) {
        auto f = [&](size_t k) { return v[(i + k * 3) % v.size()]; };
        rays.push_back(ray(f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7)));
    }
    std::mt19937 rng(1234);
    for (int i = 0; i < 500; ++i) {
        float f[8];
        for (float& x : f) {
            do x = from_bits(rng());
            while (finite_only_nan_free && std::isnan(x));
        }
        rays.push_back(ray(f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7]));
    }
    rays.push_back(ray(0.5f, 0.5f, 2.0f, 0.0f, 0.0f, -1.0f, 0.0f, kInf));  // a typical ray
    return rays;
}

TEST_F(RayIo, BinaryRayRoundTripPreservesEveryBit) {
    const std::vector<Ray> rays = awkward_rays(false);
    const std::string p = path("rays.bin");
    canopy::write_rays(p, rays, false);
    EXPECT_EQ(fs::file_size(p), rays.size() * 32);
    const std::vector<Ray> back = canopy::read_rays(p, false);
    ASSERT_EQ(back.size(), rays.size());
    for (size_t i = 0; i < rays.size(); ++i) EXPECT_EQ(ray_bits(back[i]), ray_bits(rays[i])) << "ray " << i;
    // The typical ray keeps its infinite tmax.
    EXPECT_EQ(back.back().tmax, kInf);
    EXPECT_EQ(bits(back[1].origin.x), bits(-0.0f));
}

TEST_F(RayIo, BinaryHitRoundTripPreservesEveryBit) {
    std::vector<Hit> hits;
    const std::vector<float> v = special_floats();
    for (size_t i = 0; i < v.size(); ++i)
        hits.push_back(Hit{v[i], uint32_t(i * 2654435761u), v[(i + 5) % v.size()], v[(i + 11) % v.size()]});
    hits.push_back(canopy::miss());
    hits.push_back(Hit{0.25f, 0u, 0.0f, 1.0f});
    hits.push_back(Hit{1.5f, 0xFFFFFFFEu, 0.5f, 0.5f});
    const std::string p = path("hits.bin");
    canopy::write_hits(p, hits, false);
    const std::vector<Hit> back = canopy::read_hits(p, false);
    ASSERT_EQ(back.size(), hits.size());
    for (size_t i = 0; i < hits.size(); ++i) EXPECT_EQ(hit_bits(back[i]), hit_bits(hits[i])) << "hit " << i;
}

TEST_F(RayIo, TextRayRoundTripIsExact) {
    // Every non-NaN float printed with %.9g reads back to the same bits.
    const std::vector<Ray> rays = awkward_rays(true);
    const std::string p = path("rays.txt");
    canopy::write_rays(p, rays, true);
    const std::vector<Ray> back = canopy::read_rays(p, true);
    ASSERT_EQ(back.size(), rays.size());
    for (size_t i = 0; i < rays.size(); ++i) EXPECT_EQ(ray_bits(back[i]), ray_bits(rays[i])) << "ray " << i;

    // One record per line, 8 fields each.
    const std::string text = read_bytes(p);
    size_t lines = 0;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line); ++lines) {
        std::istringstream ls(line);
        int fields = 0;
        for (std::string w; ls >> w;) ++fields;
        EXPECT_EQ(fields, 8) << "line " << lines + 1 << ": " << line;
    }
    EXPECT_EQ(lines, rays.size());
}

TEST_F(RayIo, TextRoundTripKeepsNanAsNan) {
    const std::vector<Ray> rays = {ray(from_bits(0x7fc00000u), 1.0f, 2.0f, 3.0f, from_bits(0xffc00000u), 5.0f, 0.0f, kInf)};
    const std::string p = path("nan.txt");
    canopy::write_rays(p, rays, true);
    const std::vector<Ray> back = canopy::read_rays(p, true);
    ASSERT_EQ(back.size(), 1u);
    EXPECT_TRUE(std::isnan(back[0].origin.x));
    EXPECT_TRUE(std::isnan(back[0].dir.y));
    EXPECT_EQ(back[0].origin.y, 1.0f);
    EXPECT_EQ(back[0].dir.z, 5.0f);
    EXPECT_EQ(back[0].tmax, kInf);
}

TEST_F(RayIo, TextHitRoundTripIsExact) {
    std::vector<Hit> hits;
    std::mt19937 rng(99);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    for (int i = 0; i < 300; ++i) hits.push_back(Hit{unit(rng) * 100.0f, uint32_t(rng()), unit(rng), unit(rng)});
    hits.push_back(canopy::miss());
    hits.push_back(Hit{std::numeric_limits<float>::denorm_min(), 0u, -0.0f, 1.0f});
    hits.push_back(Hit{std::numeric_limits<float>::max(), 0xFFFFFFFEu, 0.1f, 0.9f});
    const std::string p = path("hits.txt");
    canopy::write_hits(p, hits, true);
    const std::vector<Hit> back = canopy::read_hits(p, true);
    ASSERT_EQ(back.size(), hits.size());
    for (size_t i = 0; i < hits.size(); ++i) EXPECT_EQ(hit_bits(back[i]), hit_bits(hits[i])) << "hit " << i;
    // The miss record reads as a miss: +inf and 0xFFFFFFFF.
    EXPECT_EQ(back[300].triangle, 0xFFFFFFFFu);
    EXPECT_EQ(back[300].t, kInf);
    EXPECT_FALSE(canopy::is_hit(back[300]));
}

TEST_F(RayIo, BinaryRayFieldOrderIsOriginDirTminTmax) {
    const float raw[16] = {1, 2, 3, 4, 5, 6, 7, 8, -9, -10, -11, -12, -13, -14, 0.125f, kInf};
    const std::string p = write_bytes("order.bin", std::string(reinterpret_cast<const char*>(raw), sizeof raw));
    const std::vector<Ray> rays = canopy::read_rays(p, false);
    ASSERT_EQ(rays.size(), 2u);
    EXPECT_EQ(rays[0].origin.x, 1.0f);
    EXPECT_EQ(rays[0].origin.y, 2.0f);
    EXPECT_EQ(rays[0].origin.z, 3.0f);
    EXPECT_EQ(rays[0].dir.x, 4.0f);
    EXPECT_EQ(rays[0].dir.y, 5.0f);
    EXPECT_EQ(rays[0].dir.z, 6.0f);
    EXPECT_EQ(rays[0].tmin, 7.0f);
    EXPECT_EQ(rays[0].tmax, 8.0f);
    EXPECT_EQ(rays[1].origin.x, -9.0f);
    EXPECT_EQ(rays[1].origin.y, -10.0f);
    EXPECT_EQ(rays[1].origin.z, -11.0f);
    EXPECT_EQ(rays[1].dir.x, -12.0f);
    EXPECT_EQ(rays[1].dir.y, -13.0f);
    EXPECT_EQ(rays[1].dir.z, -14.0f);
    EXPECT_EQ(rays[1].tmin, 0.125f);
    EXPECT_EQ(rays[1].tmax, kInf);

    // And write_rays puts them on disk in the same order, whatever the in-memory layout.
    const std::string q = path("order_out.bin");
    canopy::write_rays(q, rays, false);
    EXPECT_EQ(read_bytes(q), std::string(reinterpret_cast<const char*>(raw), sizeof raw));

    // The text format uses the same field order.
    const std::string t = write_bytes("order.txt", "1 2 3 4 5 6 7 8\n");
    const std::vector<Ray> tr = canopy::read_rays(t, true);
    ASSERT_EQ(tr.size(), 1u);
    EXPECT_EQ(ray_bits(tr[0]), ray_bits(rays[0]));
}

TEST_F(RayIo, HitFileIs16BytesPerHitWithMissAsAllOnesAndInf) {
    const std::vector<Hit> hits = {Hit{1.5f, 7u, 0.25f, 0.5f}, canopy::miss(), Hit{0.0f, 0xABCDEF01u, 1.0f, 0.0f}};
    const std::string p = path("hits.bin");
    canopy::write_hits(p, hits, false);
    const std::string bytes = read_bytes(p);
    ASSERT_EQ(bytes.size(), 16u * hits.size());
    uint32_t w[12];
    std::memcpy(w, bytes.data(), sizeof w);
    EXPECT_EQ(w[0], bits(1.5f));
    EXPECT_EQ(w[1], 7u);
    EXPECT_EQ(w[2], bits(0.25f));
    EXPECT_EQ(w[3], bits(0.5f));
    EXPECT_EQ(w[4], 0x7f800000u);  // +inf
    EXPECT_EQ(w[5], 0xFFFFFFFFu);
    EXPECT_EQ(w[8], bits(0.0f));
    EXPECT_EQ(w[9], 0xABCDEF01u);
    EXPECT_EQ(w[10], bits(1.0f));
    EXPECT_EQ(w[11], bits(0.0f));
    // Little-endian on disk: the id's lowest byte comes first.
    EXPECT_EQ(static_cast<unsigned char>(bytes[36]), 0x01);
    EXPECT_EQ(static_cast<unsigned char>(bytes[39]), 0xAB);

    // canopy::miss() itself is the documented miss record.
    EXPECT_EQ(canopy::miss().triangle, 0xFFFFFFFFu);
    EXPECT_EQ(canopy::miss().t, kInf);

    // Hand-written hit bytes read back field by field.
    const uint32_t raw[8] = {bits(2.0f), 42u, bits(0.125f), bits(0.75f), 0x7f800000u, 0xFFFFFFFFu, 0u, 0u};
    const std::string q = write_bytes("raw_hits.bin", std::string(reinterpret_cast<const char*>(raw), sizeof raw));
    const std::vector<Hit> back = canopy::read_hits(q, false);
    ASSERT_EQ(back.size(), 2u);
    EXPECT_EQ(back[0].t, 2.0f);
    EXPECT_EQ(back[0].triangle, 42u);
    EXPECT_EQ(back[0].u, 0.125f);
    EXPECT_EQ(back[0].v, 0.75f);
    EXPECT_FALSE(canopy::is_hit(back[1]));
    EXPECT_EQ(back[1].t, kInf);
}

TEST_F(RayIo, EmptyFileGivesZeroRecords) {
    const std::string p = write_bytes("empty.bin", "");
    EXPECT_TRUE(canopy::read_rays(p, false).empty());
    EXPECT_TRUE(canopy::read_rays(p, true).empty());
    EXPECT_TRUE(canopy::read_hits(p, false).empty());
    EXPECT_TRUE(canopy::read_hits(p, true).empty());
    // Blank lines alone are no records either.
    const std::string b = write_bytes("blank.txt", "\n   \n\t\n\r\n");
    EXPECT_TRUE(canopy::read_rays(b, true).empty());
    // Writing zero records gives an empty file.
    const std::string w = path("zero.bin");
    canopy::write_rays(w, {}, false);
    EXPECT_EQ(fs::file_size(w), 0u);
}

TEST_F(RayIo, TextAcceptsBlankLinesTabsAndInf) {
    const std::string p = write_bytes("mixed.txt", "\n0.5 0.5 2\t0 0 -1 0 inf\n\n  1e-3 -2 3.5 1 0 0 0.01 1e30  \r\n");
    const std::vector<Ray> rays = canopy::read_rays(p, true);
    ASSERT_EQ(rays.size(), 2u);
    EXPECT_EQ(rays[0].origin.z, 2.0f);
    EXPECT_EQ(rays[0].dir.z, -1.0f);
    EXPECT_EQ(rays[0].tmax, kInf);
    EXPECT_EQ(rays[1].origin.x, 1e-3f);
    EXPECT_EQ(rays[1].tmin, 0.01f);
    EXPECT_EQ(rays[1].tmax, 1e30f);
}

TEST_F(RayIo, MissingFileIsInputErrorNamingIt) {
    const std::string p = path("does_not_exist.bin");
    for (bool text : {false, true}) {
        expect_good_message(input_error_of([&] { canopy::read_rays(p, text); }), p);
        expect_good_message(input_error_of([&] { canopy::read_hits(p, text); }), p);
    }
}

TEST_F(RayIo, BinaryRaySizeNotMultipleOf32IsInputError) {
    for (size_t size : {33u, 31u, 1u, 63u, 48u}) {
        const std::string p = write_bytes("bad" + std::to_string(size) + ".bin", std::string(size, '\x11'));
        const std::string msg = input_error_of([&] { canopy::read_rays(p, false); });
        expect_good_message(msg, p);
        EXPECT_NE(msg.find(std::to_string(size)), std::string::npos) << "message does not give the size: " << msg;
        EXPECT_NE(msg.find("32"), std::string::npos) << "message does not give the record size: " << msg;
    }
    // 64 bytes is fine: two rays.
    const std::string ok = write_bytes("ok.bin", std::string(64, '\0'));
    EXPECT_EQ(canopy::read_rays(ok, false).size(), 2u);
}

TEST_F(RayIo, BinaryHitSizeNotMultipleOf16IsInputError) {
    for (size_t size : {17u, 15u, 24u}) {
        const std::string p = write_bytes("bad" + std::to_string(size) + ".hits", std::string(size, '\0'));
        const std::string msg = input_error_of([&] { canopy::read_hits(p, false); });
        expect_good_message(msg, p);
        EXPECT_NE(msg.find("16"), std::string::npos) << msg;
    }
}

TEST_F(RayIo, TextLineWithSevenFieldsIsInputError) {
    const std::string p = write_bytes("seven.txt", "0 0 0 0 0 -1 0 inf\n0 0 0 0 0 -1 0\n");
    const std::string msg = input_error_of([&] { canopy::read_rays(p, true); });
    expect_good_message(msg, p);
    EXPECT_NE(msg.find("line 2"), std::string::npos) << "message does not give the line: " << msg;
    EXPECT_NE(msg.find('7'), std::string::npos) << msg;
    EXPECT_NE(msg.find('8'), std::string::npos) << msg;
}

TEST_F(RayIo, TextLineWithNineFieldsIsInputError) {
    const std::string p = write_bytes("nine.txt", "0 0 0 0 0 -1 0 inf 5\n");
    const std::string msg = input_error_of([&] { canopy::read_rays(p, true); });
    expect_good_message(msg, p);
    EXPECT_NE(msg.find("line 1"), std::string::npos) << msg;
    EXPECT_NE(msg.find("fields"), std::string::npos) << msg;
}

TEST_F(RayIo, TextNonNumberWordIsInputError) {
    for (const char* word : {"banana", "1.5x", "--1", "0x", ","}) {
        const std::string p = write_bytes("word.txt", std::string("1 2 3\t4 5 ") + word + " 0 1\n");
        const std::string msg = input_error_of([&] { canopy::read_rays(p, true); });
        expect_good_message(msg, p);
        EXPECT_NE(msg.find(word), std::string::npos) << "message does not quote the word: " << msg;
    }
}

TEST_F(RayIo, TextHitFileErrors) {
    // The triangle id must be a uint32.
    const std::string neg = write_bytes("neg.txt", "1.0 -1 0 0\n");
    expect_good_message(input_error_of([&] { canopy::read_hits(neg, true); }), neg);
    const std::string big = write_bytes("big.txt", "1.0 4294967296 0 0\n");
    expect_good_message(input_error_of([&] { canopy::read_hits(big, true); }), big);
    const std::string frac = write_bytes("frac.txt", "1.0 2.5 0 0\n");
    expect_good_message(input_error_of([&] { canopy::read_hits(frac, true); }), frac);
    const std::string three = write_bytes("three.txt", "1.0 2 0\n");
    expect_good_message(input_error_of([&] { canopy::read_hits(three, true); }), three);
    const std::string five = write_bytes("five.txt", "1.0 2 0 0 0\n");
    expect_good_message(input_error_of([&] { canopy::read_hits(five, true); }), five);
    // The largest id is fine.
    const std::string max = write_bytes("max.txt", "inf 4294967295 0 0\n");
    const std::vector<Hit> hits = canopy::read_hits(max, true);
    ASSERT_EQ(hits.size(), 1u);
    EXPECT_FALSE(canopy::is_hit(hits[0]));
}

TEST_F(RayIo, WriteIntoMissingDirectoryIsInputError) {
    const std::string p = path("no_such_dir/rays.bin");
    expect_good_message(input_error_of([&] { canopy::write_rays(p, {ray(0, 0, 0, 0, 0, 1, 0, kInf)}, false); }), p);
    expect_good_message(input_error_of([&] { canopy::write_hits(p, {canopy::miss()}, true); }), p);
}

}  // namespace
