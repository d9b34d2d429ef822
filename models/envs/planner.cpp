#include "models/envs/planner.h"

#include <algorithm>
#include <cmath>
#include <queue>

namespace glider::envs {

bool plan_path(const GridPlan& grid, const std::function<bool(float, float)>& blocked_at, float sx, float sy,
               float gx, float gy, std::vector<Vec3>& waypoints) {
  const int nx = grid.nx, ny = grid.ny, n = nx * ny;
  std::vector<uint8_t> blocked(n, 0);
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x)
      blocked[y * nx + x] = blocked_at(grid.x0 + (x + 0.5f) * grid.cell, grid.y0 + (y + 0.5f) * grid.cell);
  auto cx_of = [&](float v) { return std::clamp(static_cast<int>((v - grid.x0) / grid.cell), 0, nx - 1); };
  auto cy_of = [&](float v) { return std::clamp(static_cast<int>((v - grid.y0) / grid.cell), 0, ny - 1); };
  const int start = cy_of(sy) * nx + cx_of(sx), goal = cy_of(gy) * nx + cx_of(gx);
  blocked[start] = blocked[goal] = 0;

  std::vector<float> g(n, 1e30f);
  std::vector<int> parent(n, -1);
  auto heuristic = [&](int c) {
    const float dx = std::fabs(static_cast<float>(c % nx - goal % nx));
    const float dy = std::fabs(static_cast<float>(c / nx - goal / nx));
    return std::max(dx, dy) + 0.41421356f * std::min(dx, dy);
  };
  using Item = std::pair<float, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  g[start] = 0;
  open.push({heuristic(start), start});
  bool found = false;
  while (!open.empty()) {
    const auto [f, c] = open.top();
    open.pop();
    if (c == goal) {
      found = true;
      break;
    }
    if (f > g[c] + heuristic(c) + 1e-4f) continue;  // a stale entry
    const int x = c % nx, y = c / nx;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int px = x + dx, py = y + dy;
        if ((dx == 0 && dy == 0) || px < 0 || py < 0 || px >= nx || py >= ny) continue;
        const int m = py * nx + px;
        if (blocked[m]) continue;
        const float ng = g[c] + (dx != 0 && dy != 0 ? 1.41421356f : 1.0f);
        if (ng < g[m]) {
          g[m] = ng;
          parent[m] = c;
          open.push({ng + heuristic(m), m});
        }
      }
  }
  waypoints.clear();
  if (!found) return false;
  std::vector<int> cells;
  for (int c = goal; c != -1; c = parent[c]) cells.push_back(c);
  std::reverse(cells.begin(), cells.end());

  auto centre = [&](int c) {
    return Vec3{grid.x0 + (c % nx + 0.5f) * grid.cell, grid.y0 + (c / nx + 0.5f) * grid.cell, 0};
  };
  auto visible = [&](Vec3 a, Vec3 b) {
    const float len = std::hypot(b.x - a.x, b.y - a.y);
    const int steps = std::max(1, static_cast<int>(len / (grid.cell * 0.5f)));
    for (int i = 1; i < steps; ++i) {
      const float u = static_cast<float>(i) / steps;
      if (blocked[cy_of(a.y + u * (b.y - a.y)) * nx + cx_of(a.x + u * (b.x - a.x))]) return false;
    }
    return true;
  };
  Vec3 at{sx, sy, 0};
  size_t i = 0;
  while (i + 1 < cells.size()) {
    size_t best = i + 1;
    for (size_t j = cells.size() - 1; j > i + 1; --j)
      if (visible(at, centre(cells[j]))) {
        best = j;
        break;
      }
    at = centre(cells[best]);
    waypoints.push_back(at);
    i = best;
  }
  if (waypoints.empty()) waypoints.push_back(Vec3{gx, gy, 0});
  waypoints.back() = Vec3{gx, gy, 0};
  return true;
}

}  // namespace glider::envs
