// `canopy verify`: a built-in suite of numerically hard cases, on the model of
// Embree's verify tool (tutorials/verify) and the catalogue in
// ../shared/research/robustness.md (H1-H21). Each case builds its own scene
// and rays, traces them with the tracer under test (one of our structures on
// the CPU reference or the GPU, or Embree), and judges the hits against a
// criterion it states: against the double-precision oracle (verify/oracle.h),
// against what the geometry guarantees (a ray from inside a closed mesh must
// hit it), or against the tracer itself (the same rays with -0.0 components).
#pragma once

#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "accel/accuracy.h"
#include "accel/structure.h"
#include "scene/triangle_soup.h"
#include "trace/tracer.h"

namespace canopy::verify {

// Makes the tracer under test for a case's triangles: always the same
// structure, backend and accuracy mode, whatever the case.
class TracerFactory {
public:
    virtual ~TracerFactory() = default;
    // E.g. "sah (gpu)", "grid (cpu)", "embree (robust)".
    virtual std::string name() const = 0;
    // The mode under test: its box and triangle tests run inside the tracer;
    // its origin method is applied by the cases that spawn secondary rays
    // (spawn_origin / spawn_tmin of render/ray_offset.h, the shade kernel's twin).
    virtual const Accuracy& accuracy() const = 0;
    virtual std::unique_ptr<Tracer> make(const TriangleSoup& soup) = 0;
};

struct Options {
    // Rays per randomised case (cases with fixed rays ignore it); the default
    // keeps the whole suite on one structure to seconds on lavapipe.
    size_t rays = 100000;
    uint64_t seed = 1;
};

struct CaseReport {
    bool passed = false;
    // What was measured, one line: "0 of 100000 rays missed (random 0, vertex 0, edge 0)".
    std::string measured;
    uint64_t failures = 0;  // rays (or checks) that broke the criterion
    uint64_t checked = 0;   // rays (or checks) judged
};

struct HardCase {
    std::string id;         // short, for --case and the tests: "shared-edge", "far-sphere", ...
    std::string title;      // one line: what the scene and rays are
    std::string criterion;  // one line: what passing means
    std::function<CaseReport(TracerFactory&, const Options&)> run;
};

// Every case, in the order the report prints them.
const std::vector<HardCase>& hard_cases();

// One case's result for one tracer.
struct SuiteRow {
    std::string tracer;    // TracerFactory::name()
    const HardCase* hard_case = nullptr;
    CaseReport report;
    double seconds = 0.0;  // wall clock of the case's run, scene building included
    bool reference = false;  // a reference row (Embree's default mode): shown, not judged
};

// Runs the cases named in `ids` (all when empty; throws std::invalid_argument
// naming an unknown id) for each tracer, case by case, calling `on_row` as
// each finishes. Tracers in `references` run too but are only shown.
std::vector<SuiteRow> run_suite(const std::vector<TracerFactory*>& tracers, const std::vector<TracerFactory*>& references,
                                const std::vector<std::string>& ids, const Options& options,
                                const std::function<void(const SuiteRow&)>& on_row = {});

// The cases of each group (verify/cases_*.cpp); hard_cases() concatenates them.
std::vector<HardCase> geometry_cases();   // watertightness, slabs, signs, invalid rays
std::vector<HardCase> secondary_cases();  // self-intersection, leaks, degenerate, extents, grid

// The grid-boundary case's scene (H20), drawn from `rng`: the box [0, 24]^3
// (a triangle on each face) and triangles on the integer planes, those of
// the default uniform grid's unit cells over it, and crossing them.
constexpr int kGridBoundaryCells = 24;
TriangleSoup grid_boundary_scene(std::mt19937_64& rng);

}  // namespace canopy::verify
