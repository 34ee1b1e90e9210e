// Bit-level parity of the CPU twins and their GLSL originals (the pattern of
// Falcor's ComputeRayOrigin GPU test): tests/shaders/parity.comp runs
// offset_ray, spawn_origin, hit_point (shaders/ray_offset.glsl), prepare_ray,
// padded and intersect_box in both box modes (ray.glsl, intersect_box.glsl) and
// the watertight triangle test (intersect_triangle.glsl) on the device, under
// the validation layer, and every result is compared by its bits with
// src/render/ray_offset.h and src/accel/intersect.h on sweeps of hard inputs:
// magnitudes over 60 decades, zeros of both signs, subnormals, the near-zero
// boundary of offset_ray, origins on slab planes, still axes, NaN and
// infinite rays, rays aimed at triangle vertices and edges.
//
// Both sides claim to round every operation alike (the library is built with
// -ffp-contract=off, the GLSL is `precise`), so a contracted FMA shows up here
// as mismatching bits: building this file with contraction and FMA (the CPU
// twins are inline) fails the offset, padding and watertight tests. Dropping
// `precise` from the GLSL is caught only on a driver that contracts: Mesa
// 22.3's lavapipe never fuses (it even splits a non-precise fma(), see
// PlainBoxTestBitExact), so there the SPIR-V without NoContraction still
// matches.
//
// Not compared: spawn_tmin in the epsilon mode (epsilon / length(dir)):
// Vulkan does not require length() (sqrt of a dot product) to be correctly
// rounded, so bit parity is not claimed for it. NaN results count as equal
// whatever their payload (neither IEEE 754 nor SPIR-V specifies which NaN an
// operation returns).
//
// RobustBoxTestInfiniteTmin and RobustPaddingBitExact pin down two real
// mismatches they found (see their comments), fixed since.
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <random>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "accel/accuracy.h"
#include "accel/intersect.h"
#include "gpu/buffer.h"
#include "gpu/pipeline.h"
#include "render/ray_offset.h"
#include "test_support.h"

namespace canopy::shaders {
std::span<const uint32_t> parity();  // tests/shaders/parity.comp, embedded by tests/CMakeLists.txt
}

namespace canopy {
namespace {

// The record layout of tests/shaders/parity.comp (kept in step with it).
constexpr uint32_t kInStride = 24, kOutStride = 24;
constexpr uint32_t kOpOffset = 0, kOpBox = 1, kOpTriangle = 2;
constexpr uint32_t kInA = 0, kInS = 3, kInB = 4, kInTmax = 7, kInC = 8, kInU = 11, kInD = 12, kInV = 15, kInE = 16;
constexpr uint32_t kOutPrep = 8;  // RayPrep fields: inv_dir, org_inv, tmin, tmax, still bits, kx|ky|kz, shear

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr size_t kReported = 8;  // mismatches printed in full per test

uint32_t bits_of(float f) {
    uint32_t b;
    std::memcpy(&b, &f, sizeof b);
    return b;
}
float float_of(uint32_t b) {
    float f;
    std::memcpy(&f, &b, sizeof f);
    return f;
}
std::string show(float f) {
    char s[80];
    std::snprintf(s, sizeof s, "%.9g (%a, 0x%08" PRIx32 ")", f, f, bits_of(f));
    return s;
}

struct Record {
    float f[kInStride] = {};
    void set(uint32_t field, const glm::vec3& v) {
        f[field] = v.x;
        f[field + 1] = v.y;
        f[field + 2] = v.z;
    }
    glm::vec3 vec(uint32_t field) const { return {f[field], f[field + 1], f[field + 2]}; }
};
static_assert(sizeof(Record) == kInStride * sizeof(float));

// Counts compared values and keeps the first mismatches with their inputs.
class Comparison {
public:
    Comparison(std::string what, std::function<std::string(size_t)> inputs)
        : what_(std::move(what)), inputs_(std::move(inputs)) {}

    void floats(size_t record, const char* field, float cpu, uint32_t gpu) {
        ++compared_;
        if (bits_of(cpu) == gpu || (std::isnan(cpu) && std::isnan(float_of(gpu)))) return;
        mismatch(record, field, show(cpu), show(float_of(gpu)));
    }
    void vec3(size_t record, const char* field, const glm::vec3& cpu, const uint32_t* gpu) {
        static const char* const kAxis[3] = {".x", ".y", ".z"};
        for (int a = 0; a < 3; ++a) floats(record, (std::string(field) + kAxis[a]).c_str(), cpu[a], gpu[a]);
    }
    void uints(size_t record, const char* field, uint32_t cpu, uint32_t gpu) {
        ++compared_;
        if (cpu != gpu) mismatch(record, field, std::to_string(cpu), std::to_string(gpu));
    }
    size_t compared() const { return compared_; }
    size_t mismatches() const { return mismatches_; }
    std::string summary() const {
        return what_ + ": " + std::to_string(mismatches_) + " of " + std::to_string(compared_) +
               " values differ, in " + std::to_string(records_) + " records\n";
    }
    std::string report() const { return summary() + first_.str(); }

private:
    void mismatch(size_t record, const std::string& field, const std::string& cpu, const std::string& gpu) {
        if (mismatches_++ == 0 || record != last_record_) ++records_;
        last_record_ = record;
        if (mismatches_ > kReported) return;
        first_ << "  record " << record << ", " << field << ": CPU " << cpu << ", GPU " << gpu << "\n"
               << inputs_(record);
    }
    std::string what_;
    std::function<std::string(size_t)> inputs_;
    size_t compared_ = 0, mismatches_ = 0, records_ = 0, last_record_ = SIZE_MAX;
    std::ostringstream first_;
};

// The RayPrep fields of the CPU against output words kOutPrep...
void compare_prep(Comparison& c, size_t i, const RayPrep& r, const uint32_t* g) {
    c.vec3(i, "prep.inv_dir", r.inv_dir, g + kOutPrep);
    c.vec3(i, "prep.org_inv", r.org_inv, g + kOutPrep + 3);
    c.floats(i, "prep.tmin", r.tmin, g[kOutPrep + 6]);
    c.floats(i, "prep.tmax", r.tmax, g[kOutPrep + 7]);
    const uint32_t still = (r.still.x ? 1u : 0u) | (r.still.y ? 2u : 0u) | (r.still.z ? 4u : 0u) |
                           (r.any_still ? 8u : 0u);
    c.uints(i, "prep.still", still, g[kOutPrep + 8]);
    c.uints(i, "prep.kx|ky<<4|kz<<8", uint32_t(r.kx) | uint32_t(r.ky) << 4 | uint32_t(r.kz) << 8, g[kOutPrep + 9]);
    c.vec3(i, "prep.shear", r.shear, g + kOutPrep + 10);
}

class Parity : public test::VulkanTest<::testing::Test> {
protected:
    // Runs the parity kernel's `op` on `records` in the given modes; returns
    // kOutStride result words per record.
    std::vector<uint32_t> run(const std::vector<Record>& records, uint32_t op, BoxTest box,
                              OriginMethod origin = OriginMethod::Offset,
                              TriangleTest triangle = TriangleTest::Watertight) {
        const std::vector<gpu::SpecConstant> spec = {
            {gl::kSpecTriangleTest, static_cast<uint32_t>(triangle)},
            {gl::kSpecBoxTest, static_cast<uint32_t>(box)},
            {gl::kSpecOriginMethod, static_cast<uint32_t>(origin)},
            {gl::kSpecOriginEpsilon, bits_of(Accuracy{}.epsilon)},
        };
        struct Push {
            uint32_t count, op, pad0, pad1;
        } push{static_cast<uint32_t>(records.size()), op, 0, 0};
        gpu::ComputePipeline pipeline(*ctx_, shaders::parity(), 2, sizeof push, spec);
        gpu::Buffer in(*ctx_, records.size() * sizeof(Record), "parity input");
        gpu::Buffer out(*ctx_, records.size() * kOutStride * sizeof(uint32_t), "parity output");
        in.upload(records.data(), records.size() * sizeof(Record));
        pipeline.bind(0, in);
        pipeline.bind(1, out);
        const uint32_t groups = static_cast<uint32_t>((records.size() + gl::kGroupSize - 1) / gl::kGroupSize);
        ctx_->submit_and_wait([&](VkCommandBuffer cmd) {
            pipeline.dispatch(cmd, &push, groups);
            gpu::stage_barrier(cmd);
        });
        return out.download<uint32_t>(records.size() * kOutStride);
    }

    static std::string describe(const Record& r, std::initializer_list<std::pair<const char*, uint32_t>> fields) {
        std::ostringstream s;
        for (const auto& [name, field] : fields) s << "    " << name << " = " << show(r.f[field]) << "\n";
        return s.str();
    }
    static std::string describe_ray(const Record& r, const char* c, const char* d, bool with_e) {
        std::ostringstream s;
        const char* names[] = {"org.x", "org.y", "org.z", "tmin", "dir.x", "dir.y", "dir.z", "tmax"};
        for (uint32_t k = 0; k < 8; ++k) s << "    " << names[k] << " = " << show(r.f[k]) << "\n";
        for (uint32_t k = 0; k < 3; ++k) s << "    " << c << "[" << k << "] = " << show(r.f[kInC + k]) << "\n";
        for (uint32_t k = 0; k < 3; ++k) s << "    " << d << "[" << k << "] = " << show(r.f[kInD + k]) << "\n";
        if (with_e)
            for (uint32_t k = 0; k < 3; ++k) s << "    v2[" << k << "] = " << show(r.f[kInE + k]) << "\n";
        s << "    tmax argument = " << (r.f[kInV] == 1.0f ? std::string("the prepared ray's tmax") : show(r.f[kInU]))
          << "\n";
        return s.str();
    }

    static void expect_clean(const Comparison& c, size_t min_compared) {
        std::printf("[ parity ] %s", c.summary().c_str());
        EXPECT_GE(c.compared(), min_compared) << "too few values compared for the test to mean much";
        EXPECT_EQ(c.mismatches(), 0u) << c.report();
    }
};

// --- Random inputs ---

class Inputs {
public:
    explicit Inputs(uint64_t seed) : rng_(seed) {}
    double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }
    bool chance(double p) { return uniform(0.0, 1.0) < p; }
    int pick(int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng_); }
    float sign() { return chance(0.5) ? -1.0f : 1.0f; }
    // 10^U(lo, hi), rounded to float.
    float magnitude(double lo, double hi) { return static_cast<float>(std::pow(10.0, uniform(lo, hi))); }
    float subnormal() {
        return sign() * float_of(std::uniform_int_distribution<uint32_t>(1, 0x007FFFFFu)(rng_));
    }
    glm::vec3 unit() { return test::random_unit(rng_); }

private:
    std::mt19937_64 rng_;
};

// --- offset_ray, spawn_origin, hit_point ---

// One position component against scale: mostly 10^U(-30, 30) with a random
// sign; also zeros of both signs, subnormals, and the near-zero boundary
// scale / 32 (exactly, and one ulp either side).
float position_component(Inputs& in, float scale) {
    const float near_zero = scale * (1.0f / 32.0f);
    switch (in.pick(20)) {
        case 0: return 0.0f;
        case 1: return -0.0f;
        case 2: return in.subnormal();
        case 3: return in.sign() * near_zero;
        case 4: return in.sign() * std::nextafter(near_zero, 0.0f);
        case 5: return in.sign() * std::nextafter(near_zero, kInf);
        case 6: return in.sign() * near_zero * static_cast<float>(in.uniform(0.5, 2.0));
        default: return in.sign() * in.magnitude(-30.0, 30.0);
    }
}

glm::vec3 normal(Inputs& in) {
    switch (in.pick(10)) {
        case 0: {  // an axis
            glm::vec3 n(0.0f);
            n[in.pick(3)] = in.sign();
            return n;
        }
        case 1: {  // in an axis plane, one component an exact (signed) zero
            glm::vec3 n = in.unit();
            n[in.pick(3)] = in.chance(0.5) ? 0.0f : -0.0f;
            return glm::length(n) > 0.0f ? n / glm::length(n) : glm::vec3(0.0f, 0.0f, 1.0f);
        }
        case 2: return in.unit() * static_cast<float>(in.uniform(0.0, 1.0));  // shorter than 1
        case 3: {  // components whose 256 n lies on or next to an integer
            glm::vec3 n;
            for (int a = 0; a < 3; ++a) {
                float k = static_cast<float>(in.pick(147)) / 256.0f;  // |n| < 1 for any three
                if (in.chance(0.3)) k = std::nextafter(k, in.chance(0.5) ? 0.0f : 1.0f);
                n[a] = in.sign() * k;
            }
            return n;
        }
        default: return in.unit();
    }
}

TEST_F(Parity, OffsetRayBitExactAcrossMagnitudes) {
    constexpr size_t kRecords = 1u << 17;
    Inputs in(20240611);
    std::vector<Record> records(kRecords);
    for (Record& r : records) {
        const float scale = in.magnitude(-3.0, 6.0);
        glm::vec3 p;
        for (int a = 0; a < 3; ++a) p[a] = position_component(in, scale);
        r.set(kInA, p);
        r.f[kInS] = scale;
        r.set(kInB, normal(in));
        // A triangle for hit_point at a magnitude 10^U(-3, 6) about a centre
        // up to 10^4 times farther out; u, v inside, on edges or at vertices.
        const float m = in.magnitude(-3.0, 6.0);
        const glm::vec3 centre = in.unit() * (m * in.magnitude(-2.0, 4.0));
        r.set(kInC, centre + in.unit() * m);
        r.set(kInD, centre + in.unit() * m);
        r.set(kInE, centre + in.unit() * m);
        float u = static_cast<float>(in.uniform(0.0, 1.0)), v = static_cast<float>(in.uniform(0.0, 1.0));
        if (u + v > 1.0f) { u = 1.0f - u; v = 1.0f - v; }
        switch (in.pick(8)) {
            case 0: u = 0.0f; break;
            case 1: v = 0.0f; break;
            case 2: v = 1.0f - u; break;
            case 3: u = static_cast<float>(in.pick(2)); v = u == 0.0f ? static_cast<float>(in.pick(2)) : 0.0f; break;
            default: break;
        }
        r.f[kInU] = u;
        r.f[kInV] = v;
    }
    auto inputs = [&](size_t i) {
        return describe(records[i], {{"p.x", kInA}, {"p.y", kInA + 1}, {"p.z", kInA + 2}, {"scale", kInS},
                                     {"n.x", kInB}, {"n.y", kInB + 1}, {"n.z", kInB + 2}, {"v0.x", kInC},
                                     {"v0.y", kInC + 1}, {"v0.z", kInC + 2}, {"v1.x", kInD}, {"v1.y", kInD + 1},
                                     {"v1.z", kInD + 2}, {"v2.x", kInE}, {"v2.y", kInE + 1}, {"v2.z", kInE + 2},
                                     {"u", kInU}, {"v", kInV}});
    };
    Comparison c("offset_ray, spawn_origin (offset), hit_point", inputs);
    Comparison eps("spawn_origin (epsilon)", inputs);
    const std::vector<uint32_t> out = run(records, kOpOffset, BoxTest::Robust);
    const std::vector<uint32_t> out_eps = run(records, kOpOffset, BoxTest::Robust, OriginMethod::Epsilon);
    Accuracy epsilon_mode;
    epsilon_mode.origin = OriginMethod::Epsilon;
    size_t near_zero_axes = 0, ulp_axes = 0;
    for (size_t i = 0; i < kRecords; ++i) {
        const Record& r = records[i];
        const uint32_t* g = &out[i * kOutStride];
        const glm::vec3 p = r.vec(kInA), n = r.vec(kInB);
        const float scale = r.f[kInS];
        const glm::vec3 h = hit_point(r.vec(kInC), r.vec(kInD), r.vec(kInE), r.f[kInU], r.f[kInV]);
        c.vec3(i, "offset_ray", offset_ray(p, n, scale), g);
        c.vec3(i, "spawn_origin", spawn_origin(p, n, scale, Accuracy{}), g + 3);
        c.vec3(i, "hit_point", h, g + 6);
        c.vec3(i, "offset_ray(hit_point)", offset_ray(h, n, scale), g + 9);
        eps.vec3(i, "spawn_origin", spawn_origin(p, n, scale, epsilon_mode), &out_eps[i * kOutStride + 3]);
        for (int a = 0; a < 3; ++a) (std::fabs(p[a]) < scale * (1.0f / 32.0f) ? near_zero_axes : ulp_axes)++;
    }
    std::printf("[ parity ] offset_ray: %zu axes by the fixed offset (|p| < scale/32), %zu by ulps\n", near_zero_axes,
                ulp_axes);
    // Both branches of offset_ray must be well exercised.
    EXPECT_GE(near_zero_axes, kRecords / 4);
    EXPECT_GE(ulp_axes, kRecords / 4);
    expect_clean(c, kRecords * 12);
    expect_clean(eps, kRecords * 3);
}

// --- The box test and the ray preparation ---

// A ray and a box at magnitudes 10^(-20...20): origins inside, outside and on
// slab planes, directions aimed at the box's corners, edges and centre or
// random, with zero, -0.0, tiny (1e-21, 1e-19) and subnormal components; some
// rays with NaN or infinite components and odd [tmin, tmax] intervals
// (`odd_rays`: only where the comparison covers them).
Record box_record(Inputs& in, bool odd_rays) {
    Record r;
    const float m = in.magnitude(-20.0, 20.0);
    const glm::vec3 centre = in.unit() * (m * in.magnitude(-1.0, 2.0)) * static_cast<float>(in.pick(2));
    glm::vec3 half;
    for (int a = 0; a < 3; ++a) half[a] = m * in.magnitude(-3.0, 0.0);
    if (in.chance(0.05)) half[in.pick(3)] = 0.0f;  // a flat box
    const glm::vec3 lo = centre - half, hi = centre + half;
    glm::vec3 org;
    switch (in.pick(4)) {
        case 0:  // inside
            for (int a = 0; a < 3; ++a) org[a] = lo[a] + (hi[a] - lo[a]) * static_cast<float>(in.uniform(0.0, 1.0));
            break;
        case 1:  // on a slab plane (or two), else anywhere near
            org = centre + in.unit() * (m * in.magnitude(-1.0, 1.5));
            for (int a = 0; a < 3; ++a)
                if (in.chance(0.5)) org[a] = in.chance(0.5) ? lo[a] : hi[a];
            break;
        default:  // outside, near or far (a magnitude of its own)
            org = centre + in.unit() * (m * in.magnitude(0.0, 2.0));
            if (in.chance(0.2)) org = in.unit() * in.magnitude(-20.0, 20.0);
            break;
    }
    glm::vec3 target;
    for (int a = 0; a < 3; ++a) {
        switch (in.pick(4)) {
            case 0: target[a] = lo[a]; break;
            case 1: target[a] = hi[a]; break;
            case 2: target[a] = centre[a]; break;
            default: target[a] = lo[a] + (hi[a] - lo[a]) * static_cast<float>(in.uniform(-0.2, 1.2)); break;
        }
    }
    glm::vec3 dir = in.chance(0.8) ? target - org : in.unit();
    if (!(glm::length(dir) > 0.0f)) dir = in.unit();
    if (in.chance(0.5)) {  // largest component 10^U(-20, 20)
        dir /= std::max(std::fabs(dir.x), std::max(std::fabs(dir.y), std::fabs(dir.z)));
        dir *= in.magnitude(-20.0, 20.0);
    }
    for (int a = 0; a < 3; ++a) {
        if (!in.chance(0.2)) continue;
        const float tiny[] = {0.0f, -0.0f, 1e-21f, -1e-21f, 1e-19f, -1e-19f, 1e-20f, -1e-20f, in.subnormal()};
        dir[a] = tiny[in.pick(9)];
    }
    float tmin = 0.0f, tmax = kInf;
    switch (in.pick(8)) {
        case 0: tmin = in.magnitude(-20.0, 20.0); break;
        case 1: tmax = in.magnitude(-20.0, 31.0); break;
        case 2: tmax = in.chance(0.5) ? gl::kFarT : std::nextafter(gl::kFarT, in.chance(0.5) ? 0.0f : kInf); break;
        case 3: tmin = -in.magnitude(-20.0, 20.0); tmax = in.magnitude(-20.0, 20.0); break;
        default: break;
    }
    if (odd_rays && in.chance(0.08)) {
        const float odd[] = {kNaN, -kNaN, kInf, -kInf};
        switch (in.pick(4)) {
            case 0: org[in.pick(3)] = odd[in.pick(4)]; break;
            case 1: dir[in.pick(3)] = odd[in.pick(4)]; break;
            case 2: tmin = odd[in.pick(2)]; break;  // NaN (infinite tmin: RobustBoxTestInfiniteTmin)
            default: tmax = in.chance(0.5) ? odd[in.pick(4)] : -in.magnitude(-5.0, 5.0); break;
        }
    }
    if (in.chance(0.02)) dir = glm::vec3(0.0f);
    r.set(kInA, org);
    r.f[kInS] = tmin;
    r.set(kInB, dir);
    r.f[kInTmax] = tmax;
    r.set(kInC, lo);
    r.set(kInD, hi);
    // The tmax argument: the prepared ray's own (as at the root), or a best
    // hit's distance at the box's scale.
    if (in.chance(0.6)) {
        r.f[kInV] = 1.0f;
    } else {
        r.f[kInV] = 0.0f;
        r.f[kInU] = in.magnitude(-20.0, 20.0) * (in.chance(0.1) ? -1.0f : 1.0f);
    }
    return r;
}

RayPrep cpu_prep(const Record& r, BoxTest box, TriangleTest triangle = TriangleTest::Watertight) {
    Accuracy acc;
    acc.box = box;
    acc.triangle = triangle;
    return RayPrep(make_ray(r.vec(kInA), r.vec(kInB), r.f[kInS], r.f[kInTmax]), acc);
}
float tmax_argument(const Record& r, const RayPrep& prep) { return r.f[kInV] == 1.0f ? prep.tmax : r.f[kInU]; }

// The robust mode claims equality everywhere, NaN and infinite rays included:
// every result and every RayPrep field is compared.
void compare_robust_box(Comparison& c, const std::vector<Record>& records, const std::vector<uint32_t>& out,
                        size_t& hits, size_t& still) {
    for (size_t i = 0; i < records.size(); ++i) {
        const RayPrep prep = cpu_prep(records[i], BoxTest::Robust);
        const float tmax = tmax_argument(records[i], prep);
        const uint32_t* g = &out[i * kOutStride];
        const float enter = intersect_box(prep, records[i].vec(kInC), records[i].vec(kInD), tmax);
        c.floats(i, "intersect_box", enter, g[0]);
        c.floats(i, "padded(tmax argument)", padded(prep, tmax), g[1]);
        compare_prep(c, i, prep, g);
        hits += enter != gl::kMissT;
        still += prep.any_still;
    }
}

// Distances t at which padded(t) = t + |t| * kBoxPadding rounds
// differently when its multiply-add is fused into an FMA (rare: a search
// over consecutive floats from a few random starts; the unfused product is
// kept apart by a volatile, so the search holds under any contraction).
std::vector<float> fma_sensitive_distances(Inputs& in, size_t count) {
    const float c = gl::kBoxPadding;
    std::vector<float> found;
    for (int start = 0; start < 8 && found.size() < count; ++start) {
        uint32_t b = bits_of(in.magnitude(-20.0, 20.0));
        for (uint32_t k = 0; k < (1u << 26) && found.size() < count * (start + 1) / 8; ++k, ++b) {
            const float t = float_of(b);
            volatile float product = t * c;
            if (std::fma(t, c, t) != t + product) found.push_back(t);
        }
    }
    return found;
}

TEST_F(Parity, RobustBoxTestBitExact) {
    constexpr size_t kRecords = 1u << 17;
    Inputs in(7);
    std::vector<Record> records(kRecords);
    for (Record& r : records) r = box_record(in, true);
    Comparison c("robust box test", [&](size_t i) { return describe_ray(records[i], "lo", "hi", false); });
    size_t hits = 0, still = 0;
    compare_robust_box(c, records, run(records, kOpBox, BoxTest::Robust), hits, still);
    std::printf("[ parity ] robust: %zu of %zu boxes hit, %zu rays with a still axis\n", hits, kRecords, still);
    EXPECT_GE(hits, kRecords / 5);
    EXPECT_GE(still, kRecords / 20);
    expect_clean(c, kRecords * 15);
}

// padded(t) = t + |t| * kBoxPadding, the robust test's padding of
// tmax and of the best hit's distance, on distances where its rounding is
// fragile: t = +-1.5 * 2^k, where |t| * kBoxPadding is exactly 4.5 ulps
// of t, so the sum is a tie that the last bit of the padding constant decides;
// distances where an FMA would round the sum differently
// (fma_sensitive_distances); and random ones, zeros and subnormals.
// This test found that glslang folded the constant expression
// kBoxFarScale - 1.0 from kBoxFarScale's unrounded value, to 0x34c00002, where
// the CPU's was 0x34c00000 (1.5 * 2^-22): on the ties above the two rounded
// apart by one ulp (padded(1.5) was 0x3fc00004 on the CPU, 0x3fc00005 on the
// GPU); layout.h now writes the constant out (kBoxPadding).
TEST_F(Parity, RobustPaddingBitExact) {
    Inputs in(12);
    std::vector<float> distances;
    for (int k = -60; k <= 60; ++k) {
        distances.push_back(std::ldexp(1.5f, k));
        distances.push_back(-std::ldexp(1.5f, k));
    }
    const std::vector<float> sensitive = fma_sensitive_distances(in, 64);
    ASSERT_GE(sensitive.size(), 32u);
    distances.insert(distances.end(), sensitive.begin(), sensitive.end());
    for (int k = 0; k < 4096; ++k) distances.push_back(in.sign() * in.magnitude(-30.0, 30.0));
    for (float t : {0.0f, -0.0f, in.subnormal(), in.subnormal(), gl::kFarT, gl::kMissT}) distances.push_back(t);
    std::vector<Record> records(distances.size());
    for (size_t i = 0; i < records.size(); ++i) {
        records[i] = box_record(in, false);
        records[i].f[kInV] = 0.0f;
        records[i].f[kInU] = distances[i];
    }
    Comparison c("robust padded()", [&](size_t i) { return describe(records[i], {{"t", kInU}}); });
    const std::vector<uint32_t> out = run(records, kOpBox, BoxTest::Robust);
    for (size_t i = 0; i < records.size(); ++i) {
        const RayPrep prep = cpu_prep(records[i], BoxTest::Robust);
        c.floats(i, "padded(t)", padded(prep, distances[i]), out[i * kOutStride + 1]);
    }
    expect_clean(c, records.size());
}

// Rays whose tmin is +inf or -inf, with tmax infinite, at kFarT, or finite.
// shaders/ray.glsl's prepare_ray makes such a ray inactive (finite_bits(tmin));
// RayPrep in src/accel/intersect.h checked only tmin <= tmax when this test
// found it: with tmin = -inf the CPU kept the ray (its prepared tmin stayed
// -inf and boxes were hit), with tmin = +inf and tmax = +inf it kept tmin =
// +inf (no hit either way, but the prepared fields differed).
TEST_F(Parity, RobustBoxTestInfiniteTmin) {
    constexpr size_t kRecords = 1u << 14;
    Inputs in(11);
    std::vector<Record> records(kRecords);
    for (Record& r : records) {
        r = box_record(in, false);
        r.f[kInS] = in.chance(0.5) ? -kInf : kInf;
        const float tmax[] = {kInf, gl::kFarT, in.magnitude(-20.0, 20.0)};
        r.f[kInTmax] = tmax[in.pick(3)];
    }
    Comparison c("robust box test, infinite tmin", [&](size_t i) { return describe_ray(records[i], "lo", "hi", false); });
    size_t hits = 0, still = 0;
    compare_robust_box(c, records, run(records, kOpBox, BoxTest::Robust), hits, still);
    expect_clean(c, kRecords * 15);
}

// The plain test's slab distance b * inv_dir - org_inv as GLSL lets a
// compiler evaluate the kernel's fma(b, inv_dir, -org_inv), which is not
// consumed by a `precise` variable: fused (the CPU twin's std::fma), or as a
// multiply then a subtract (GLSL allows such an fma to be split, and lavapipe
// splits it).
enum class SlabEval { Fused, Split };
constexpr SlabEval kSlabEvals[] = {SlabEval::Fused, SlabEval::Split};

float slab(SlabEval e, const RayPrep& r, int a, float b) {
    if (e == SlabEval::Fused) return std::fma(b, r.inv_dir[a], -r.org_inv[a]);
    const float x = b * r.inv_dir[a];
    return x - r.org_inv[a];
}

// The plain box test (intersect_box in src/accel/intersect.h, operation by
// operation) with the slab distances evaluated as `e`; `finite` is cleared when
// a slab distance is not finite.
float plain_entry(SlabEval e, const RayPrep& r, const glm::vec3& lo, const glm::vec3& hi, float tmax, bool& finite) {
    glm::vec3 t0, t1;
    for (int a = 0; a < 3; ++a) {
        t0[a] = slab(e, r, a, lo[a]);
        t1[a] = slab(e, r, a, hi[a]);
        finite = finite && std::isfinite(t0[a]) && std::isfinite(t1[a]);
    }
    const glm::vec3 tn = glm::min(t0, t1), tf = glm::max(t0, t1);
    const float enter = std::max(std::max(tn.x, tn.y), std::max(tn.z, r.tmin));
    const float leave = std::min(std::min(tf.x, tf.y), std::min(tf.z, tmax));
    return enter <= leave ? enter : gl::kMissT;
}

TEST_F(Parity, PlainBoxTestBitExact) {
    // Plain mode meets infinities (1/0) and NaNs (0 * inf) by design, and
    // GLSL's min and max are undefined for a NaN operand (and may return
    // either zero for -0 and +0): only records whose inputs are all finite
    // (but for tmax = +inf, the unbounded ray) are compared. The RayPrep
    // fields must match bit for bit (where the CPU's are not NaN). The entry
    // distance is compared only where every slab distance is finite in each
    // evaluation of SlabEval, and must equal (by value: the sign of a zero
    // entry is left open) the plain test evaluated one of those ways; how often
    // the GPU matched the CPU twin's bits is printed.
    constexpr size_t kRecords = 1u << 17;
    Inputs in(8);
    std::vector<Record> records(kRecords);
    for (Record& r : records) r = box_record(in, false);
    Comparison c("plain box test", [&](size_t i) { return describe_ray(records[i], "lo", "hi", false); });
    const std::vector<uint32_t> out = run(records, kOpBox, BoxTest::Plain);
    size_t entries = 0, hits = 0, entry_mismatch = 0, by_eval[2] = {0, 0}, by_bits[2] = {0, 0};
    for (size_t i = 0; i < kRecords; ++i) {
        const Record& r = records[i];
        bool finite = true;
        for (uint32_t k : {kInA, kInA + 1, kInA + 2, kInS, kInB, kInB + 1, kInB + 2, kInC, kInC + 1, kInC + 2, kInD,
                           kInD + 1, kInD + 2})
            finite = finite && std::isfinite(r.f[k]);
        finite = finite && (std::isfinite(r.f[kInTmax]) || r.f[kInTmax] == kInf);  // an unbounded ray is the usual one
        if (r.f[kInV] != 1.0f) finite = finite && std::isfinite(r.f[kInU]);
        if (!finite) continue;
        const RayPrep prep = cpu_prep(r, BoxTest::Plain);
        const float tmax = tmax_argument(r, prep);
        const glm::vec3 lo = r.vec(kInC), hi = r.vec(kInD);
        const uint32_t* g = &out[i * kOutStride];
        const float twin = intersect_box(prep, lo, hi, tmax);
        bool slabs_finite = true;
        float entry[2];
        for (SlabEval e : kSlabEvals) entry[int(e)] = plain_entry(e, prep, lo, hi, tmax, slabs_finite);
        // The fused evaluation here is the CPU twin itself.
        EXPECT_EQ(bits_of(entry[int(SlabEval::Fused)]), bits_of(twin)) << "record " << i;
        if (slabs_finite) {
            ++entries;
            hits += twin != gl::kMissT;
                        bool matched = false;
            for (SlabEval e : kSlabEvals) {
                const bool m = entry[int(e)] == float_of(g[0]);
                by_eval[int(e)] += m;
                by_bits[int(e)] += bits_of(entry[int(e)]) == g[0];
                matched = matched || m;
            }
            if (!matched) {
                ++entry_mismatch;
                c.floats(i, "intersect_box (fused; the split evaluation differs too)", twin, g[0]);
            }
        }
        c.floats(i, "padded(tmax argument)", padded(prep, tmax), g[1]);
        c.vec3(i, "prep.inv_dir", prep.inv_dir, g + kOutPrep);
        for (int a = 0; a < 3; ++a)
            if (!std::isnan(prep.org_inv[a])) c.floats(i, "prep.org_inv", prep.org_inv[a], g[kOutPrep + 3 + a]);
        c.floats(i, "prep.tmin", prep.tmin, g[kOutPrep + 6]);
        c.floats(i, "prep.tmax", prep.tmax, g[kOutPrep + 7]);
        c.uints(i, "prep.still", 0u, g[kOutPrep + 8]);
        c.uints(i, "prep.kx|ky<<4|kz<<8", uint32_t(prep.kx) | uint32_t(prep.ky) << 4 | uint32_t(prep.kz) << 8,
                g[kOutPrep + 9]);
        for (int a = 0; a < 3; ++a)
            if (!std::isnan(prep.shear[a])) c.floats(i, "prep.shear", prep.shear[a], g[kOutPrep + 10 + a]);
    }
    std::printf("[ parity ] plain: %zu entry distances compared, %zu boxes hit; GPU equal to the fused (CPU twin) / "
                "split evaluation: %zu / %zu (bit for bit: %zu / %zu); to neither: %zu\n",
                entries, hits, by_eval[0], by_eval[1], by_bits[0], by_bits[1], entry_mismatch);
    EXPECT_GE(entries, kRecords / 2);
    EXPECT_GE(hits, kRecords / 5);
    expect_clean(c, kRecords * 10);
}

// --- The watertight triangle test ---

// A triangle at a magnitude 10^U(-3, 6) (about a centre up to 10^3 times
// farther out) and a ray aimed at one of its vertices, a point on an edge
// (the midpoint or anywhere), its inside or just outside, from up to 100
// times its size away. `neighbour` (not null): the second triangle of the
// edge v0-v1, wound the other way, for the same ray.
Record triangle_record(Inputs& in, Record* neighbour) {
    Record r;
    const float m = in.magnitude(-3.0, 6.0);
    const glm::vec3 centre = in.unit() * (m * in.magnitude(-1.0, 3.0)) * static_cast<float>(in.pick(2));
    glm::vec3 v[4];
    for (glm::vec3& x : v) x = centre + in.unit() * m;
    if (in.chance(0.1)) v[2][in.pick(3)] = v[0][in.pick(3)];  // shared coordinates
    glm::vec3 target;
    const int i0 = in.pick(3), i1 = (i0 + 1) % 3;
    switch (in.pick(5)) {
        case 0: target = v[i0]; break;
        case 1: target = 0.5f * (v[i0] + v[i1]); break;
        case 2: target = v[i0] + static_cast<float>(in.uniform(0.0, 1.0)) * (v[i1] - v[i0]); break;
        case 3: target = v[0] + static_cast<float>(in.uniform(-0.1, 1.1)) * (v[1] - v[0]); break;  // the shared edge
        default: {
            float a = static_cast<float>(in.uniform(-0.1, 1.0)), b = static_cast<float>(in.uniform(-0.1, 1.0));
            target = v[0] + a * (v[1] - v[0]) + b * (v[2] - v[0]);
            break;
        }
    }
    glm::vec3 org = target + in.unit() * (m * in.magnitude(-1.0, 2.0));
    glm::vec3 dir = target - org;
    if (in.chance(0.3) && glm::length(dir) > 0.0f) dir = glm::normalize(dir);
    if (in.chance(0.05)) dir[in.pick(3)] = in.chance(0.5) ? 0.0f : -0.0f;
    if (in.chance(0.02)) {  // the ray starts at the target itself, on the triangle
        org = target;
        dir = in.unit();
    }
    float tmin = 0.0f, tmax = kInf;
    if (in.chance(0.1)) tmin = static_cast<float>(in.uniform(0.0, 1.5));
    if (in.chance(0.1)) tmax = static_cast<float>(in.uniform(0.5, 2.0));
    r.set(kInA, org);
    r.f[kInS] = tmin;
    r.set(kInB, dir);
    r.f[kInTmax] = tmax;
    r.set(kInC, v[0]);
    r.set(kInD, v[1]);
    r.set(kInE, v[2]);
    if (in.chance(0.8)) {
        r.f[kInV] = 1.0f;
    } else {
        r.f[kInV] = 0.0f;
        r.f[kInU] = static_cast<float>(in.uniform(0.5, 2.0));
    }
    if (neighbour) {
        *neighbour = r;
        neighbour->set(kInC, v[1]);
        neighbour->set(kInD, v[0]);
        neighbour->set(kInE, v[3]);
    }
    return r;
}

TEST_F(Parity, WatertightTriangleBitExact) {
    constexpr size_t kPairs = 1u << 16;
    Inputs in(9);
    std::vector<Record> records(2 * kPairs);
    for (size_t i = 0; i < kPairs; ++i) records[2 * i] = triangle_record(in, &records[2 * i + 1]);
    // Both ways of taking t (the triangle's plane, the sheared coordinates).
    for (TriangleTest triangle : {TriangleTest::Watertight, TriangleTest::Woop})
    for (BoxTest box : {BoxTest::Robust, BoxTest::Plain}) {
        const std::string mode = std::string(triangle_test_name(triangle)) + " triangle test, " + box_test_name(box);
        Comparison c(mode + " ray preparation", [&](size_t i) { return describe_ray(records[i], "v0", "v1", true); });
        const std::vector<uint32_t> out = run(records, kOpTriangle, box, OriginMethod::Offset, triangle);
        size_t hits = 0, edge_pairs_hit = 0;
        for (size_t i = 0; i < records.size(); ++i) {
            const Record& r = records[i];
            const RayPrep prep = cpu_prep(r, box, triangle);
            const uint32_t* g = &out[i * kOutStride];
            float t = kInf, u = 0.0f, v = 0.0f;
            const bool hit = intersect_triangle_watertight(prep, r.vec(kInC), r.vec(kInD), r.vec(kInE),
                                                           tmax_argument(r, prep), t, u, v);
            c.uints(i, "hit", hit ? 1u : 0u, g[0]);
            c.floats(i, "t", t, g[1]);
            c.floats(i, "u", u, g[2]);
            c.floats(i, "v", v, g[3]);
            if (box == BoxTest::Robust) {
                compare_prep(c, i, prep, g);
            } else {  // plain: inv_dir and org_inv may be infinite or NaN (1/0, 0 * inf)
                c.vec3(i, "prep.shear", prep.shear, g + kOutPrep + 10);
                c.uints(i, "prep.kx|ky<<4|kz<<8", uint32_t(prep.kx) | uint32_t(prep.ky) << 4 | uint32_t(prep.kz) << 8,
                        g[kOutPrep + 9]);
            }
            hits += hit;
            if (i % 2 == 1 && hit && g[0] == 1u && out[(i - 1) * kOutStride] == 1u) ++edge_pairs_hit;
        }
        std::printf("[ parity ] %s ray preparation: %zu of %zu rays hit; %zu edge pairs hit on both sides\n",
                    mode.c_str(), hits, records.size(), edge_pairs_hit);
        EXPECT_GE(hits, records.size() / 4);
        expect_clean(c, records.size() * 8);
    }
}

}  // namespace
}  // namespace canopy
