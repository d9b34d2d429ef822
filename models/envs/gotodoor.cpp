#include "models/envs/gotodoor.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <stdexcept>
#include <string>

namespace glider::envs {
namespace {

constexpr int kView = 7;  // Minigrid's default agent view size
constexpr int kDirX[4] = {1, 0, -1, 0};
constexpr int kDirY[4] = {0, 1, 0, -1};

// Minigrid's colour palette (minigrid/core/constants.py), in its index order.
constexpr Rgb kPalette[6] = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {112, 39, 195}, {255, 255, 0}, {100, 100, 100}};
constexpr Rgb kWallRgb = {100, 100, 100};
constexpr Rgb kGridLine = {60, 60, 60};
constexpr Rgb kAgentRgb = {255, 0, 0};

// Tile keys of the pre-rendered RGB tiles.
constexpr int kTileEmpty = 0, kTileWall = 1, kTileAgent = 2, kTileDoor0 = 3;  // door: 3 + 2 * colour + state
int tile_key(const GoToDoor::Cell& c) {
  if (c.object == GoToDoor::Wall) return kTileWall;
  if (c.object == GoToDoor::Door) return kTileDoor0 + 2 * c.color + c.state;
  return kTileEmpty;
}

bool in_triangle(float px, float py, const float (&t)[6]) {
  auto edge = [](float ax, float ay, float bx, float by, float x, float y) {
    return (bx - ax) * (y - ay) - (by - ay) * (x - ax);
  };
  const float e0 = edge(t[0], t[1], t[2], t[3], px, py);
  const float e1 = edge(t[2], t[3], t[4], t[5], px, py);
  const float e2 = edge(t[4], t[5], t[0], t[1], px, py);
  return (e0 >= 0 && e1 >= 0 && e2 >= 0) || (e0 <= 0 && e1 <= 0 && e2 <= 0);
}

}  // namespace

GoToDoor::GoToDoor(const EnvOptions& options) {
  options_ = options;
  if (options.grid_size < 5 || options.grid_size > 8)
    throw std::invalid_argument("gotodoor: grid_size " + std::to_string(options.grid_size) + " out of range 5..8");
  size_ = options.grid_size;
  info_.name = "gotodoor";
  info_.action_names = {"left", "right", "forward", "pickup", "drop", "toggle", "done"};
  info_.max_steps = options.max_steps > 0 ? options.max_steps : 128;
  info_.instructions = &gotodoor_instructions();
  if (options.symbolic) {
    if ((options.width && options.width != kView) || (options.height && options.height != kView))
      throw std::invalid_argument("gotodoor: the symbolic observation is 7x7; do not set a different size");
    info_.obs_width = info_.obs_height = kView;
  } else {
    const int w = options.width ? options.width : 56, h = options.height ? options.height : w;
    if (w != h || w % kView != 0 || w < kView || w > 7 * 64)
      throw std::invalid_argument("gotodoor: the RGB view is 7x7 tiles, so width and height must be equal and a "
                                  "multiple of 7 (7..448), e.g. 56x56; got " + std::to_string(w) + "x" + std::to_string(h));
    tile_ = w / kView;
    info_.obs_width = info_.obs_height = w;
    build_tiles();
  }
  info_.obs_channels = 3;
  stride_ = size_ + 2 * kPad;
  grid_.assign(static_cast<size_t>(stride_) * stride_, Cell{Wall, 0, 0});  // the border stays walls
}

void GoToDoor::reset(uint64_t seed) {
  rng_.reseed(seed);
  begin_episode();
  for (int y = 0; y < size_; ++y) std::fill_n(&cell_mut(0, y), size_, Cell{});
  room_w_ = rng_.uniform_int(5, size_ + 1);
  room_h_ = rng_.uniform_int(5, size_ + 1);
  for (int x = 0; x < room_w_; ++x) cell_mut(x, 0).object = cell_mut(x, room_h_ - 1).object = Wall;
  for (int y = 0; y < room_h_; ++y) cell_mut(0, y).object = cell_mut(room_w_ - 1, y).object = Wall;
  doors_[0] = {rng_.uniform_int(2, room_w_ - 2), 0};
  doors_[1] = {rng_.uniform_int(2, room_w_ - 2), room_h_ - 1};
  doors_[2] = {0, rng_.uniform_int(2, room_h_ - 2)};
  doors_[3] = {room_w_ - 1, rng_.uniform_int(2, room_h_ - 2)};
  for (int i = 0; i < 4; ++i) {
    int c;
    do {
      c = rng_.uniform_int(0, 6);
    } while (std::find(door_colors_.begin(), door_colors_.begin() + i, c) != door_colors_.begin() + i);
    door_colors_[i] = c;
    cell_mut(doors_[i][0], doors_[i][1]) = Cell{Door, static_cast<uint8_t>(c), 1};
  }
  // The free cells of the room are exactly its interior.
  ax_ = rng_.uniform_int(1, room_w_ - 1);
  ay_ = rng_.uniform_int(1, room_h_ - 1);
  dir_ = rng_.uniform_int(0, 4);
  target_ = rng_.uniform_int(0, 4);
  instruction_ = &info_.instructions->sample(rng_, options_.split, door_colors_[target_]);
  observe();
}

void GoToDoor::set_agent(int x, int y, int dir) {
  if (x < 0 || y < 0 || x >= size_ || y >= size_ || cell(x, y).object != Empty || dir < 0 || dir > 3)
    throw std::invalid_argument("gotodoor: set_agent needs a free cell and a direction 0..3");
  ax_ = x;
  ay_ = y;
  dir_ = dir;
  observe();
}

bool GoToDoor::next_to_target(int x, int y) const {
  const int tx = doors_[target_][0], ty = doors_[target_][1];
  return (x == tx && std::abs(y - ty) == 1) || (y == ty && std::abs(x - tx) == 1);
}

StepResult GoToDoor::step(int action) {
  check_action(action);
  StepResult r;
  r.truncated = count_step();
  const int fx = ax_ + kDirX[dir_], fy = ay_ + kDirY[dir_];
  switch (action) {
    case Left: dir_ = (dir_ + 3) % 4; break;
    case Right: dir_ = (dir_ + 1) % 4; break;
    case Forward: {
      const Cell& c = cell(fx, fy);  // the agent is always inside the walls, so (fx, fy) is on the grid
      if (c.object == Empty || (c.object == Door && c.state == 0)) {
        ax_ = fx;
        ay_ = fy;
      }
      break;
    }
    case Toggle:
      if (cell(fx, fy).object == Door) cell_mut(fx, fy).state = 0;
      r.terminated = true;
      r.ended_by = "toggle";
      break;
    case Done:
      r.success = next_to_target(ax_, ay_);
      if (r.success) r.reward = success_reward();
      r.terminated = true;
      if (!r.success) r.ended_by = "done away from the door";
      break;
    default: break;  // pickup and drop: nothing to pick up or drop in this task
  }
  finish(r);
  observe();
  return r;
}

GoToDoor::Cell GoToDoor::view_cell(int vx, int vy) const {
  if (vx == kView / 2 && vy == kView - 1) return Cell{};  // the agent's own cell reads as empty
  const int ahead = kView - 1 - vy, side = vx - kView / 2;
  const int x = ax_ + kDirX[dir_] * ahead - kDirY[dir_] * side;
  const int y = ay_ + kDirY[dir_] * ahead + kDirX[dir_] * side;
  return cell(x, y);  // off the grid: the wall border, as Minigrid reads it
}

void GoToDoor::observe() {
  if (!begin_observation()) return;
  if (options_.symbolic) {
    // Walk the view row by row in world coordinates: forward (fx, fy), right (rx, ry).
    const int fx = kDirX[dir_], fy = kDirY[dir_], rx = -fy, ry = fx;
    uint8_t* p = obs_.pixels.data();
    for (int vy = 0; vy < kView; ++vy) {
      const int ahead = kView - 1 - vy;
      const Cell* c = &cell(ax_ + fx * ahead - rx * (kView / 2), ay_ + fy * ahead - ry * (kView / 2));
      const int step = ry * stride_ + rx;
      for (int vx = 0; vx < kView; ++vx, c += step, p += 3) {
        p[0] = c->object;
        p[1] = c->color;
        p[2] = c->state;
      }
    }
    p = obs_.at(kView / 2, kView - 1);  // the agent's own cell reads as empty
    p[0] = Empty;
    p[1] = p[2] = 0;
    return;
  }
  const size_t row_bytes = static_cast<size_t>(tile_) * 3;
  for (int vy = 0; vy < kView; ++vy)
    for (int vx = 0; vx < kView; ++vx) {
      const bool agent = vx == kView / 2 && vy == kView - 1;
      const std::vector<uint8_t>& t = tiles_[agent ? kTileAgent : tile_key(view_cell(vx, vy))];
      for (int y = 0; y < tile_; ++y)
        std::copy_n(&t[y * row_bytes], row_bytes, obs_.at(vx * tile_, vy * tile_ + y));
    }
}

void GoToDoor::draw_tile(Image& img, int px, int py, const Cell& c, int tile, bool agent, int agent_dir) const {
  // The agent's triangle points east in tile coordinates, then turns to its direction.
  float tri[6] = {0.15f, 0.2f, 0.85f, 0.5f, 0.15f, 0.8f};
  for (int k = 0; k < agent_dir; ++k)
    for (int v = 0; v < 3; ++v) {  // a quarter turn clockwise on screen: (x, y) -> (1 - y, x)
      const float x = tri[2 * v], y = tri[2 * v + 1];
      tri[2 * v] = 1.0f - y;
      tri[2 * v + 1] = x;
    }
  for (int y = 0; y < tile; ++y)
    for (int x = 0; x < tile; ++x) {
      const float u = (x + 0.5f) / tile, v = (y + 0.5f) / tile;
      Rgb col{0, 0, 0};
      if (x == 0 || y == 0) col = kGridLine;
      if (c.object == Wall) {
        col = kWallRgb;
      } else if (c.object == Door) {
        const Rgb dc = kPalette[c.color];
        const bool frame = u < 0.08f || u > 0.92f || v < 0.08f || v > 0.92f;
        if (c.state == 1) {  // closed: a coloured slab with a dark panel and a handle
          const bool panel = u > 0.2f && u < 0.8f && v > 0.2f && v < 0.8f;
          const bool handle = (u - 0.72f) * (u - 0.72f) + (v - 0.5f) * (v - 0.5f) < 0.006f;
          col = (frame || !panel || handle) ? dc : Rgb{0, 0, 0};
        } else if (frame) {  // open: only the frame
          col = dc;
        }
      }
      if (agent && in_triangle(u, v, tri)) col = kAgentRgb;
      img.set(px + x, py + y, col);
    }
}

void GoToDoor::build_tiles() {
  const int n = kTileDoor0 + 2 * 6;
  tiles_.assign(n, {});
  Image scratch;
  scratch.resize(tile_, tile_, 3);
  for (int key = 0; key < n; ++key) {
    Cell c;
    if (key == kTileWall) c.object = Wall;
    if (key >= kTileDoor0) c = Cell{Door, static_cast<uint8_t>((key - kTileDoor0) / 2), static_cast<uint8_t>((key - kTileDoor0) % 2)};
    draw_tile(scratch, 0, 0, c, tile_, key == kTileAgent, 3);
    tiles_[key] = scratch.pixels;
  }
}

Image GoToDoor::render_map() const {
  constexpr int kTile = 32;
  Image img;
  img.resize(size_ * kTile, size_ * kTile, 3);
  for (int y = 0; y < size_; ++y)
    for (int x = 0; x < size_; ++x)
      draw_tile(img, x * kTile, y * kTile, cell(x, y), kTile, x == ax_ && y == ay_, dir_);
  // Lighten the cells the agent sees, as Minigrid's human view does.
  for (int vy = 0; vy < kView; ++vy)
    for (int vx = 0; vx < kView; ++vx) {
      const int ahead = kView - 1 - vy, side = vx - kView / 2;
      const int x = ax_ + kDirX[dir_] * ahead - kDirY[dir_] * side;
      const int y = ay_ + kDirY[dir_] * ahead + kDirX[dir_] * side;
      if (x < 0 || y < 0 || x >= size_ || y >= size_) continue;
      for (int py = 0; py < kTile; ++py)
        for (int px = 0; px < kTile; ++px) {
          uint8_t* p = img.at(x * kTile + px, y * kTile + py);
          for (int ch = 0; ch < 3; ++ch) p[ch] = static_cast<uint8_t>(p[ch] + (255 - p[ch]) * 3 / 10);
        }
    }
  // A white marker inside the target door.
  const int tx = doors_[target_][0] * kTile, ty = doors_[target_][1] * kTile;
  for (int k = 10; k < 22; ++k)
    for (int w = 14; w < 18; ++w) {
      img.set(tx + k, ty + w, {255, 255, 255});
      img.set(tx + w, ty + k, {255, 255, 255});
    }
  return img;
}

int GoToDoor::oracle_action() {
  if (next_to_target(ax_, ay_)) return Done;
  // Breadth-first search over (x, y, direction) with left/right/forward: the shortest action
  // sequence to any cell next to the target door; return its first action.
  const int n = size_ * size_ * 4;
  std::vector<int> first(n, -1);
  std::deque<int> queue;
  const int start = (ay_ * size_ + ax_) * 4 + dir_;
  first[start] = -2;
  queue.push_back(start);
  while (!queue.empty()) {
    const int s = queue.front();
    queue.pop_front();
    const int d = s % 4, x = (s / 4) % size_, y = s / 4 / size_;
    if (s != start && next_to_target(x, y)) return first[s];
    for (int a : {Forward, Left, Right}) {
      int nx = x, ny = y, nd = d;
      if (a == Left) nd = (d + 3) % 4;
      if (a == Right) nd = (d + 1) % 4;
      if (a == Forward) {
        const Cell& c = cell(x + kDirX[d], y + kDirY[d]);
        if (c.object != Empty) continue;  // the oracle never opens doors
        nx += kDirX[d];
        ny += kDirY[d];
      }
      const int ns = (ny * size_ + nx) * 4 + nd;
      if (first[ns] != -1) continue;
      first[ns] = s == start ? a : first[s];
      queue.push_back(ns);
    }
  }
  return Done;  // unreachable for the layouts reset() draws: every interior cell is connected
}

}  // namespace glider::envs
