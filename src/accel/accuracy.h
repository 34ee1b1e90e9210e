// The accuracy knobs: which triangle test, which box test, and how secondary
// rays leave a surface. The same choice drives the CPU reference traversal
// (a branch per test) and the GPU kernels (specialisation constants, and for
// the triangle test's `precise` arithmetic a second SPIR-V variant), so every
// mode can be checked on the CPU and timed on the GPU; `canopy verify` shows
// what each mode gets wrong and `canopy bench --accuracy-sweep` what it costs.
//
//   triangle  mt          Moller and Trumbore 1997 ("Fast, Minimum Storage
//                         Ray/Triangle Intersection"), as most GPU tracers
//                         write it: not watertight, the GPU may contract it
//                         into FMAs.
//             watertight  the edge test of Woop, Benthin and Wald 2013
//                         ("Watertight Ray/Triangle Intersection", JCGT
//                         2(1)) with every product `precise` (contraction
//                         breaks it), and t from the triangle's plane
//                         relative to the ray origin, n . (v0 - o) / n . d:
//                         accurate wherever the float input is.
//             woop        the same edge test with the paper's t, from the
//                         sheared, scaled coordinates: where the vertices
//                         lie far from the origin along the ray's major axis
//                         (1e11 away, t 1e5) their cancellation loses most
//                         of t's bits, so a t can be far off, even negative.
//   box       plain       slab test in FMA form, t = fma(b, 1/d, -o/d),
//                         min/max built-ins, infinities as they come.
//             robust      (b - o) * (1/d) unfused, far side padded by
//                         1 + 2 gamma(3) (Ize 2013, "Robust BVH Ray Traversal",
//                         JCGT 2(2); pbrt-v4's bound), axes the ray does not
//                         move along as containment tests, NaN-dropping
//                         ordered compares, and a finite far limit kFarT
//                         instead of infinity.
//   origin    epsilon     the hit point itself, t from epsilon / |dir| (and a
//                         shadow ray ends epsilon before its light): the
//                         classic fixed epsilon, in scene units.
//             offset      Wachter and Binder 2019 (ray_offset.h), t from 0.
//
// --accuracy fast = mt + plain + epsilon; robust (the default) = watertight +
// robust + offset. Embree follows the triangle and box knobs: ROBUST when both
// are robust, its default mode otherwise.
#pragma once

#include <cstdint>
#include <string>

#include "layout.h"

namespace canopy {

enum class TriangleTest : uint32_t {
    MollerTrumbore = gl::kTriangleMollerTrumbore,
    Watertight = gl::kTriangleWatertight,
    Woop = gl::kTriangleWoop,
};
enum class BoxTest : uint32_t { Plain = gl::kBoxPlain, Robust = gl::kBoxRobust };
enum class OriginMethod : uint32_t { Epsilon = gl::kOriginByEpsilon, Offset = gl::kOriginByOffset };

struct Accuracy {
    TriangleTest triangle = TriangleTest::Watertight;
    BoxTest box = BoxTest::Robust;
    OriginMethod origin = OriginMethod::Offset;
    float epsilon = 1e-4f;  // scene units, OriginMethod::Epsilon only

    static Accuracy fast();
    static Accuracy robust() { return {}; }
    // Woop et al.'s edge test, whichever way it takes t.
    bool watertight() const { return triangle != TriangleTest::MollerTrumbore; }
    bool robust_box() const { return box == BoxTest::Robust; }
    // Whether Embree gets RTC_SCENE_FLAG_ROBUST in this mode.
    bool embree_robust() const { return watertight() && robust_box(); }
    // "robust", "fast", or the knobs, e.g. "triangle=mt box=robust origin=offset".
    std::string name() const;
    bool operator==(const Accuracy&) const = default;
};

const char* triangle_test_name(TriangleTest t);  // "mt", "watertight", "woop"
const char* box_test_name(BoxTest b);            // "plain", "robust"
const char* origin_method_name(OriginMethod o);  // "epsilon", "offset"

// `preset` ("fast" or "robust"), then each knob that is not empty overrides
// it ("mt"|"watertight"|"woop", "plain"|"robust", "epsilon"|"offset"); epsilon > 0
// overrides the default epsilon. Throws std::invalid_argument naming the
// bad value.
Accuracy parse_accuracy(const std::string& preset, const std::string& triangle = "", const std::string& box = "",
                        const std::string& origin = "", float epsilon = 0.0f);

}  // namespace canopy
