#include "gpu/embedded_shaders.h"

#include <stdexcept>

namespace canopy::shaders {

std::span<const uint32_t> find(const std::string& name) {
    for (const Embedded& e : embedded())
        if (name == e.name) return e.spirv();
    throw std::logic_error("no kernel " + name + " was built (CMakeLists.txt makes the trace kernels' variants)");
}

std::vector<std::string> family_kernels(const std::string& family) {
    const std::string prefix = "trace_" + family;
    std::vector<std::string> names;
    for (const Embedded& e : embedded()) {
        const std::string n = e.name;
        // trace_<family> itself, or a variant of it (the next character is '_')
        if (n.rfind(prefix, 0) == 0 && (n.size() == prefix.size() || n[prefix.size()] == '_')) names.push_back(n);
    }
    return names;
}

}  // namespace canopy::shaders
