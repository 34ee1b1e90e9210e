#include "trace/backend.h"

#include <strings.h>

#include <stdexcept>

namespace canopy {

Backend parse_backend(const std::string& name) {
    if (const StructureType* t = find_structure(name)) return Backend{t};
    if (strcasecmp(name.c_str(), kEmbreeName) == 0) return Backend::embree();
    std::string choices;
    for (const StructureType* t : structures()) choices += t->name + ", ";
    throw std::invalid_argument("unknown structure '" + name + "' (" + choices + "or " + kEmbreeName + ")");
}

std::vector<Backend> backends() {
    std::vector<Backend> list;
    for (const StructureType* t : structures()) list.push_back(Backend{t});
    list.push_back(Backend::embree());
    return list;
}

}  // namespace canopy
