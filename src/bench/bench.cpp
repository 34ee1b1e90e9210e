#include "bench/bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>

#include "render/renderer.h"
#include "trace/compare.h"
#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"
#include "trace/ray_order.h"
#include "util/json.h"
#include "util/name_table.h"

namespace canopy {

namespace {

constexpr auto kRayKinds =
    name_table<RayKind>(std::pair{RayKind::Primary, "primary"}, std::pair{RayKind::Shadow, "shadow"},
                        std::pair{RayKind::Reflection, "reflection"}, std::pair{RayKind::Random, "random"});

}  // namespace

const char* ray_kind_name(RayKind k) { return kRayKinds.name(k); }

RayKind parse_ray_kind(const std::string& name) {
    if (const auto k = kRayKinds.find(name)) return *k;
    throw InputError("--rays " + name + ": expected " + kRayKinds.list());
}

BenchOptions quick_bench_options() {
    BenchOptions o;
    o.width = 512;
    o.height = 384;
    o.random_rays = size_t(1) << 17;
    o.repeats = 3;
    o.count_sample = 5000;
    return o;
}

Light bench_light(const Aabb& bounds) {
    const glm::vec3 e = bounds.extent();
    const float size = std::max({e.x, e.y, e.z, 1e-30f});
    Light l;
    l.name = "bench light";
    l.position = bounds.center() + 1.5f * size * glm::normalize(glm::vec3(-1.0f, 1.0f, 1.0f));
    // About as bright at the model as a unit light one extent away.
    l.intensity = 2.25f * size * size;
    return l;
}

double mrays_per_s(size_t rays, double ms) { return ms > 0.0 ? double(rays) / (ms * 1e3) : 0.0; }

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

Timing summarize(std::vector<double> ms) {
    Timing t;
    if (ms.empty()) return t;
    t.median_ms = median(ms);
    t.min_ms = *std::min_element(ms.begin(), ms.end());
    t.max_ms = *std::max_element(ms.begin(), ms.end());
    return t;
}

namespace {

// The rays of every captured wave of `kind` in a render of `scene`.
std::vector<Ray> captured(gpu::Context& ctx, const Scene& scene, const BenchOptions& options,
                          CapturedWave::Kind kind, int max_depth) {
    RenderOptions o;
    o.width = options.width;
    o.height = options.height;
    o.backend = Backend::embree();  // the rays do not depend on who traces them, within the tolerance
    o.accuracy = options.accuracy;
    o.capture = true;
    o.effects.max_depth = max_depth;
    o.effects.reflections = kind == CapturedWave::Kind::Reflection;
    o.effects.shadows = kind == CapturedWave::Kind::Shadow;
    RenderStats st;
    render(ctx, scene, o, &st);
    std::vector<Ray> rays;
    for (const CapturedWave& w : st.captured)
        if (w.kind == kind) rays.insert(rays.end(), w.rays.begin(), w.rays.end());
    return rays;
}

// Hit/miss differences where the tracer that hits does so within float error
// of the ray's origin: t * |d| at most 1e-5 of the origin's largest coordinate
// (or of 1e-30, for origins at 0).
size_t origin_on_surface_disagreements(const std::vector<Ray>& rays, const std::vector<Hit>& a,
                                       const std::vector<Hit>& b) {
    size_t n = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
        if (is_hit(a[i]) == is_hit(b[i])) continue;
        const Hit& h = is_hit(a[i]) ? a[i] : b[i];
        const glm::dvec3 o(origin(rays[i])), d(direction(rays[i]));
        const double scale = std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z), 1e-30});
        n += double(h.t) * glm::length(d) <= 1e-5 * scale;
    }
    return n;
}

std::vector<Ray> random_rays(const Aabb& box, size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f), s(-1.0f, 1.0f);
    std::vector<Ray> rays;
    rays.reserve(count);
    const glm::vec3 e = box.extent();
    while (rays.size() < count) {
        const glm::vec3 d(s(rng), s(rng), s(rng));
        const float len2 = glm::dot(d, d);
        if (len2 > 1.0f || len2 < 1e-6f) continue;  // uniform on the sphere, by rejection
        const glm::vec3 o = box.lo + glm::vec3(u(rng), u(rng), u(rng)) * e;
        rays.push_back(make_ray(o, d / std::sqrt(len2)));
    }
    return rays;
}

}  // namespace

std::vector<RaySet> make_ray_sets(gpu::Context& ctx, const Scene& scene, const BenchOptions& options) {
    std::vector<RaySet> sets;
    for (RayKind kind : options.kinds) {
        RaySet set;
        set.kind = kind;
        if (kind == RayKind::Primary) {
            set.rays = camera_rays(ctx, render_camera(scene), options.width, options.height);
            set.source = std::to_string(options.width) + "x" + std::to_string(options.height) + " camera rays";
            set.image_width = uint32_t(options.width);
        } else if (kind == RayKind::Shadow) {
            set.query = Query::Any;
            Scene lit = scene;
            if (lit.lights.empty()) lit.lights.push_back(bench_light(scene.soup.bounds()));
            set.rays = captured(ctx, lit, options, CapturedWave::Kind::Shadow, 0);
            set.source = "shadow rays of a render, " + std::to_string(lit.lights.size()) + " light(s)" +
                         (scene.lights.empty() ? " (bench_light)" : "");
        } else if (kind == RayKind::Reflection) {
            Scene mirrored = scene;
            for (Material& m : mirrored.materials) {
                m.metallic = 1.0f;
                m.roughness = 0.0f;
                m.base_color = glm::vec4(0.9f, 0.9f, 0.9f, 1.0f);
            }
            mirrored.lights.clear();
            set.rays = captured(ctx, mirrored, options, CapturedWave::Kind::Reflection, kReflectionDepth);
            set.source = "reflection rays (depths 1-" + std::to_string(kReflectionDepth) +
                         ") of a render with every material a mirror";
        } else {
            set.rays = random_rays(scene.soup.bounds(), options.random_rays, options.seed);
            set.source = "origins uniform in the scene's box, directions uniform";
        }
        sets.push_back(std::move(set));
    }
    return sets;
}

Validation validate_hits(const RaySet& set, const TriangleSoup& soup, const std::vector<Hit>& hits,
                         const std::vector<Hit>& cpu, const std::vector<Hit>& embree, bool exact_cpu) {
    size_t vs_cpu = 0;
    for (size_t i = 0; i < hits.size(); ++i)
        vs_cpu += is_hit(hits[i]) != is_hit(cpu[i]) ||
                  (is_hit(hits[i]) && (hits[i].triangle != cpu[i].triangle || hits[i].t != cpu[i].t));
    size_t vs_embree = 0;
    std::string embree_summary;
    if (set.query == Query::Any) {
        for (size_t i = 0; i < hits.size(); ++i) vs_embree += is_hit(hits[i]) != is_hit(embree[i]);
        embree_summary = std::to_string(vs_embree) + " differ from Embree on hit or miss";
    } else {
        const Agreement a = compare_hits(set.rays, embree, hits, 1e-5, &soup, set.kind != RayKind::Primary);
        // A secondary ray whose origin lies on a surface within float error (a
        // mirror corner: offset off one face onto the plane of the next) hits
        // it at t ~ 0 for one tracer and not the other.
        const size_t on_surface = origin_on_surface_disagreements(set.rays, embree, hits);
        vs_embree = a.hit_miss_differ + a.edge_ambiguous + a.id_differ_not_tie + a.t_differ - on_surface;
        embree_summary = "vs Embree: " + a.summary() + "; " + std::to_string(on_surface) +
                         " of the hit/miss differences start on a surface (t*|d| <= 1e-5 of the origin)";
    }
    Validation v;
    const double budget = 1e-3 * double(hits.size());
    v.valid = (exact_cpu ? vs_cpu == 0 : double(vs_cpu) <= budget) && double(vs_embree) <= budget;
    v.summary = std::to_string(vs_cpu) + " rays differ from the CPU reference" +
                (exact_cpu ? "" : " (a fast test: its rounding is the compiler's, 1 in 1000 allowed)") + "; " +
                embree_summary;
    return v;
}

SceneBench bench_scene(gpu::Context& ctx, const Scene& scene, const BenchOptions& options,
                       const std::function<void(const std::string&)>& log) {
    auto say = [&](const std::string& s) {
        if (log) log(s);
    };
    SceneBench out;
    out.scene = scene.name;
    out.triangles = scene.soup.size();
    out.sets = make_ray_sets(ctx, scene, options);
    const int repeats = std::max(options.repeats, 1);

    // Embree first: the reference hits and the reference speed.
    std::vector<std::vector<Hit>> reference(out.sets.size());
    EmbreeTracer robust(scene.soup, RTC_BUILD_QUALITY_MEDIUM, true);
    {
        EmbreeTracer fast(scene.soup, RTC_BUILD_QUALITY_MEDIUM, false);
        for (size_t s = 0; s < out.sets.size(); ++s) {
            const RaySet& set = out.sets[s];
            EmbreeRow row;
            row.scene = scene.name;
            row.kind = set.kind;
            row.rays = set.rays.size();
            row.build_ms = robust.build_ms();
            std::vector<double> r1, d1, r8;
            for (int i = 0; i < repeats; ++i) {
                reference[s] = robust.trace(set.rays, set.query);
                r1.push_back(robust.trace_ms());
                fast.trace(set.rays, set.query);
                d1.push_back(fast.trace_ms());
                robust.trace_packets(set.rays, set.query);
                r8.push_back(robust.trace_ms());
            }
            row.robust1 = summarize(r1);
            row.default1 = summarize(d1);
            row.robust8 = summarize(r8);
            char line[256];
            std::snprintf(line, sizeof line, "%s %s: %zu rays, embree %.2f Mrays/s (default flags %.2f, packets of 8 %.2f)",
                          scene.name.c_str(), ray_kind_name(set.kind), set.rays.size(),
                          mrays_per_s(row.rays, row.robust1.median_ms), mrays_per_s(row.rays, row.default1.median_ms),
                          mrays_per_s(row.rays, row.robust8.median_ms));
            say(line);
            out.embree.push_back(row);
        }
    }

    // Bit equality with the CPU twin only for the robust tests (validate_hits).
    const bool exact_twin = options.accuracy.watertight() && options.accuracy.robust_box();
    for (const StructureType* type : options.accels) {
        GpuTracer gpu(ctx, scene.soup, *type, options.build, options.accuracy);
        const StructureStats& stats = gpu.structure().stats;
        for (size_t s = 0; s < out.sets.size(); ++s) {
            const RaySet& set = out.sets[s];
            BenchRow row;
            row.scene = scene.name;
            row.accel = type->name;
            row.kind = set.kind;
            row.rays = set.rays.size();
            row.build_ms = stats.build_ms;
            row.bytes = stats.bytes;
            row.sah_cost = stats.sah_cost;
            std::vector<Hit> hits;
            const size_t before = gpu.finished_on_cpu();
            // The kernel and Embree in turn: on this shared machine the speed of
            // both drifts by tens of percent within a minute, the kernel's more.
            std::vector<double> ours, theirs;
            for (int i = 0; i < repeats; ++i) {
                robust.trace(set.rays, set.query);
                theirs.push_back(robust.trace_ms());
                ours.push_back(gpu.time_trace(set.rays, set.query, 1, hits, nullptr, set.image_width)[0]);
            }
            row.time = summarize(ours);
            row.embree_time = summarize(theirs);
            row.finished_on_cpu = gpu.finished_on_cpu() - before;
            const double embree = mrays_per_s(row.rays, row.embree_time.median_ms);
            row.ratio_vs_embree = embree > 0 ? mrays_per_s(row.rays, row.time.median_ms) / embree : 0.0;

            const std::vector<Hit> cpu = CpuTracer(gpu.structure(), options.accuracy).trace(set.rays, set.query);
            const Validation v = validate_hits(set, scene.soup, hits, cpu, reference[s], exact_twin);
            row.valid = v.valid;
            row.validation = v.summary;

            if (options.sorted && set.kind != RayKind::Primary) {
                const auto start = std::chrono::steady_clock::now();
                const std::vector<uint32_t> order = morton_order(set.rays);
                std::vector<Ray> sorted(set.rays.size());
                for (size_t k = 0; k < order.size(); ++k) sorted[k] = set.rays[order[k]];
                row.sort_ms = ms_since(start);
                std::vector<Hit> sorted_hits;
                row.sorted_time = summarize(gpu.time_trace(sorted, set.query, repeats, sorted_hits));
                std::vector<Hit> unsorted(sorted_hits.size());
                for (size_t k = 0; k < order.size(); ++k) unsorted[order[k]] = sorted_hits[k];
                const Validation sv = validate_hits(set, scene.soup, unsorted, cpu, reference[s], exact_twin);
                row.sorted_valid = sv.valid;
                if (!sv.valid) row.validation += "; sorted: " + sv.summary;
            }

            // Work per ray, from the CPU reference of the same kernel on a sample.
            TraversalCounts counts;
            const size_t step = std::max<size_t>(1, set.rays.size() / std::max<size_t>(options.count_sample, 1));
            size_t counted = 0;
            for (size_t i = 0; i < set.rays.size(); i += step, ++counted) trace_cpu(gpu.structure(), set.rays[i], set.query, &counts, options.accuracy);
            row.nodes_per_ray = counted ? double(counts.nodes) / double(counted) : 0.0;
            row.tris_per_ray = counted ? double(counts.triangles) / double(counted) : 0.0;

            char line[320];
            std::snprintf(line, sizeof line,
                          "%s %s %s: %.3f Mrays/s (%.3f-%.3f), %.3f x embree, %.1f nodes and %.1f triangles per ray%s",
                          scene.name.c_str(), row.accel.c_str(), ray_kind_name(set.kind),
                          mrays_per_s(row.rays, row.time.median_ms), mrays_per_s(row.rays, row.time.max_ms),
                          mrays_per_s(row.rays, row.time.min_ms), row.ratio_vs_embree, row.nodes_per_ray,
                          row.tris_per_ray, row.valid ? "" : " -- WRONG: its hits fail the validation");
            say(line);
            if (row.sorted_time) {
                std::snprintf(line, sizeof line, "  in Morton order: %.3f Mrays/s (%.2f x unsorted; the sort: %.1f ms on the CPU)%s",
                              mrays_per_s(row.rays, row.sorted_time->median_ms),
                              row.sorted_time->median_ms > 0 ? row.time.median_ms / row.sorted_time->median_ms : 0.0,
                              row.sort_ms, row.sorted_valid ? "" : " -- WRONG");
                say(line);
            }
            if (!row.valid || !row.sorted_valid) say("  " + row.validation);
            out.rows.push_back(row);
        }
    }
    return out;
}

namespace {

std::string num(double v) {
    if (!std::isfinite(v)) return "null";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

}  // namespace

std::string bench_json(const std::string& device, const std::vector<SceneBench>& scenes) {
    std::ostringstream j;
    j << "{\"device\": " << json_string(device) << ", \"results\": [";
    bool first = true;
    for (const SceneBench& sb : scenes)
        for (const BenchRow& r : sb.rows) {
            j << (first ? "" : ",") << "\n  {\"scene\": " << json_string(r.scene) << ", \"accel\": " << json_string(r.accel)
              << ", \"rays\": " << json_string(ray_kind_name(r.kind)) << ", \"ray_count\": " << r.rays
              << ", \"mrays_s\": " << num(mrays_per_s(r.rays, r.time.median_ms))
              << ", \"mrays_s_min\": " << num(mrays_per_s(r.rays, r.time.max_ms))
              << ", \"mrays_s_max\": " << num(mrays_per_s(r.rays, r.time.min_ms))
              << ", \"embree_mrays_s\": " << num(mrays_per_s(r.rays, r.embree_time.median_ms))
              << ", \"ratio_vs_embree\": " << num(r.ratio_vs_embree) << ", \"nodes_per_ray\": " << num(r.nodes_per_ray)
              << ", \"tris_per_ray\": " << num(r.tris_per_ray) << ", \"build_ms\": " << num(r.build_ms)
              << ", \"bytes\": " << r.bytes << ", \"sah_cost\": " << (r.sah_cost ? num(*r.sah_cost) : "null")
              << ", \"valid\": " << (r.valid ? "true" : "false") << ", \"validation\": " << json_string(r.validation)
              << ", \"finished_on_cpu\": " << r.finished_on_cpu;
            if (r.sorted_time)
                j << ", \"mrays_s_sorted\": " << num(mrays_per_s(r.rays, r.sorted_time->median_ms))
                  << ", \"sort_ms\": " << num(r.sort_ms) << ", \"sorted_valid\": " << (r.sorted_valid ? "true" : "false");
            j << "}";
            first = false;
        }
    j << "\n], \"embree\": [";
    first = true;
    for (const SceneBench& sb : scenes)
        for (const EmbreeRow& e : sb.embree) {
            j << (first ? "" : ",") << "\n  {\"scene\": " << json_string(e.scene) << ", \"rays\": "
              << json_string(ray_kind_name(e.kind)) << ", \"ray_count\": " << e.rays
              << ", \"mrays_s\": " << num(mrays_per_s(e.rays, e.robust1.median_ms))
              << ", \"mrays_s_min\": " << num(mrays_per_s(e.rays, e.robust1.max_ms))
              << ", \"mrays_s_max\": " << num(mrays_per_s(e.rays, e.robust1.min_ms))
              << ", \"mrays_s_default_flags\": " << num(mrays_per_s(e.rays, e.default1.median_ms))
              << ", \"mrays_s_packet8\": " << num(mrays_per_s(e.rays, e.robust8.median_ms))
              << ", \"build_ms\": " << num(e.build_ms) << "}";
            first = false;
        }
    j << "\n], \"scenes\": [";
    first = true;
    for (const SceneBench& sb : scenes) {
        j << (first ? "" : ",") << "\n  {\"scene\": " << json_string(sb.scene) << ", \"triangles\": " << sb.triangles
          << ", \"ray_sets\": [";
        for (size_t i = 0; i < sb.sets.size(); ++i)
            j << (i ? ", " : "") << "{\"rays\": " << json_string(ray_kind_name(sb.sets[i].kind))
              << ", \"ray_count\": " << sb.sets[i].rays.size() << ", \"source\": " << json_string(sb.sets[i].source) << "}";
        j << "]}";
        first = false;
    }
    // The structures measured, each with its plot colour (StructureType::colour).
    j << "\n], \"structures\": [";
    first = true;
    for (const StructureType* t : structures()) {
        bool measured = false;
        for (const SceneBench& sb : scenes)
            for (const BenchRow& r : sb.rows) measured = measured || r.accel == t->name;
        if (!measured) continue;
        j << (first ? "" : ", ") << "{\"name\": " << json_string(t->name) << ", \"colour\": " << json_string(t->colour)
          << ", \"work_unit\": " << json_string(t->work_unit) << "}";
        first = false;
    }
    j << "]}\n";
    return j.str();
}

std::string bench_markdown(const std::string& device, const std::vector<SceneBench>& scenes) {
    std::ostringstream m;
    m << "Device: " << device << ". Mrays/s, median of the repeats (GPU timestamps; Embree: wall clock, all cores). "
      << "'vs Embree': over Embree rtcIntersect1/rtcOccluded1 (robust) timed in turn with the row's repeats.\n\n";
    m << "| scene | rays | count | structure | Mrays/s | min-max | vs Embree | Morton-sorted Mrays/s | nodes/ray | tris/ray | build ms | MiB | SAH | valid |\n";
    m << "|---|---|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---|\n";
    char buf[512];
    for (const SceneBench& sb : scenes) {
        const std::string name = sb.scene.substr(sb.scene.find_last_of('/') + 1);
        for (const EmbreeRow& e : sb.embree) {
            std::snprintf(buf, sizeof buf,
                          "| %s | %s | %zu | embree (robust; default flags %.2f; 8-packets %.2f) | %.2f | %.2f-%.2f | 1 | | | | %.1f | | | |\n",
                          name.c_str(), ray_kind_name(e.kind), e.rays, mrays_per_s(e.rays, e.default1.median_ms),
                          mrays_per_s(e.rays, e.robust8.median_ms), mrays_per_s(e.rays, e.robust1.median_ms),
                          mrays_per_s(e.rays, e.robust1.max_ms), mrays_per_s(e.rays, e.robust1.min_ms), e.build_ms);
            m << buf;
            for (const BenchRow& r : sb.rows) {
                if (r.kind != e.kind) continue;
                char sorted[32] = "-";
                if (r.sorted_time) std::snprintf(sorted, sizeof sorted, "%.2f", mrays_per_s(r.rays, r.sorted_time->median_ms));
                std::snprintf(buf, sizeof buf, "| %s | %s | %zu | %s | %.2f | %.2f-%.2f | %.3f | %s | %.1f | %.1f | %.1f | %.1f | %s | %s |\n",
                              name.c_str(), ray_kind_name(r.kind), r.rays, r.accel.c_str(),
                              mrays_per_s(r.rays, r.time.median_ms), mrays_per_s(r.rays, r.time.max_ms),
                              mrays_per_s(r.rays, r.time.min_ms), r.ratio_vs_embree, sorted, r.nodes_per_ray, r.tris_per_ray,
                              r.build_ms, double(r.bytes) / 1048576.0, r.sah_cost ? num(*r.sah_cost).c_str() : "-",
                              r.valid && r.sorted_valid ? "yes" : "**WRONG**");
                m << buf;
            }
        }
    }
    return m.str();
}

}  // namespace canopy
