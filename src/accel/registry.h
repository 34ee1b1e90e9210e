// The registry of structures, canopy's front door in the manner of pbrt-v4's
// CreateAccelerator(name, primitives, parameters): each structure describes
// itself once, in its own folder (src/accel/<name>/, its registration), and
// everything that lists structures (the --accel choices, stats, bench,
// verify, the viewer, the tests) iterates structures() instead of naming
// them. The list itself is structures.def, one line per structure.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "accel/accuracy.h"
#include "accel/ray.h"
#include "accel/stats.h"
#include "scene/triangle_soup.h"

namespace canopy {

struct Structure;

// One build parameter of a structure: a command-line option of every command
// that builds structures. Structures may share a knob (the same name, the
// same meaning, default and range: the BVHs' --leaf-size).
struct Knob {
    std::string name;        // the option as written, "--leaf-size"
    std::string help;
    double value = 0.0;      // the default
    double min = 0.0, max = 0.0;  // accepted values, inclusive
    bool integer = false;
    // A choice among names ("--kd-split sah|median"): the value is the
    // chosen name's index (integer, from 0 to the last index).
    std::vector<std::string> choices;
};

// A choice knob over `names`, default the first: help, then " (a, b or c)".
Knob choice_knob(std::string name, std::string help, std::vector<std::string> names);

// Every registered knob's value, the defaults unless set: what a structure's
// build reads its configuration from, by name.
class Params {
public:
    Params();
    // Throws std::invalid_argument for a knob no structure has, or (with
    // `check_range`) a value outside the range the command line accepts,
    // which may be narrower than what the builder takes.
    void set(const std::string& knob, double value, bool check_range = true);
    // Throws std::logic_error for a knob no structure has (a structure reading a knob it does not declare).
    double number(const std::string& knob) const;
    int integer(const std::string& knob) const { return static_cast<int>(number(knob)); }

private:
    std::map<std::string, double> values_;
};

// What the rest of canopy may assume of a structure without knowing it.
struct StructureTraits {
    // Its trace kernels can hold a stack entry in one uint (kSpecPackedStack,
    // shaders/layout.h), which the build enables where its references fit.
    bool packed_stack = false;
    // Its walk has code for rays that do not move along an axis, which the
    // host leaves out of the kernels where no such ray is traced
    // (kSpecStillRays). Without it, every kernel is the one variant.
    bool still_ray_code = false;
    // Its kernel family has speculative any-hit walks (the *_speculative
    // SPIR-V, which need subgroup votes in compute shaders).
    bool speculative_any_hit = false;
    // `render --reflection-order auto` sorts its reflection waves on the
    // device (where that measured faster: docs/tuning.md).
    bool sorted_reflections = false;
    // The viewer's boxes come in levels (overlay_levels > 1), with a slider.
    bool depth_slider = false;
};

struct StructureType {
    std::string name;       // the --accel spelling
    std::string summary;    // one line, with its paper
    std::string work_unit;  // what its counting kernels count as x, per ray: "nodes", "cells"
    std::string family;     // its kernel family, shaders/<family>/: the trace_<family>* SPIR-V
    std::string colour;     // its colour in plots (canopy bench --plot), "#rrggbb"
    std::vector<Knob> knobs;
    StructureTraits traits;

    // Builds and flattens the structure from a soup without zero-area
    // triangles (build_structure leaves them out first). The result's `type`
    // and `stats` are filled in by build_structure.
    std::function<Structure(const TriangleSoup&, const Params&)> build;
    // A lower bound on the bytes of its own structure buffer (nodes, or cells
    // and references) for this soup, found before the build and in a small
    // fraction of its time: a scene too large for the device is refused
    // before it is built (GpuTracer, the renderer).
    std::function<uint64_t(const TriangleSoup&, const Params&)> gpu_bytes;
    // Its figures (`canopy stats`), read from the built structure; build_ms is
    // filled in by build_structure.
    std::function<StructureStats(const Structure&, const Params&)> stats;
    // The CPU reference traversal: the kernel's algorithm in C++, bit for bit.
    std::function<Hit(const Structure&, const Ray&, Query, TraversalCounts*, const Accuracy&)> trace_cpu;
    // The viewer's overlay: how many levels of boxes it has (1: one set), and
    // the boxes of one level, at most `limit` (how many more were left out in
    // `left_out`).
    std::function<int(const Structure&)> overlay_levels;
    std::function<std::vector<Aabb>(const Structure&, int level, size_t limit, size_t* left_out)> overlay_boxes;
    // Optional: brings a built structure up to date with moved vertices (the
    // same triangles, in the same order) in place of a rebuild, returning
    // false where it cannot. Empty: the structure is rebuilt.
    std::function<bool(Structure&, const TriangleSoup&)> update;
};

// The registered structures, in structures.def's order (the first is the
// default structure).
const std::vector<const StructureType*>& structures();
const StructureType& default_structure();
// Case-insensitive; nullptr when no structure has that name.
const StructureType* find_structure(const std::string& name);
// As find_structure; throws std::invalid_argument naming the choices.
const StructureType& structure_type(const std::string& name);
std::vector<std::string> structure_names();
// "sah, lbvh or grid".
std::string structure_list(const std::string& last_word = "or");
// Every registered knob once, in registration order (a knob that
// structures share is declared alike by each: structures() checks it).
const std::vector<Knob>& registered_knobs();
// A knob's value as the messages and `canopy structures` write it.
std::string knob_value_text(double v);
// A value of `knob` as the command line spells it: the name for a choice.
std::string knob_value_text(const Knob& knob, double v);

}  // namespace canopy
