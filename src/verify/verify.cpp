#include "verify/verify.h"

namespace canopy::verify {

const std::vector<HardCase>& hard_cases() {
    static const std::vector<HardCase> cases = [] {
        std::vector<HardCase> all = geometry_cases();
        for (HardCase& c : secondary_cases()) all.push_back(std::move(c));
        return all;
    }();
    return cases;
}

}  // namespace canopy::verify
