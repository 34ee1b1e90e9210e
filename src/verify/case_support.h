// What the verify cases share: printf into a std::string, for their
// one-line reports.
#pragma once

#include <string>

namespace canopy::verify {

std::string strprintf(const char* format, ...) __attribute__((format(printf, 1, 2)));

}  // namespace canopy::verify
