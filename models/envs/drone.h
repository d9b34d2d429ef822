// drone and drone-obstacles: an Air-Learning-like arena for a nano-drone.
//
// A 10 m x 10 m arena with 3 m walls and an open sky holds three spheres (radius 0.3 m) of
// distinct colours drawn from red, green, blue and yellow, at random places and heights
// (0.6..2.2 m); the instruction names one. The drone (a 0.15 m radius body) starts at a random
// pose. `drone-obstacles` adds four pillars (cylinders, floor to the 3 m geofence) and two
// boxes (0.6..1.2 m wide, 1..3 m tall, turned at random), placed so that a path to the target
// always exists (checked with the oracle's planner when the episode is drawn).
//
// Actions set a velocity command, held in the body frame: 0 hover; 1, 2, 3 forward at 0.5,
// 1.0, 2.0 m/s; 4, 5 yaw left/right at 60 deg/s; 6, 7 climb/descend at 0.5 m/s. Dynamics are
// first order: each velocity approaches its command with a 0.25 s time constant; a step is
// 0.2 s, integrated in 4 sub-steps with collision checks in each. The episode ends with 0 when
// the drone touches a wall, the floor, the 3 m ceiling of the geofence or an obstacle, or comes
// within 0.7 m of a sphere other than the target; it succeeds when the drone's centre comes
// within 0.7 m of the target's centre (0.3 sphere + 0.15 body + 0.25 m); it is truncated at
// 200 steps.
// `drone-relations` is the drone arena whose instructions name the target by height as well
// as by colour: a third of the episodes ask for "the highest sphere" or "the lowest sphere"
// (in every template of every split), with the heights redrawn until that sphere is at
// least 0.5 m above (below) the others, so that a policy must read a word other than the
// colour (issue 28, item 5). Its vocabulary is the drone's plus those two words.
// The camera looks straight ahead from the drone's centre, 60 degree vertical field of view,
// 324x244 by default (the AI-deck camera); any size from 8x8 to 1024x1024 works.
// Domain randomisation varies floor, wall and sky colours, the floor's checker size, the
// light and the sphere colours (within their hue), and the camera: its mount pitch per
// episode (+-3 degrees), its pose per frame (yaw and pitch jitter of 1.5 degrees and
// position jitter of 2 cm, standard deviations: a nano-drone's attitude wobbles), the
// exposure per frame (gain 0.9..1.1) and sensor noise per pixel (Gaussian, standard
// deviation per episode in 0..8 levels). The camera's noise is drawn from the episode's
// seed and the step, not from the episode's stream: the dynamics and the oracle see the
// same episode with and without rendering, and a replayed episode renders the same frames.
#pragma once

#include <vector>

#include "models/envs/env.h"
#include "models/envs/raster.h"
#include "models/envs/rng.h"

namespace glider::envs {

class Drone final : public Env {
 public:
  enum Action { Hover = 0, Slow, Cruise, Fast, YawLeft, YawRight, Up, Down };

  static constexpr float kArena = 10.0f;
  static constexpr float kCeiling = 3.0f;
  static constexpr float kBodyRadius = 0.15f;
  static constexpr float kSphereRadius = 0.3f;
  static constexpr float kSuccessDistance = kSphereRadius + kBodyRadius + 0.25f;
  static constexpr float kDt = 0.2f;
  static constexpr float kTau = 0.25f;
  static constexpr int kSubsteps = 4;

  Drone(const EnvOptions& options, bool obstacles, bool relations = false);

  void reset(uint64_t seed) override;
  StepResult step(int action) override;
  int oracle_action() override;
  Image render_map() const override;

  // Privileged state, for tests and the oracle.
  struct State {
    float x = 0, y = 0, z = 0, yaw = 0;
    float v_forward = 0, v_up = 0, yaw_rate = 0;
  };
  const State& state() const { return s_; }
  const std::vector<Sphere>& spheres() const { return scene_.spheres; }
  const std::vector<Solid>& obstacles() const { return scene_.solids; }
  int target_sphere() const { return target_; }
  int target_color() const { return target_color_; }
  // What the drone's body touches at a position: -1 nothing, 0 wall/floor/ceiling,
  // 1 obstacle, 2 a sphere other than the target.
  int contact(float x, float y, float z) const;
  // Test hook: sets the full state; the oracle's plan is dropped.
  void set_state(const State& s);

 private:
  bool plan(float from_x, float from_y, std::vector<Vec3>& path) const;
  void observe();

  bool with_obstacles_ = false, relations_ = false;
  uint64_t episode_seed_ = 0;
  float mount_pitch_ = 0, pixel_noise_ = 0;  // domain randomisation, per episode
  Scene scene_;
  Renderer renderer_;
  State s_;
  int target_ = 0, target_color_ = 0;
  int referent_ = 0;  // what the instruction names: a colour index, or 4 highest, 5 lowest (drone-relations)
  std::vector<Vec3> trail_;
  std::vector<Vec3> plan_;  // the oracle's waypoints
  size_t plan_next_ = 0;
  Rng rng_;
};

}  // namespace glider::envs
