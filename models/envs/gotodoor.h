// gotodoor: the rules of Farama Minigrid's GoToDoorEnv (minigrid/envs/gotodoor.py), in C++.
//
// A grid of `grid_size` (5..8) cells holds a walled room of random width and height in
// [5, grid_size]; each of its four walls has one closed door at a random position (never in a
// corner or next to one), the four doors have distinct colours from Minigrid's six, and the
// agent starts on a random free cell facing a random direction. The instruction names one
// door. Actions (Minigrid's numbering): 0 left, 1 right, 2 forward, 3 pickup, 4 drop,
// 5 toggle, 6 done. `done` ends the episode, with the success reward only when the agent
// stands on a cell 4-adjacent to the target door; `toggle` ends it with 0 (and opens a door
// it faces, as Minigrid does); a closed door or a wall blocks `forward`; pickup and drop do
// nothing. Episodes are truncated at 128 steps (the paper's Mini-Grid setting).
//
// Observations (agent-centred, 7x7 cells, the agent at column 3 of the bottom row, facing up):
//   symbolic: 7 x 7 x 3 uint8, per cell (object, colour, state) with Minigrid's indices
//             (object: 1 empty, 2 wall, 4 door; colour: red 0 .. grey 5; state: 0 open,
//             1 closed), stored row-major (row 0 is the farthest row). Cells outside the grid
//             read as walls; cells inside the grid but outside the room as empty, as in Minigrid.
//   rgb:      (7 * tile) x (7 * tile) x 3, one tile per cell, default tile 8 (56 x 56).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "models/envs/env.h"
#include "models/envs/rng.h"

namespace glider::envs {

class GoToDoor final : public Env {
 public:
  enum Action { Left = 0, Right, Forward, Pickup, Drop, Toggle, Done };
  // Minigrid's object indices.
  enum Object : uint8_t { Empty = 1, Wall = 2, Door = 4 };

  struct Cell {
    uint8_t object = Empty, color = 0, state = 0;  // state: 0 open, 1 closed
  };

  explicit GoToDoor(const EnvOptions& options);

  void reset(uint64_t seed) override;
  StepResult step(int action) override;
  int oracle_action() override;
  Image render_map() const override;

  // Privileged state, for tests and the oracle.
  int grid_size() const { return size_; }
  int room_width() const { return room_w_; }
  int room_height() const { return room_h_; }
  int agent_x() const { return ax_; }
  int agent_y() const { return ay_; }
  int agent_dir() const { return dir_; }  // 0 east, 1 south, 2 west, 3 north (Minigrid's)
  std::array<int, 2> door(int i) const { return doors_[i]; }  // doors: top, bottom, left, right
  int door_color(int i) const { return door_colors_[i]; }
  int target_door() const { return target_; }
  const Cell& cell(int x, int y) const { return grid_[(y + kPad) * stride_ + x + kPad]; }
  // Test hook: places the agent (on a free cell) and direction.
  void set_agent(int x, int y, int dir);
  // True when (x, y) is 4-adjacent to the target door: Minigrid's success condition for done.
  bool next_to_target(int x, int y) const;

 private:
  // The grid is stored with a border of kPad wall cells, so the 7x7 view never leaves it.
  static constexpr int kPad = 6;
  Cell& cell_mut(int x, int y) { return grid_[(y + kPad) * stride_ + x + kPad]; }
  Cell view_cell(int vx, int vy) const;  // egocentric view cell -> world cell contents
  void observe();
  void build_tiles();
  void draw_tile(Image& img, int px, int py, const Cell& c, int tile, bool agent, int agent_dir) const;

  int size_ = 8, stride_ = 8 + 2 * kPad, room_w_ = 0, room_h_ = 0;
  int ax_ = 0, ay_ = 0, dir_ = 0, target_ = 0;
  std::vector<Cell> grid_;
  std::array<std::array<int, 2>, 4> doors_{};
  std::array<int, 4> door_colors_{};
  int tile_ = 8;
  // Pre-rendered tiles of the RGB view: index = object/colour/state key, see tile_key().
  std::vector<std::vector<uint8_t>> tiles_;
  Rng rng_;
};

}  // namespace glider::envs
