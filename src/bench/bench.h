// canopy bench: rays per second per structure and ray kind, with Embree
// measured in the same run on the very same rays and the same cores.
//
// Ray sets per scene (every tracer sees identical rays):
// - primary: the camera's rays (the scene's camera, or one framing it);
// - shadow: the shadow rays of a real render (the waves it traced, kept by
//   RenderOptions::capture). A scene without lights gets one point light,
//   placed by bench_light(), for this set only;
// - reflection: the reflection rays of a real render of the scene with every
//   material made a mirror (the models have few mirrors of their own), all
//   depths up to kReflectionDepth;
// - random: incoherent rays, origins uniform in the scene's box, directions
//   uniform on the sphere.
// Each of our structures is traced on the device `repeats` times from
// buffers uploaded once (GPU timestamps: median, min, max), and its hits are
// checked before its speed counts: a kernel is reported as wrong unless it
// returns exactly the hits of the CPU reference traversal of the same
// structure, and agrees with Embree (compare_hits' rule) on all but 1 ray in
// 1000 (the two triangle tests round differently on slivers and grazing
// rays; secondary rays that start on a surface aside). Embree runs rtcIntersect1/rtcOccluded1 on
// all cores (robust mode, as our watertight kernels; its default mode beside)
// and rtcIntersect8/rtcOccluded8 as the packet upper bound, timed by the wall
// clock over the same repeats.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "accel/accuracy.h"
#include "accel/structure.h"
#include "gpu/context.h"
#include "scene/scene.h"

namespace canopy {

enum class RayKind { Primary, Shadow, Reflection, Random };
const char* ray_kind_name(RayKind k);
RayKind parse_ray_kind(const std::string& name);  // throws InputError

// Reflection rays of the mirror render: depths 1 to this.
constexpr int kReflectionDepth = 3;

struct BenchOptions {
    std::vector<const StructureType*> accels = structures();
    std::vector<RayKind> kinds{RayKind::Primary, RayKind::Shadow, RayKind::Reflection, RayKind::Random};
    int width = 800, height = 600;   // the renders (primary rays: width * height)
    size_t random_rays = size_t(1) << 18;
    int repeats = 5;
    size_t count_sample = 20000;     // rays per set whose nodes and triangles are counted on the CPU
    bool sorted = true;              // also trace secondary and random rays in Morton order
    Params build;
    // Our kernels' box and triangle tests, and the renders' secondary-ray
    // origins (so the shadow and reflection sets are what that mode spawns).
    Accuracy accuracy;
    uint64_t seed = 1;
};

// A --quick run: 512 x 384, 2^17 random rays, 3 repeats.
BenchOptions quick_bench_options();

// The point light a scene without lights gets for the shadow set: above the
// box's centre and to one side, 1.5 extents away, so that shadows fall across
// the model (2/3 of the way to the box's (-x, +y, +z) corner direction).
Light bench_light(const Aabb& bounds);

struct RaySet {
    RayKind kind = RayKind::Primary;
    Query query = Query::Closest;
    std::vector<Ray> rays;
    std::string source;  // how the rays were made, for the report
    // Primary rays (an image's, in pixel order): its width, so the kernels
    // take them in bands of rows as a render does (GpuTracer::record).
    uint32_t image_width = 0;
};

std::vector<RaySet> make_ray_sets(gpu::Context& ctx, const Scene& scene, const BenchOptions& options);

struct Timing {
    double median_ms = 0.0, min_ms = 0.0, max_ms = 0.0;
};
// Mrays/s of `rays` traced in `ms`.
double mrays_per_s(size_t rays, double ms);
// The median of `v` (the mean of the middle two for an even count; 0 if empty).
double median(std::vector<double> v);
Timing summarize(std::vector<double> ms);

struct BenchRow {
    std::string scene, accel;
    RayKind kind = RayKind::Primary;
    size_t rays = 0;
    Timing time;
    // Secondary and random rays only: the same rays in morton_order
    // (trace/ray_order.h), sorted on the CPU in `sort_ms`, traced in
    // `sorted_time`; their hits, put back in ray order, are validated too.
    std::optional<Timing> sorted_time;
    double sort_ms = 0.0;
    bool sorted_valid = true;
    // Embree rtcIntersect1/rtcOccluded1 (robust) on the same rays, timed in
    // turn with this row's repeats (one Embree trace, one kernel run, ...),
    // so that a ratio compares times taken moments apart on a shared machine.
    Timing embree_time;
    double ratio_vs_embree = 0.0;    // our median Mrays/s over embree_time's
    double nodes_per_ray = 0.0;      // interior nodes (grid: cells) visited, mean over the counted sample
    double tris_per_ray = 0.0;       // triangles tested
    double build_ms = 0.0;
    size_t bytes = 0;
    std::optional<double> sah_cost;
    bool valid = true;               // hits equal the CPU reference's, and agree with Embree's (above)
    std::string validation;          // the comparison's summary
    size_t finished_on_cpu = 0;
};

struct EmbreeRow {
    std::string scene;
    RayKind kind = RayKind::Primary;
    size_t rays = 0;
    Timing robust1, default1, robust8;  // rtcIntersect1 robust, rtcIntersect1 default flags, rtcIntersect8 robust
    double build_ms = 0.0;
};

struct SceneBench {
    std::string scene;
    size_t triangles = 0;
    std::vector<RaySet> sets;  // kept for the report's ray counts and sources
    std::vector<BenchRow> rows;
    std::vector<EmbreeRow> embree;
};

// The check before a kernel's speed counts (see the top of this file): `hits`
// (the kernel's) against `cpu` (the CPU reference of the same structure) and
// `embree` on the rays of `set`. `exact_cpu`: the kernel must equal its CPU
// twin bit for bit (the robust tests, all `precise`); otherwise it may differ
// on 1 ray in 1000, the Embree budget: Moller-Trumbore runs in the kernels
// without `precise` (a compiler may fuse it), and the plain box test's fma()
// may be split into a multiply and an add (GLSL allows it; lavapipe does).
struct Validation {
    bool valid = true;
    std::string summary;
};
Validation validate_hits(const RaySet& set, const TriangleSoup& soup, const std::vector<Hit>& hits,
                         const std::vector<Hit>& cpu, const std::vector<Hit>& embree, bool exact_cpu = true);

// Everything for one scene; `log` (may be empty) gets a line per measurement.
SceneBench bench_scene(gpu::Context& ctx, const Scene& scene, const BenchOptions& options,
                       const std::function<void(const std::string&)>& log = {});

// The report: JSON as documented in the README, and a markdown table.
std::string bench_json(const std::string& device, const std::vector<SceneBench>& scenes);
std::string bench_markdown(const std::string& device, const std::vector<SceneBench>& scenes);

}  // namespace canopy
