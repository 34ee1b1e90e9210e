// (being written)
#include "verify/verify.h"

namespace canopy::verify {

std::vector<HardCase> secondary_cases() { return {}; }

}  // namespace canopy::verify
