#include "trace/backend.h"

#include <algorithm>
#include <cctype>
#include <stdexcept>

namespace canopy {

Backend parse_backend(const std::string& name) {
    if (const StructureType* t = find_structure(name)) return Backend{t};
    std::string n = name;
    std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
    if (n == kEmbreeName) return Backend::embree();
    throw std::invalid_argument("unknown structure '" + name + "' (" + structure_list(",") + " or " + kEmbreeName + ")");
}

std::vector<Backend> backends() {
    std::vector<Backend> list;
    for (const StructureType* t : structures()) list.push_back(Backend{t});
    list.push_back(Backend::embree());
    return list;
}

}  // namespace canopy
