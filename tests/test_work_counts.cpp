// Per-ray traversal work from the GPU trace kernels (GpuTracer::trace_counted,
// the kSpecCountWork kernels) against the CPU twins' TraversalCounts, ray by
// ray, for every structure, both queries, camera and incoherent rays, both
// kernel variants (descriptors and by address); and the heat map that shows
// those counts (src/view/heatmap.h).
#include <cstring>
#include <limits>
#include <numeric>
#include <random>

#include "render/renderer.h"
#include "scene/generators.h"
#include "scene/scene.h"
#include "test_support.h"
#include "trace/gpu_tracer.h"
#include "view/heatmap.h"

namespace canopy {
namespace {

bool same_hit(const Hit& a, const Hit& b) { return std::memcmp(&a, &b, sizeof(Hit)) == 0; }

struct Totals {
    uint64_t nodes = 0, triangles = 0, max_nodes = 0, min_nodes = UINT64_MAX;
};

class WorkCountsTest : public test::VulkanTest<::testing::TestWithParam<const StructureType*>> {
protected:
    // The counting kernel's hits are the plain kernel's, bit for bit; its
    // counts are the CPU twin's for every ray, whose hits are the same too.
    // `image_width`: the rays are an image's, traced in bands of rows (the
    // viewer's heat maps), which must change nothing of the above.
    Totals check(GpuTracer& gpu, const std::vector<Ray>& rays, Query query, const std::string& name,
                 uint32_t image_width = 0) {
        const std::string what = GetParam()->name + ", " + name +
                                 (query == Query::Any ? ", any hit" : ", closest hit") +
                                 (image_width ? ", in bands of rows" : "");
        std::vector<TraversalCounts> counts;
        const std::vector<Hit> counted = gpu.trace_counted(rays, query, counts, image_width);
        const std::vector<Hit> plain = gpu.trace(rays, query);
        Totals totals;
        EXPECT_EQ(counted.size(), rays.size()) << what;
        EXPECT_EQ(counts.size(), rays.size()) << what;
        if (counted.size() != rays.size() || counts.size() != rays.size()) return totals;

        std::vector<Hit> cpu_hits(rays.size());
        std::vector<TraversalCounts> cpu(rays.size());
        tbb::parallel_for(size_t(0), rays.size(), [&](size_t i) {
            cpu_hits[i] = trace_cpu(gpu.structure(), rays[i], query, &cpu[i], gpu.accuracy());
        });
        size_t plain_differ = 0, cpu_differ = 0, nodes_differ = 0, triangles_differ = 0, hits = 0;
        size_t first_bad = rays.size();
        for (size_t i = 0; i < rays.size(); ++i) {
            plain_differ += !same_hit(counted[i], plain[i]);
            cpu_differ += !same_hit(counted[i], cpu_hits[i]);
            const bool nodes_bad = counts[i].nodes != cpu[i].nodes, triangles_bad = counts[i].triangles != cpu[i].triangles;
            nodes_differ += nodes_bad;
            triangles_differ += triangles_bad;
            if ((nodes_bad || triangles_bad) && first_bad == rays.size()) first_bad = i;
            hits += is_hit(counted[i]);
            totals.nodes += counts[i].nodes;
            totals.triangles += counts[i].triangles;
            totals.max_nodes = std::max(totals.max_nodes, counts[i].nodes);
            totals.min_nodes = std::min(totals.min_nodes, counts[i].nodes);
        }
        std::printf("[ %s ] %zu rays, %zu hits: %.2f nodes and %.2f triangles per ray (%llu to %llu nodes)\n",
                    what.c_str(), rays.size(), hits, double(totals.nodes) / double(rays.size()),
                    double(totals.triangles) / double(rays.size()), (unsigned long long)totals.min_nodes,
                    (unsigned long long)totals.max_nodes);
        EXPECT_EQ(plain_differ, 0u) << what << ": the counting kernel's hits differ from the plain kernel's";
        EXPECT_EQ(cpu_differ, 0u) << what << ": GPU hits differ from the CPU twin's";
        EXPECT_EQ(nodes_differ, 0u) << what << ": node counts differ from the CPU twin's";
        EXPECT_EQ(triangles_differ, 0u) << what << ": triangle counts differ from the CPU twin's";
        if (first_bad < rays.size())
            ADD_FAILURE() << what << ": first differing ray " << first_bad << ": GPU " << counts[first_bad].nodes << " nodes, "
                          << counts[first_bad].triangles << " triangles; CPU " << cpu[first_bad].nodes << ", "
                          << cpu[first_bad].triangles;
        // The comparison means something only where there is work to count,
        // and work that differs from ray to ray.
        EXPECT_GT(totals.nodes, rays.size() / 2) << what;
        EXPECT_GT(totals.triangles, 0u) << what;
        EXPECT_LT(totals.min_nodes, totals.max_nodes) << what;
        EXPECT_GT(hits, 0u) << what;
        return totals;
    }
};

// Rays ending at the point they aim at (test::mixed_rays' aimed rays end at
// t = 1, the others are unit): segments, as shadow rays are.
std::vector<Ray> as_segments(std::vector<Ray> rays, float tmax) {
    for (Ray& r : rays) r.tmax = tmax;
    return rays;
}

TEST_P(WorkCountsTest, CornellBoxCameraRays) {
    const Scene scene = builtin_cornell_box();
    const std::vector<Ray> rays = camera_rays(*ctx_, render_camera(scene), 160, 120);
    GpuTracer gpu(*ctx_, scene.soup, *GetParam());
    check(gpu, rays, Query::Closest, "Cornell box primary");
    check(gpu, rays, Query::Closest, "Cornell box primary", 160);
    check(gpu, rays, Query::Any, "Cornell box primary");
    // From a point inside the box, in every direction: most rays start amid
    // the structure, not outside it.
    const std::vector<Ray> inside = test::rays_from_inside(test::grown(scene.soup.bounds(), 0.5f), 20000, 5);
    check(gpu, inside, Query::Closest, "Cornell box from inside");
    check(gpu, as_segments(inside, 0.3f * glm::length(scene.soup.bounds().extent())), Query::Any,
          "Cornell box segments from inside");
}

TEST_P(WorkCountsTest, IncoherentRaysThroughARandomSoup) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 20000, 0.05f, 81, 0);
    const std::vector<Ray> rays = test::mixed_rays(soup, 40000, 82);
    GpuTracer gpu(*ctx_, soup, *GetParam());
    const Totals closest = check(gpu, rays, Query::Closest, "random soup, incoherent");
    const Totals any = check(gpu, as_segments(rays, 1.0f), Query::Any, "random soup, incoherent segments");
    // An any-hit walk of segments stops early: less work than the closest hits.
    EXPECT_LT(any.triangles, closest.triangles);
}

TEST_P(WorkCountsTest, TerrainCameraRays) {
    TriangleSoup soup;
    add_terrain(soup, 96, 0);
    const std::vector<Ray> rays = camera_rays(*ctx_, frame_bounds(soup.bounds()), 160, 120);
    GpuTracer gpu(*ctx_, soup, *GetParam());
    check(gpu, rays, Query::Closest, "terrain primary");
    check(gpu, rays, Query::Closest, "terrain primary", 160);
    check(gpu, rays, Query::Any, "terrain primary");
}

// The by-address kernels (layout.h) count the same, their work buffer a descriptor.
TEST_P(WorkCountsTest, ByAddressKernels) {
    ctx_ = std::make_unique<gpu::Context>(gpu::ContextOptions{-1, true, true});
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 10000, 0.05f, 83, 0);
    const std::vector<Ray> rays = test::mixed_rays(soup, 20000, 84);
    GpuTracer gpu(*ctx_, soup, *GetParam());
    ASSERT_TRUE(gpu.by_address());
    check(gpu, rays, Query::Closest, "by address, random soup");
    check(gpu, as_segments(rays, 1.0f), Query::Any, "by address, random soup segments");
}

// The counting pipelines are made on first use only, and the plain ones are
// not made by a counted trace.
TEST_P(WorkCountsTest, CountingPipelinesAreCreatedOnFirstUse) {
    const Scene scene = builtin_cornell_box();
    const std::vector<Ray> rays = camera_rays(*ctx_, render_camera(scene), 32, 24);
    GpuTracer gpu(*ctx_, scene.soup, *GetParam());
    gpu.trace(rays);
    EXPECT_TRUE(gpu.has_pipeline(Query::Closest));
    EXPECT_FALSE(gpu.has_pipeline(Query::Closest, true));
    std::vector<TraversalCounts> counts;
    gpu.trace_counted(rays, Query::Any, counts);
    EXPECT_TRUE(gpu.has_pipeline(Query::Any, true));
    EXPECT_FALSE(gpu.has_pipeline(Query::Any));
    EXPECT_FALSE(gpu.has_pipeline(Query::Closest, true));
    std::vector<TraversalCounts> empty_counts{TraversalCounts{1, 2}};
    EXPECT_TRUE(gpu.trace_counted({}, Query::Closest, empty_counts).empty());
    EXPECT_TRUE(empty_counts.empty());
}

// Rays the driver cuts short are finished on the CPU, and so are their counts
// (the kernel's are partial): whether or not this driver ever cuts one, every
// kIncomplete ray's counts become the CPU twin's, and no other ray's change.
TEST_P(WorkCountsTest, UnfinishedRaysTakeTheCpuTwinsCounts) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 5000, 0.1f, 85, 0);
    const std::vector<Ray> rays = test::mixed_rays(soup, 10000, 86);
    GpuTracer gpu(*ctx_, soup, *GetParam());
    for (Query query : {Query::Closest, Query::Any}) {
        std::vector<TraversalCounts> full;
        const std::vector<Hit> full_hits = gpu.trace_counted(rays, query, full);
        std::vector<Hit> hits = full_hits;
        std::vector<TraversalCounts> counts = full;
        size_t marked = 0;
        for (size_t i = 0; i < hits.size(); i += 7, ++marked) {
            hits[i] = Hit{0.0f, gl::kIncomplete, 0.0f, 0.0f};
            counts[i] = TraversalCounts{counts[i].nodes / 2 + 1000, 3};  // partial, as the kernel left it
        }
        EXPECT_EQ(gpu.finish_on_cpu(rays.data(), hits.data(), hits.size(), query, counts.data()), marked);
        for (size_t i = 0; i < hits.size(); ++i) {
            TraversalCounts expected;
            Hit expected_hit = full_hits[i];
            if (i % 7 == 0) {
                expected_hit = trace_cpu(gpu.structure(), rays[i], query, &expected, gpu.accuracy());
            } else {
                expected = full[i];
            }
            ASSERT_TRUE(same_hit(hits[i], expected_hit)) << "ray " << i;
            ASSERT_EQ(counts[i].nodes, expected.nodes) << "ray " << i;
            ASSERT_EQ(counts[i].triangles, expected.triangles) << "ray " << i;
        }
    }
}

// The counts of a camera's rays as an image: one pixel per ray.
TEST_P(WorkCountsTest, HeatImageOfCameraRays) {
    const Scene scene = builtin_cornell_box();
    const int w = 64, h = 48;
    GpuTracer gpu(*ctx_, scene.soup, *GetParam());
    std::vector<TraversalCounts> counts;
    gpu.trace_counted(camera_rays(*ctx_, render_camera(scene), w, h), Query::Closest, counts);
    for (HeatMetric metric : {HeatMetric::Nodes, HeatMetric::Triangles}) {
        const std::vector<uint32_t> values = heat_values(counts, metric);
        ASSERT_EQ(values.size(), counts.size());
        for (size_t i = 0; i < values.size(); ++i)
            ASSERT_EQ(values[i], metric == HeatMetric::Nodes ? counts[i].nodes : counts[i].triangles);
        const Image image = heat_image(values, w, h, heat_scale_max(values));
        EXPECT_EQ(image.width, w);
        EXPECT_EQ(image.height, h);
        ASSERT_EQ(image.pixels.size(), size_t(w) * h);
        // The fewest counted and the most: different colours (unless the
        // fewest is at the scale already, then the top colour both).
        const uint32_t scale = heat_scale_max(values);
        const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
        ASSERT_LT(*lo, *hi);
        EXPECT_EQ(image.pixels[size_t(lo - values.begin())] != image.pixels[size_t(hi - values.begin())], *lo < scale);
    }
}

INSTANTIATE_TEST_SUITE_P(Structures, WorkCountsTest, ::testing::ValuesIn(structures()), test::structure_name);

// --- The heat map itself (no device). ---

// Rec. 709 luma of a pixel's 8-bit channels, and of a colour in [0, 1] in 8-bit units.
double luma(uint32_t p) {
    return 0.2126 * double(p & 0xFFu) + 0.7152 * double((p >> 8) & 0xFFu) + 0.0722 * double((p >> 16) & 0xFFu);
}
double luma(const glm::vec3& c) { return 255.0 * (0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b); }

uint32_t channel(uint32_t p, int c) { return (p >> (8 * c)) & 0xFFu; }

TEST(HeatMap, ColourMapIsContinuousWithLuminanceRisingStrictly) {
    constexpr int kSamples = 4000;
    glm::vec3 prev = heat_colour(0.0f);
    for (int i = 1; i <= kSamples; ++i) {
        const glm::vec3 c = heat_colour(float(i) / kSamples);
        ASSERT_GT(luma(c), luma(prev)) << "t = " << float(i) / kSamples;
        // No jumps: a step of 1/4000 in t moves no channel by more than 1/100.
        ASSERT_LE(glm::length(c - prev), 0.01f) << "t = " << float(i) / kSamples;
        for (int k = 0; k < 3; ++k) ASSERT_TRUE(c[k] >= 0.0f && c[k] <= 1.0f);
        prev = c;
    }
    // Dark to light over most of the range (a map whose ends are near black
    // and near white in lightness), and clamped outside [0, 1].
    EXPECT_GT(luma(heat_colour(1.0f)) - luma(heat_colour(0.0f)), 0.5 * 255.0);
    EXPECT_EQ(heat_colour(-3.0f), heat_colour(0.0f));
    EXPECT_EQ(heat_colour(7.0f), heat_colour(1.0f));
    EXPECT_EQ(heat_colour(std::numeric_limits<float>::quiet_NaN()), heat_colour(0.0f));
    EXPECT_EQ(heat_colour(std::numeric_limits<float>::infinity()), heat_colour(1.0f));
}

TEST(HeatMap, PixelsFollowTheColourMapAndClampAboveTheScale) {
    for (uint32_t scale : {1u, 7u, 200u, 100000u}) {
        // Every value from 0 to well past the scale, in a shuffled order, so a
        // pixel's colour must come from its own value, not its position.
        const uint32_t top = scale + scale / 2 + 10;
        std::vector<uint32_t> values(top + 1);
        std::iota(values.begin(), values.end(), 0u);
        std::shuffle(values.begin(), values.end(), std::mt19937_64(scale));
        const Image image = heat_image(values, int(values.size()), 1, scale);
        ASSERT_EQ(image.pixels.size(), values.size());
        std::vector<uint32_t> by_value(top + 1);
        for (size_t i = 0; i < values.size(); ++i) by_value[values[i]] = image.pixels[i];
        for (uint32_t v = 0; v <= top; ++v) {
            const uint32_t p = by_value[v];
            ASSERT_EQ(channel(p, 3), 255u) << "opaque";
            // The colour map at value / scale, to the nearest 8-bit step.
            const glm::vec3 c = heat_colour(float(std::min(v, scale)) / float(scale));
            for (int k = 0; k < 3; ++k) ASSERT_LE(std::fabs(double(channel(p, k)) - 255.0 * c[k]), 0.5 + 1e-3) << v;
            if (v >= scale) {
                ASSERT_EQ(p, by_value[scale]) << "clamped above the scale: " << v;
            } else if (v > 0) {
                // Luminance never falls by more than rounding each channel can
                // take away (at most half a step each).
                ASSERT_GE(luma(p), luma(by_value[v - 1]) - 1.0) << v;
            }
        }
        // And over a tenth of the scale it rises clearly.
        if (scale >= 10) {
            for (uint32_t v = 0; v + scale / 10 <= scale; v += scale / 10) {
                EXPECT_GT(luma(by_value[v + scale / 10]), luma(by_value[v]) + 5.0) << v;
            }
        }
        EXPECT_GT(luma(by_value[scale]), luma(by_value[0]) + 100.0);
    }
    // A scale of 0 counts as 1: 0 is the bottom colour, anything else the top.
    const Image image = heat_image({0, 1, 5}, 3, 1, 0);
    const Image ref = heat_image({0, 1, 1}, 3, 1, 1);
    EXPECT_EQ(image.pixels, ref.pixels);
    EXPECT_NE(image.pixels[0], image.pixels[1]);
}

TEST(HeatMap, RowMajorAndRejectsAWrongSize) {
    std::vector<uint32_t> values(6 * 4, 0);
    values[2 * 6 + 5] = 9;  // row 2, column 5
    const Image image = heat_image(values, 6, 4, 9);
    EXPECT_EQ(image.width, 6);
    EXPECT_EQ(image.height, 4);
    for (size_t i = 0; i < image.pixels.size(); ++i)
        EXPECT_EQ(image.pixels[i] == image.pixels[0], i != 2 * 6 + 5) << i;
    EXPECT_THROW(heat_image(values, 5, 4, 9), std::invalid_argument);
    EXPECT_THROW(heat_image(values, -6, -4, 9), std::invalid_argument);
    EXPECT_TRUE(heat_image({}, 0, 0, 1).pixels.empty());
}

// The nearest-rank 99th percentile: at least 99% of the values are at or
// below it and fewer than 99% below it; so one outlier moves it not at all.
void expect_percentile(const std::vector<uint32_t>& values, uint32_t scale) {
    const size_t at_or_below = size_t(std::count_if(values.begin(), values.end(), [&](uint32_t v) { return v <= scale; }));
    const size_t below = size_t(std::count_if(values.begin(), values.end(), [&](uint32_t v) { return v < scale; }));
    EXPECT_GE(double(at_or_below), 0.99 * double(values.size())) << scale;
    if (scale > 1) {
        EXPECT_LT(double(below), 0.99 * double(values.size())) << scale;
    }
}

TEST(HeatMap, ScaleIgnoresAnOutlier) {
    std::mt19937_64 rng(91);
    std::vector<uint32_t> values(20000);
    std::uniform_int_distribution<uint32_t> typical(0, 300);
    for (uint32_t& v : values) v = typical(rng);
    const uint32_t before = heat_scale_max(values);
    expect_percentile(values, before);
    const uint32_t largest = *std::max_element(values.begin(), values.end());
    values[12345] = 4000000000u;  // one ray that went badly
    const uint32_t after = heat_scale_max(values);
    expect_percentile(values, after);
    EXPECT_LE(after, largest);
    EXPECT_LE(after, before + 1);  // one value of 20000 moves the rank by at most one place
    // The image at that scale: the outlier shows the top colour, as does
    // every value at or above the scale, while values below it stay distinct.
    const Image image = heat_image(values, 200, 100, after);
    for (size_t i = 0; i < values.size(); ++i)
        if (values[i] >= after) {
            ASSERT_EQ(image.pixels[i], image.pixels[12345]) << i;
        }
    // Nothing but zeros, or nothing at all: a scale of 1, not 0.
    EXPECT_EQ(heat_scale_max(std::vector<uint32_t>(100, 0)), 1u);
    EXPECT_EQ(heat_scale_max(std::vector<uint32_t>{}), 1u);
    // Many equal values and a few outliers (under 1%).
    std::vector<uint32_t> flat(1000, 5);
    for (int i = 0; i < 9; ++i) flat[size_t(i) * 100] = 1000000u + uint32_t(i);
    EXPECT_EQ(heat_scale_max(flat), 5u);
}

}  // namespace
}  // namespace canopy
