#include "models/envs/boxroom.h"

#include <algorithm>
#include <cmath>

#include "models/envs/planner.h"

namespace glider::envs {
namespace {

constexpr float kCamHeight = 1.5f;
constexpr float kWallHeight = 2.74f;

}  // namespace

BoxRoom::BoxRoom(const EnvOptions& options) {
  options_ = options;
  info_.name = "boxroom";
  info_.action_names = {"turn_left", "turn_right", "forward"};
  info_.max_steps = options.max_steps > 0 ? options.max_steps : 150;
  info_.instructions = &boxroom_instructions();
  resolve_rgb_size(80, 60);
  scene_.x0 = scene_.y0 = 0;
  scene_.x1 = scene_.y1 = kRoom;
  scene_.wall_height = kWallHeight;
  scene_.ceiling = true;
  scene_.solids.resize(2);
}

void BoxRoom::reset(uint64_t seed) {
  rng_.reseed(seed);
  begin_episode();
  trail_.clear();
  plan_.clear();

  // Look: fixed, or drawn per episode under domain randomisation.
  Scene& s = scene_;
  s.wall = {170, 160, 140};
  s.wall_stripe = {150, 140, 120};
  s.floor_a = {95, 80, 65};
  s.floor_b = {110, 93, 75};
  s.ceiling_color = {210, 210, 205};
  s.light = {0.4f, 0.3f, 0.866f};
  s.ambient = 0.45f;
  Rgb red{210, 30, 30}, blue{30, 50, 210};
  if (options_.domain_randomization) {
    s.wall = jitter(rng_, {230, 220, 200}, 0.5f);
    s.wall_stripe = jitter(rng_, s.wall, 0.8f);
    s.floor_a = jitter(rng_, {140, 120, 100}, 0.4f);
    s.floor_b = jitter(rng_, s.floor_a, 0.8f);
    s.floor_tile = rng_.uniform(0.4f, 1.5f);
    const float az = rng_.uniform(0, 2 * kPi), el = rng_.uniform(0.5f, 1.4f);
    s.light = {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
    s.ambient = rng_.uniform(0.3f, 0.6f);
    red = jitter(rng_, {240, 40, 40}, 0.7f);
    blue = jitter(rng_, {40, 60, 240}, 0.7f);
  }

  // Two boxes far enough apart that their near zones are disjoint.
  const float margin = box_radius() + 0.1f;
  for (int i = 0; i < 2; ++i) {
    Solid& b = s.solids[i];
    b.shape = Solid::Box;
    b.hx = b.hy = kBoxSize / 2;
    b.z0 = 0;
    b.z1 = kBoxSize;
    b.color = i == 0 ? red : blue;
    do {
      b.cx = rng_.uniform(margin, kRoom - margin);
      b.cy = rng_.uniform(margin, kRoom - margin);
    } while (i == 1 && std::hypot(b.cx - s.solids[0].cx, b.cy - s.solids[0].cy) < 2.5f);
    b.yaw = rng_.uniform(0, kPi / 2);
  }
  // The agent: clear of the walls and well outside both near zones.
  const float clear = kAgentRadius + box_radius() + kNearMargin + 0.3f;
  do {
    ax_ = rng_.uniform(kAgentRadius + 0.05f, kRoom - kAgentRadius - 0.05f);
    ay_ = rng_.uniform(kAgentRadius + 0.05f, kRoom - kAgentRadius - 0.05f);
  } while (std::hypot(ax_ - s.solids[0].cx, ay_ - s.solids[0].cy) < clear ||
           std::hypot(ax_ - s.solids[1].cx, ay_ - s.solids[1].cy) < clear);
  yaw_ = rng_.uniform(-kPi, kPi);
  target_ = rng_.uniform_int(0, 2);
  instruction_ = &info_.instructions->sample(rng_, options_.split, target_);
  trail_.push_back({ax_, ay_, kCamHeight});
  observe();
}

bool BoxRoom::near_box(int i) const {
  const Solid& b = scene_.solids[i];
  return std::hypot(b.cx - ax_, b.cy - ay_) < box_radius() + kAgentRadius + kNearMargin;
}

bool BoxRoom::collides(float x, float y) const {
  if (x - kAgentRadius < 0 || y - kAgentRadius < 0 || x + kAgentRadius > kRoom || y + kAgentRadius > kRoom)
    return true;
  for (const Solid& b : scene_.solids)
    if (std::hypot(b.cx - x, b.cy - y) < box_radius() + kAgentRadius) return true;
  return false;
}

bool BoxRoom::set_agent(float x, float y, float yaw) {
  if (collides(x, y)) return false;
  ax_ = x;
  ay_ = y;
  yaw_ = yaw;
  plan_.clear();
  observe();
  return true;
}

StepResult BoxRoom::step(int action) {
  check_action(action);
  StepResult r;
  r.truncated = count_step();
  if (action == TurnLeft) yaw_ = wrap_angle(yaw_ + kTurnStep);
  if (action == TurnRight) yaw_ = wrap_angle(yaw_ - kTurnStep);
  if (action == Forward) {
    const float nx = ax_ + kForwardStep * std::cos(yaw_), ny = ay_ + kForwardStep * std::sin(yaw_);
    if (!collides(nx, ny)) {
      ax_ = nx;
      ay_ = ny;
      trail_.push_back({ax_, ay_, kCamHeight});
    }
  }
  if (near_box(target_)) {
    r.success = r.terminated = true;
    r.reward = success_reward();
  } else if (near_box(1 - target_)) {
    r.terminated = true;
    r.ended_by = "other box";
  }
  finish(r);
  observe();
  return r;
}

void BoxRoom::observe() {
  if (!begin_observation()) return;
  Camera cam;
  cam.x = ax_;
  cam.y = ay_;
  cam.z = kCamHeight;
  cam.yaw = yaw_;
  renderer_.render(scene_, cam, obs_);
}

Image BoxRoom::render_map() const {
  MapMarker agent;
  agent.x = ax_;
  agent.y = ay_;
  agent.yaw = yaw_;
  agent.radius = kAgentRadius;
  agent.color = {240, 240, 60};
  return render_top_down(scene_, agent, trail_, 48, -1, target_);
}

int BoxRoom::oracle_action() {
  // Plan once per episode on a 5 cm grid (walls and the other box's near zone blocked), then
  // follow the waypoints.
  const Solid& t = scene_.solids[target_];
  const Solid& o = scene_.solids[1 - target_];
  const float keep_out = box_radius() + kAgentRadius + kNearMargin + 0.05f;
  if (plan_.empty()) {
    auto blocked = [&](float x, float y) {
      const float m = kAgentRadius + 0.05f;
      return x < m || y < m || x > kRoom - m || y > kRoom - m || std::hypot(x - o.cx, y - o.cy) < keep_out + 0.1f;
    };
    GridPlan grid;
    grid.cell = 0.05f;
    grid.nx = grid.ny = static_cast<int>(kRoom / grid.cell);
    if (!plan_path(grid, blocked, ax_, ay_, t.cx, t.cy, plan_)) plan_ = {Vec3{t.cx, t.cy, 0}};
    plan_next_ = 0;
  }
  while (plan_next_ + 1 < plan_.size() && std::hypot(plan_[plan_next_].x - ax_, plan_[plan_next_].y - ay_) < 0.2f)
    ++plan_next_;
  const float gx = plan_[plan_next_].x, gy = plan_[plan_next_].y;

  // Of the reachable headings (multiples of the turn step from the current one), take the one
  // closest to the desired heading whose next three forward steps neither hit anything nor
  // enter the other box's near zone; then turn towards it, or step when already facing it.
  const float desired = std::atan2(gy - ay_, gx - ax_);
  int best_k = 0;
  float best_cost = 1e9f;
  for (int k = -12; k < 12; ++k) {
    const float h = yaw_ + k * kTurnStep;
    bool safe = true;
    for (int n = 1; n <= 3 && safe; ++n) {
      const float x = ax_ + n * kForwardStep * std::cos(h), y = ay_ + n * kForwardStep * std::sin(h);
      safe = std::hypot(x - o.cx, y - o.cy) > keep_out && (n > 1 || !collides(x, y));
    }
    if (!safe) continue;
    const float cost = std::fabs(wrap_angle(h - desired)) + 0.01f * std::abs(k);
    if (cost < best_cost) {
      best_cost = cost;
      best_k = k;
    }
  }
  if (best_cost > 1e8f) return TurnLeft;  // boxed in: turn on the spot until a way opens
  if (best_k > 0) return TurnLeft;
  if (best_k < 0) return TurnRight;
  return Forward;
}

}  // namespace glider::envs
