// The grid's figures for `canopy stats`, read from its GPU layout.
#pragma once

#include <string>

#include "accel/grid/grid_builder.h"
#include "accel/stats.h"

namespace canopy {

StructureStats grid_stats(const std::string& name, const FlatGrid& flat, double build_ms);

}  // namespace canopy
