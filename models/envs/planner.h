// Shortest paths on an occupancy grid, for the scripted oracles (privileged planning).
#pragma once

#include <functional>
#include <vector>

#include "models/envs/raster.h"

namespace glider::envs {

struct GridPlan {
  float x0 = 0, y0 = 0;  // world position of the grid's corner
  float cell = 0.1f;     // cell size, metres
  int nx = 0, ny = 0;    // cells
};

// A* with 8-neighbour moves from (sx, sy) to (gx, gy) over the cells for which
// `blocked(x, y)` (called with each cell's centre) is false; the start and goal cells count
// as free. On success fills `waypoints` with the line-of-sight shortcuts of the cell path,
// ending exactly at the goal, and returns true.
bool plan_path(const GridPlan& grid, const std::function<bool(float, float)>& blocked, float sx, float sy, float gx,
               float gy, std::vector<Vec3>& waypoints);

}  // namespace glider::envs
