// What answers a command's rays: one of the registered structures, traced by
// our kernels, or Embree, the reference backend. Embree is not a structure:
// it builds its own BVH and has none of a structure's kernels, knobs or
// overlay; `--accel embree` is only its spelling on the command line.
#pragma once

#include <string>

#include "accel/registry.h"

namespace canopy {

inline constexpr const char* kEmbreeName = "embree";

struct Backend {
    const StructureType* structure = &default_structure();  // nullptr: Embree

    static Backend embree() { return Backend{nullptr}; }
    bool is_embree() const { return structure == nullptr; }
    std::string name() const { return structure ? structure->name : kEmbreeName; }
    bool operator==(const Backend&) const = default;
};

// A registered structure's name or "embree", in any case; throws
// std::invalid_argument naming the choices.
Backend parse_backend(const std::string& name);

// Every backend in the order the lists show them: the structures, then Embree.
std::vector<Backend> backends();

}  // namespace canopy
