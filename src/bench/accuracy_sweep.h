// canopy bench --accuracy-sweep: what accuracy costs in time. For one scene,
// each of our structures is traced in each accuracy mode, from the fast
// preset through each robust knob alone to the robust preset, on the same
// primary rays and on the shadow and reflection rays that mode's renders
// spawn; the modes are timed in alternation, repeat by repeat, so the
// machine's drift falls on all of them alike. Beside the speed, what the mode
// gets wrong: its misses on verify's watertight cases, its self-hits and its
// light leaks (the same cases `canopy verify` runs). Embree's default mode
// and ROBUST are measured the same way, as the reference price.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "bench/bench.h"

namespace canopy {

struct SweepMode {
    std::string name;  // "fast", "fast+woop", "fast+watertight", "fast+robust-box", "fast+offset", "robust"; Embree: "none", "robust"
    Accuracy accuracy;
};
// Ours: fast, each robust knob alone on top of fast, robust.
std::vector<SweepMode> sweep_modes();

struct SweepSpeed {
    std::string accel, mode;
    RayKind kind = RayKind::Primary;
    size_t rays = 0;
    Timing time;
    double vs_fast = 0.0;  // this mode's median time over the fast mode's (Embree: over its default mode's)
};

struct SweepErrors {
    std::string accel, mode;
    uint64_t watertight_misses = 0, watertight_rays = 0;  // shared-edge, far-sphere, axis-plane, lattice, slab-origins
    uint64_t self_hits = 0, self_rays = 0;                // self-intersection
    uint64_t leaks = 0, leak_rays = 0;                    // light-leak
    std::string failed;                                   // ids of every failed case, space-separated
};

struct AccuracySweep {
    std::string scene;
    size_t triangles = 0;
    std::vector<SweepSpeed> speed;
    std::vector<SweepErrors> errors;
};

struct SweepOptions {
    BenchOptions bench;          // sizes, repeats, structures, ray kinds (random rays are left out)
    size_t verify_rays = 20000;  // rays per randomised verify case
};

AccuracySweep accuracy_sweep(gpu::Context& ctx, const Scene& scene, const SweepOptions& options,
                             const std::function<void(const std::string&)>& log = {});

std::string sweep_json(const std::string& device, const std::vector<AccuracySweep>& sweeps);
std::string sweep_markdown(const std::string& device, const std::vector<AccuracySweep>& sweeps);

}  // namespace canopy
