// boxroom: a Mini-World-like first-person 3D room with a red and a blue box.
//
// A 6 m x 6 m room (walls 2.74 m, Mini-World's default height) holds two 0.8 m cubes, red
// and blue, at random positions and orientations; the agent (radius 0.4 m, camera at 1.5 m,
// 60 degree vertical field of view: Mini-World's agent) starts at a random pose. Actions
// (Mini-World's first three): 0 turn left 15 degrees, 1 turn right 15 degrees, 2 move
// forward 0.15 m; a move that would make the agent's circle overlap a wall or a box does not
// happen (Mini-World's rule). After every step Mini-World's `near` rule is applied to both
// boxes: an entity is near the agent when the distance between centres is below the sum of
// radii plus 1.1 x Mini-World's largest forward step (0.17 m); a box's radius is half its
// footprint diagonal. Near the instructed box: success. Near the other box: the episode ends
// with reward 0 (the agent went to the wrong box). Episodes are truncated at 150 steps.
// The observation is RGB, 80x60 by default; any size from 8x8 to 1024x1024 works.
#pragma once

#include <array>
#include <vector>

#include "models/envs/env.h"
#include "models/envs/raster.h"
#include "models/envs/rng.h"

namespace glider::envs {

class BoxRoom final : public Env {
 public:
  enum Action { TurnLeft = 0, TurnRight, Forward };

  static constexpr float kRoom = 6.0f;
  static constexpr float kAgentRadius = 0.4f;
  static constexpr float kBoxSize = 0.8f;
  static constexpr float kForwardStep = 0.15f;
  static constexpr float kTurnStep = 0.2617994f;  // 15 degrees
  static constexpr float kNearMargin = 1.1f * 0.17f;

  explicit BoxRoom(const EnvOptions& options);

  void reset(uint64_t seed) override;
  StepResult step(int action) override;
  int oracle_action() override;
  Image render_map() const override;

  // Privileged state, for tests and the oracle.
  float agent_x() const { return ax_; }
  float agent_y() const { return ay_; }
  float agent_yaw() const { return yaw_; }
  const Solid& box(int i) const { return scene_.solids[i]; }  // 0 red, 1 blue
  int target_box() const { return target_; }
  static float box_radius() { return kBoxSize * 0.70710678f; }
  // Mini-World's near rule between the agent and box i.
  bool near_box(int i) const;
  // Test hook: places the agent; returns false (and leaves it) when the pose collides.
  bool set_agent(float x, float y, float yaw);

 private:
  bool collides(float x, float y) const;
  void observe();

  Scene scene_;
  Renderer renderer_;
  float ax_ = 0, ay_ = 0, yaw_ = 0;
  int target_ = 0;
  std::vector<Vec3> trail_;
  std::vector<Vec3> plan_;  // the oracle's waypoints
  size_t plan_next_ = 0;
  Rng rng_;
};

}  // namespace glider::envs
