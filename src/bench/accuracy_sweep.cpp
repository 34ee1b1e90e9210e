#include "bench/accuracy_sweep.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>

#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"
#include "util/json.h"
#include "verify/tracers.h"
#include "verify/verify.h"

namespace canopy {
namespace {

const std::vector<std::string> kWatertightCases{"shared-edge", "far-sphere", "axis-plane", "lattice", "slab-origins"};

SweepErrors count_errors(verify::TracerFactory& f, const std::string& accel, const std::string& mode, size_t rays) {
    verify::Options vo;
    vo.rays = rays;
    std::vector<std::string> ids = kWatertightCases;
    ids.push_back("self-intersection");
    ids.push_back("light-leak");
    SweepErrors e;
    e.accel = accel;
    e.mode = mode;
    for (const verify::SuiteRow& r : verify::run_suite({&f}, {}, ids, vo)) {
        const std::string& id = r.hard_case->id;
        if (id == "self-intersection") {
            e.self_hits += r.report.failures;
            e.self_rays += r.report.checked;
        } else if (id == "light-leak") {
            e.leaks += r.report.failures;
            e.leak_rays += r.report.checked;
        } else {
            e.watertight_misses += r.report.failures;
            e.watertight_rays += r.report.checked;
        }
        if (!r.report.passed) e.failed += (e.failed.empty() ? "" : " ") + id;
    }
    return e;
}

std::string describe(const SweepErrors& e) {
    char line[256];
    std::snprintf(line, sizeof line, "watertight misses %llu of %llu, self-hits %llu of %llu, leaks %llu of %llu%s%s",
                  (unsigned long long)e.watertight_misses, (unsigned long long)e.watertight_rays,
                  (unsigned long long)e.self_hits, (unsigned long long)e.self_rays, (unsigned long long)e.leaks,
                  (unsigned long long)e.leak_rays, e.failed.empty() ? "" : "; fails: ", e.failed.c_str());
    return line;
}

}  // namespace

std::vector<SweepMode> sweep_modes() {
    const Accuracy fast = Accuracy::fast();
    Accuracy watertight = fast, woop = fast, box = fast, offset = fast;
    watertight.triangle = TriangleTest::Watertight;
    woop.triangle = TriangleTest::Woop;  // the same edge test, t as published: what the plane's t costs
    box.box = BoxTest::Robust;
    offset.origin = OriginMethod::Offset;
    return {{"fast", fast},       {"fast+woop", woop},     {"fast+watertight", watertight},
            {"fast+robust-box", box}, {"fast+offset", offset}, {"robust", Accuracy::robust()}};
}

AccuracySweep accuracy_sweep(gpu::Context& ctx, const Scene& scene, const SweepOptions& options,
                             const std::function<void(const std::string&)>& log) {
    auto say = [&](const std::string& s) {
        if (log) log(s);
    };
    AccuracySweep out;
    out.scene = scene.name;
    out.triangles = scene.soup.size();
    const std::vector<SweepMode> modes = sweep_modes();
    const int repeats = std::max(options.bench.repeats, 1);
    std::vector<RayKind> kinds;
    for (RayKind k : options.bench.kinds)
        if (k != RayKind::Random) kinds.push_back(k);

    // The ray sets each origin method spawns (primary rays are the same for all).
    std::map<OriginMethod, std::vector<RaySet>> sets;
    for (const SweepMode& m : modes) {
        if (sets.count(m.accuracy.origin)) continue;
        BenchOptions b = options.bench;
        b.kinds = kinds;
        b.accuracy = m.accuracy;
        sets[m.accuracy.origin] = make_ray_sets(ctx, scene, b);
    }
    auto set_for = [&](const Accuracy& a, size_t k) -> const RaySet& { return sets.at(a.origin)[k]; };

    for (const StructureType* type : options.bench.accels) {
        const Structure structure = build_structure(scene.soup, *type, options.bench.build);
        std::vector<std::unique_ptr<GpuTracer>> tracers;
        for (const SweepMode& m : modes) tracers.push_back(std::make_unique<GpuTracer>(ctx, structure, m.accuracy));
        for (size_t k = 0; k < kinds.size(); ++k) {
            std::vector<std::vector<double>> ms(modes.size());
            std::vector<Hit> hits;
            for (size_t i = 0; i < modes.size(); ++i)  // a warm-up trace each (pipeline creation)
                tracers[i]->time_trace(set_for(modes[i].accuracy, k).rays, set_for(modes[i].accuracy, k).query, 1, hits,
                                       nullptr, set_for(modes[i].accuracy, k).image_width);
            for (int r = 0; r < repeats; ++r)
                for (size_t i = 0; i < modes.size(); ++i) {
                    const RaySet& set = set_for(modes[i].accuracy, k);
                    ms[i].push_back(tracers[i]->time_trace(set.rays, set.query, 1, hits, nullptr, set.image_width)[0]);
                }
            const Timing fast = summarize(ms[0]);
            for (size_t i = 0; i < modes.size(); ++i) {
                SweepSpeed s;
                s.accel = type->name;
                s.mode = modes[i].name;
                s.kind = kinds[k];
                s.rays = set_for(modes[i].accuracy, k).rays.size();
                s.time = summarize(ms[i]);
                s.vs_fast = fast.median_ms > 0 ? s.time.median_ms / fast.median_ms : 0.0;
                char line[256];
                std::snprintf(line, sizeof line, "%s %s %s: %.3f Mrays/s (%.2f x the fast mode's time)", s.accel.c_str(),
                              ray_kind_name(s.kind), s.mode.c_str(), mrays_per_s(s.rays, s.time.median_ms), s.vs_fast);
                say(line);
                out.speed.push_back(s);
            }
        }
        for (const SweepMode& m : modes) {
            auto f = verify::gpu_tracers(ctx, *type, m.accuracy, options.bench.build);
            out.errors.push_back(count_errors(*f, type->name, m.name, options.verify_rays));
            say(type->name + " " + m.name + ": " + describe(out.errors.back()));
        }
    }

    // Embree: its default mode and ROBUST, on the robust mode's rays.
    {
        EmbreeTracer none(scene.soup, RTC_BUILD_QUALITY_MEDIUM, false);
        EmbreeTracer robust(scene.soup, RTC_BUILD_QUALITY_MEDIUM, true);
        for (size_t k = 0; k < kinds.size(); ++k) {
            const RaySet& set = set_for(Accuracy::robust(), k);
            std::vector<double> n, r;
            for (int i = 0; i < repeats; ++i) {
                none.trace(set.rays, set.query);
                n.push_back(none.trace_ms());
                robust.trace(set.rays, set.query);
                r.push_back(robust.trace_ms());
            }
            const Timing tn = summarize(n), tr = summarize(r);
            for (int which = 0; which < 2; ++which) {
                SweepSpeed s;
                s.accel = "embree";
                s.mode = which ? "robust" : "none";
                s.kind = kinds[k];
                s.rays = set.rays.size();
                s.time = which ? tr : tn;
                s.vs_fast = tn.median_ms > 0 ? s.time.median_ms / tn.median_ms : 0.0;
                char line[256];
                std::snprintf(line, sizeof line, "embree %s %s: %.3f Mrays/s (%.2f x its default mode's time)",
                              ray_kind_name(s.kind), s.mode.c_str(), mrays_per_s(s.rays, s.time.median_ms), s.vs_fast);
                say(line);
                out.speed.push_back(s);
            }
        }
        for (bool rob : {false, true}) {
            auto f = verify::embree_tracers(rob ? Accuracy::robust() : Accuracy::fast(), rob);
            out.errors.push_back(count_errors(*f, "embree", rob ? "robust" : "none", options.verify_rays));
            say(std::string("embree ") + (rob ? "robust" : "none") + ": " + describe(out.errors.back()));
        }
    }
    return out;
}

std::string sweep_json(const std::string& device, const std::vector<AccuracySweep>& sweeps) {
    std::ostringstream j;
    j.precision(6);
    j << "{\"device\": " << json_string(device) << ", \"modes\": [";
    const std::vector<SweepMode> modes = sweep_modes();
    for (size_t i = 0; i < modes.size(); ++i) {
        const Accuracy& a = modes[i].accuracy;
        j << (i ? ", " : "") << "{\"name\": " << json_string(modes[i].name) << ", \"triangle\": "
          << json_string(triangle_test_name(a.triangle)) << ", \"box\": " << json_string(box_test_name(a.box))
          << ", \"origin\": " << json_string(origin_method_name(a.origin)) << "}";
    }
    j << "], \"scenes\": [";
    for (size_t s = 0; s < sweeps.size(); ++s) {
        const AccuracySweep& w = sweeps[s];
        j << (s ? ", " : "") << "{\"scene\": " << json_string(w.scene) << ", \"triangles\": " << w.triangles
          << ", \"speed\": [";
        for (size_t i = 0; i < w.speed.size(); ++i) {
            const SweepSpeed& r = w.speed[i];
            j << (i ? ", " : "") << "{\"accel\": " << json_string(r.accel) << ", \"mode\": " << json_string(r.mode)
              << ", \"rays\": " << json_string(ray_kind_name(r.kind)) << ", \"count\": " << r.rays
              << ", \"mrays_s\": " << mrays_per_s(r.rays, r.time.median_ms)
              << ", \"mrays_s_min\": " << mrays_per_s(r.rays, r.time.max_ms)
              << ", \"mrays_s_max\": " << mrays_per_s(r.rays, r.time.min_ms) << ", \"time_vs_fast\": " << r.vs_fast << "}";
        }
        j << "], \"errors\": [";
        for (size_t i = 0; i < w.errors.size(); ++i) {
            const SweepErrors& e = w.errors[i];
            j << (i ? ", " : "") << "{\"accel\": " << json_string(e.accel) << ", \"mode\": " << json_string(e.mode)
              << ", \"watertight_misses\": " << e.watertight_misses << ", \"watertight_rays\": " << e.watertight_rays
              << ", \"self_hits\": " << e.self_hits << ", \"self_rays\": " << e.self_rays << ", \"leaks\": " << e.leaks
              << ", \"leak_rays\": " << e.leak_rays << ", \"failed_cases\": " << json_string(e.failed) << "}";
        }
        j << "]}";
    }
    j << "]}\n";
    return j.str();
}

std::string sweep_markdown(const std::string& device, const std::vector<AccuracySweep>& sweeps) {
    std::ostringstream m;
    m << "Accuracy sweep on " << device << ": Mrays/s (median; in brackets the time relative to the fast mode, "
         "Embree: to its default mode), and what each mode gets wrong in `canopy verify`'s cases.\n";
    char cell[128];
    for (const AccuracySweep& w : sweeps) {
        m << "\n**" << w.scene << "** (" << w.triangles << " triangles)\n\n";
        std::vector<RayKind> kinds;
        for (const SweepSpeed& s : w.speed)
            if (std::find(kinds.begin(), kinds.end(), s.kind) == kinds.end()) kinds.push_back(s.kind);
        m << "| structure | mode |";
        for (RayKind k : kinds) m << " " << ray_kind_name(k) << " |";
        m << " watertight misses | self-hits | leaks | failed cases |\n|---|---|";
        for (size_t i = 0; i < kinds.size(); ++i) m << "---|";
        m << "---|---|---|---|\n";
        for (const SweepErrors& e : w.errors) {
            m << "| " << e.accel << " | " << e.mode << " |";
            for (RayKind k : kinds) {
                std::string text = "-";
                for (const SweepSpeed& s : w.speed)
                    if (s.accel == e.accel && s.mode == e.mode && s.kind == k) {
                        std::snprintf(cell, sizeof cell, "%.3f (%.2f)", mrays_per_s(s.rays, s.time.median_ms), s.vs_fast);
                        text = cell;
                    }
                m << " " << text << " |";
            }
            m << " " << e.watertight_misses << " / " << e.watertight_rays << " | " << e.self_hits << " / " << e.self_rays
              << " | " << e.leaks << " / " << e.leak_rays << " | " << (e.failed.empty() ? "none" : e.failed) << " |\n";
        }
    }
    return m.str();
}

}  // namespace canopy
