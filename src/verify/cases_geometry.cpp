// (being written)
#include "verify/verify.h"

namespace canopy::verify {

std::vector<HardCase> geometry_cases() { return {}; }

}  // namespace canopy::verify
