#include "models/envs/drone.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "models/envs/planner.h"

namespace glider::envs {
namespace {

constexpr float kYawRate = 60.0f * kPi / 180.0f;
constexpr float kClimb = 0.5f;
constexpr float kSpeeds[4] = {0.0f, 0.5f, 1.0f, 2.0f};

// Horizontal distance from (x, y) to a solid's footprint (0 inside).
float footprint_distance(const Solid& s, float x, float y) {
  const float px = x - s.cx, py = y - s.cy;
  if (s.shape == Solid::Cylinder) return std::max(0.0f, std::hypot(px, py) - s.radius);
  const float cs = std::cos(s.yaw), sn = std::sin(s.yaw);
  const float lx = std::fabs(cs * px + sn * py) - s.hx, ly = std::fabs(-sn * px + cs * py) - s.hy;
  return std::hypot(std::max(lx, 0.0f), std::max(ly, 0.0f));
}

float extent(const Solid& s) { return s.shape == Solid::Cylinder ? s.radius : std::hypot(s.hx, s.hy); }

const Rgb kSphereColors[4] = {{220, 40, 40}, {40, 190, 60}, {40, 70, 220}, {230, 210, 40}};

}  // namespace

Drone::Drone(const EnvOptions& options, bool obstacles, bool relations)
    : with_obstacles_(obstacles), relations_(relations) {
  options_ = options;
  info_.name = obstacles ? "drone-obstacles" : relations ? "drone-relations" : "drone";
  info_.action_names = {"hover", "forward_0.5", "forward_1.0", "forward_2.0", "yaw_left", "yaw_right", "up", "down"};
  info_.max_steps = options.max_steps > 0 ? options.max_steps : 200;
  info_.instructions = relations ? &drone_relations_instructions() : &drone_instructions();
  resolve_rgb_size(324, 244);
  scene_.x0 = scene_.y0 = 0;
  scene_.x1 = scene_.y1 = kArena;
  scene_.wall_height = kCeiling;
  scene_.ceiling = false;
}

void Drone::reset(uint64_t seed) {
  rng_.reseed(seed);
  episode_seed_ = seed;
  begin_episode();
  trail_.clear();
  plan_.clear();
  plan_next_ = 0;

  Scene& sc = scene_;
  sc.wall = {150, 155, 160};
  sc.wall_stripe = {120, 125, 130};
  sc.floor_a = {70, 110, 60};
  sc.floor_b = {85, 125, 70};
  sc.floor_tile = 1.0f;
  sc.sky_horizon = {190, 215, 235};
  sc.sky_top = {90, 140, 210};
  sc.light = {0.4f, 0.3f, 0.866f};
  sc.ambient = 0.45f;
  Rgb sphere_rgb[4] = {kSphereColors[0], kSphereColors[1], kSphereColors[2], kSphereColors[3]};
  Rgb pillar_rgb{120, 110, 100}, box_rgb{150, 120, 80};
  if (options_.domain_randomization) {
    sc.wall = jitter(rng_, {200, 205, 210}, 0.5f);
    sc.wall_stripe = jitter(rng_, sc.wall, 0.75f);
    sc.floor_a = jitter(rng_, {120, 150, 110}, 0.4f);
    sc.floor_b = jitter(rng_, sc.floor_a, 0.8f);
    sc.floor_tile = rng_.uniform(0.5f, 2.0f);
    sc.sky_horizon = jitter(rng_, {220, 230, 240}, 0.7f);
    sc.sky_top = jitter(rng_, {110, 160, 230}, 0.6f);
    const float az = rng_.uniform(0, 2 * kPi), el = rng_.uniform(0.5f, 1.4f);
    sc.light = {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
    sc.ambient = rng_.uniform(0.3f, 0.6f);
    for (Rgb& c : sphere_rgb) c = jitter(rng_, c, 0.75f);
    pillar_rgb = jitter(rng_, {170, 160, 150}, 0.5f);
    box_rgb = jitter(rng_, {200, 160, 110}, 0.5f);
    Rng cam(derive_seed(seed, 0x63616d, 0));  // the camera's own stream ("cam")
    mount_pitch_ = cam.uniform(-3.0f, 3.0f) * kPi / 180;
    pixel_noise_ = cam.uniform(0.0f, 8.0f);
  }

  // The drone's start.
  s_ = State{};
  s_.x = rng_.uniform(1.0f, kArena - 1.0f);
  s_.y = rng_.uniform(1.0f, kArena - 1.0f);
  s_.z = rng_.uniform(0.8f, 1.6f);
  s_.yaw = rng_.uniform(-kPi, kPi);

  // Three spheres of distinct colours, apart from each other and from the start.
  int colors[3];
  for (int i = 0; i < 3; ++i) {
    int c;
    do {
      c = rng_.uniform_int(0, 4);
    } while (std::find(colors, colors + i, c) != colors + i);
    colors[i] = c;
  }
  sc.spheres.assign(3, Sphere{});
  for (int i = 0; i < 3; ++i) {
    Sphere& s = sc.spheres[i];
    s.r = kSphereRadius;
    s.color = sphere_rgb[colors[i]];
    bool ok;
    do {
      s.x = rng_.uniform(0.8f, kArena - 0.8f);
      s.y = rng_.uniform(0.8f, kArena - 0.8f);
      ok = std::hypot(s.x - s_.x, s.y - s_.y) >= 2.5f;
      for (int j = 0; j < i && ok; ++j) ok = std::hypot(s.x - sc.spheres[j].x, s.y - sc.spheres[j].y) >= 2.0f;
    } while (!ok);
    s.z = rng_.uniform(0.6f, 2.2f);
  }
  target_ = rng_.uniform_int(0, 3);
  target_color_ = colors[target_];
  referent_ = target_color_;
  if (relations_ && rng_.uniform_int(0, 3) == 0) {  // a third of the episodes: named by height
    const bool highest = rng_.uniform_int(0, 2) == 0;
    for (;;) {  // heights redrawn until the named sphere stands out by 0.5 m
      int pick = 0;
      for (int i = 1; i < 3; ++i)
        if (highest ? sc.spheres[i].z > sc.spheres[pick].z : sc.spheres[i].z < sc.spheres[pick].z) pick = i;
      bool clear = true;
      for (int i = 0; i < 3; ++i)
        if (i != pick) clear = clear && std::fabs(sc.spheres[i].z - sc.spheres[pick].z) >= 0.5f;
      if (clear) {
        target_ = pick;
        break;
      }
      for (Sphere& s : sc.spheres) s.z = rng_.uniform(0.6f, 2.2f);
    }
    target_color_ = colors[target_];
    referent_ = highest ? 4 : 5;
  }

  // Obstacles, redrawn until the oracle's planner finds a path to the target.
  sc.solids.clear();
  if (with_obstacles_) {
    std::vector<Vec3> path;
    for (int attempt = 0; attempt < 100; ++attempt) {
      sc.solids.clear();
      for (int i = 0; i < 6; ++i) {
        Solid o;
        if (i < 4) {
          o.shape = Solid::Cylinder;
          o.radius = rng_.uniform(0.2f, 0.35f);
          o.z1 = kCeiling;
          o.color = pillar_rgb;
        } else {
          o.shape = Solid::Box;
          o.hx = rng_.uniform(0.3f, 0.6f);
          o.hy = rng_.uniform(0.3f, 0.6f);
          o.yaw = rng_.uniform(0, kPi / 2);
          o.z1 = rng_.uniform(1.0f, kCeiling);
          o.color = box_rgb;
        }
        bool ok;
        int tries = 0;
        do {
          o.cx = rng_.uniform(0.6f, kArena - 0.6f);
          o.cy = rng_.uniform(0.6f, kArena - 0.6f);
          ok = footprint_distance(o, s_.x, s_.y) >= 1.0f;
          for (const Sphere& s : sc.spheres) ok = ok && footprint_distance(o, s.x, s.y) >= 0.9f;
          for (const Solid& p : sc.solids) ok = ok && std::hypot(o.cx - p.cx, o.cy - p.cy) >= extent(o) + extent(p) + 0.2f;
        } while (!ok && ++tries < 200);
        if (ok) sc.solids.push_back(o);
      }
      if (plan(s_.x, s_.y, path)) break;
    }
  }
  instruction_ = &info_.instructions->sample(rng_, options_.split, referent_);
  trail_.push_back({s_.x, s_.y, s_.z});
  observe();
}

void Drone::set_state(const State& s) {
  s_ = s;
  plan_.clear();
  plan_next_ = 0;
  observe();
}

int Drone::contact(float x, float y, float z) const {
  const float r = kBodyRadius;
  if (x - r < 0 || y - r < 0 || x + r > kArena || y + r > kArena || z - r < 0 || z + r > kCeiling) return 0;
  for (const Solid& o : scene_.solids)
    if (z - r < o.z1 && z + r > o.z0 && footprint_distance(o, x, y) < r) return 1;
  // A distractor ends the episode as near as the target would succeed, as boxroom's other
  // box does. With contact (0.45 m) instead, a policy that cannot read the instruction
  // learned to visit the spheres in turn, stopping between 0.7 and 0.45 m: the no-language
  // baseline reached 0.7 training success instead of chance (1/3).
  for (int i = 0; i < static_cast<int>(scene_.spheres.size()); ++i) {
    if (i == target_) continue;
    const Sphere& s = scene_.spheres[i];
    if (std::hypot(std::hypot(x - s.x, y - s.y), z - s.z) < kSuccessDistance) return 2;
  }
  return -1;
}

StepResult Drone::step(int action) {
  check_action(action);
  StepResult r;
  r.truncated = count_step();
  float cmd_forward = 0, cmd_up = 0, cmd_yaw = 0;
  if (action >= Slow && action <= Fast) cmd_forward = kSpeeds[action];
  if (action == YawLeft) cmd_yaw = kYawRate;
  if (action == YawRight) cmd_yaw = -kYawRate;
  if (action == Up) cmd_up = kClimb;
  if (action == Down) cmd_up = -kClimb;
  const float h = kDt / kSubsteps;
  const float alpha = 1.0f - std::exp(-h / kTau);
  const Sphere& target = scene_.spheres[target_];
  for (int k = 0; k < kSubsteps; ++k) {
    s_.v_forward += alpha * (cmd_forward - s_.v_forward);
    s_.v_up += alpha * (cmd_up - s_.v_up);
    s_.yaw_rate += alpha * (cmd_yaw - s_.yaw_rate);
    s_.yaw = wrap_angle(s_.yaw + s_.yaw_rate * h);
    s_.x += s_.v_forward * std::cos(s_.yaw) * h;
    s_.y += s_.v_forward * std::sin(s_.yaw) * h;
    s_.z += s_.v_up * h;
    if (std::hypot(std::hypot(s_.x - target.x, s_.y - target.y), s_.z - target.z) < kSuccessDistance) {
      r.success = r.terminated = true;
      r.reward = success_reward();
      break;
    }
    if (const int hit = contact(s_.x, s_.y, s_.z); hit >= 0) {
      static const char* const kWhat[] = {"wall, floor or ceiling", "obstacle", "distractor"};
      r.terminated = true;
      r.ended_by = kWhat[hit];
      break;
    }
  }
  trail_.push_back({s_.x, s_.y, s_.z});
  finish(r);
  observe();
  return r;
}

void Drone::observe() {
  if (!begin_observation()) return;
  Camera cam;
  cam.x = s_.x;
  cam.y = s_.y;
  cam.z = s_.z;
  cam.yaw = s_.yaw;
  if (!options_.domain_randomization) {
    renderer_.render(scene_, cam, obs_);
    return;
  }
  // One stream per frame, from the episode's seed and the step.
  Rng rng(derive_seed(episode_seed_, 0x63616d, static_cast<uint64_t>(step_count()) + 1));
  // Near-normal noise from one draw: the sum of four 16-bit uniforms (Irwin-Hall), scaled
  // to mean 0 and standard deviation 1 (bounded at +-3.46); cheap enough for every pixel.
  auto normal = [&rng] {
    const uint64_t u = rng.next_u64();
    const float sum = static_cast<float>((u & 0xffff) + ((u >> 16) & 0xffff) + ((u >> 32) & 0xffff) + (u >> 48));
    return (sum * (1.0f / 65536.0f) - 2.0f) * 1.7320508f;  // (sum - 2) / sqrt(4 / 12)
  };
  constexpr float deg = kPi / 180;
  cam.yaw += 1.5f * deg * normal();
  cam.pitch = mount_pitch_ + 1.5f * deg * normal();
  cam.x += 0.02f * normal();
  cam.y += 0.02f * normal();
  cam.z += 0.02f * normal();
  renderer_.render(scene_, cam, obs_);
  const float gain = rng.uniform(0.9f, 1.1f);
  for (uint8_t& p : obs_.pixels) {
    const float v = static_cast<float>(p) * gain + pixel_noise_ * normal();
    p = static_cast<uint8_t>(std::clamp(v + 0.5f, 0.0f, 255.0f));
  }
}

Image Drone::render_map() const {
  MapMarker agent;
  agent.x = s_.x;
  agent.y = s_.y;
  agent.yaw = s_.yaw;
  agent.radius = 0.2f;
  agent.color = {250, 250, 250};
  return render_top_down(scene_, agent, trail_, 32, target_, -1);
}

bool Drone::plan(float from_x, float from_y, std::vector<Vec3>& path) const {
  // Cells are blocked when closer than a safety margin to a wall, an obstacle or another
  // sphere (taken as a cylinder, whatever its height): conservative, so the path is flyable.
  const float wall_margin = kBodyRadius + 0.25f, obstacle_margin = kBodyRadius + 0.3f;
  const float sphere_margin = kSphereRadius + kBodyRadius + 0.35f;
  auto blocked = [&](float x, float y) {
    if (x < wall_margin || y < wall_margin || x > kArena - wall_margin || y > kArena - wall_margin) return true;
    for (const Solid& o : scene_.solids)
      if (footprint_distance(o, x, y) < obstacle_margin) return true;
    for (int i = 0; i < static_cast<int>(scene_.spheres.size()); ++i)
      if (i != target_ && std::hypot(x - scene_.spheres[i].x, y - scene_.spheres[i].y) < sphere_margin) return true;
    return false;
  };
  GridPlan grid;
  grid.cell = 0.1f;
  grid.nx = grid.ny = static_cast<int>(kArena / grid.cell);
  const Sphere& t = scene_.spheres[target_];
  return plan_path(grid, blocked, from_x, from_y, t.x, t.y, path);
}

int Drone::oracle_action() {
  const Sphere& t = scene_.spheres[target_];
  if (plan_.empty() || plan_next_ >= plan_.size()) {
    if (!plan(s_.x, s_.y, plan_)) plan_ = {Vec3{t.x, t.y, 0}};
    plan_next_ = 0;
  }
  // Advance past waypoints already reached (the last one is the target itself).
  while (plan_next_ + 1 < plan_.size() && std::hypot(plan_[plan_next_].x - s_.x, plan_[plan_next_].y - s_.y) < 0.35f)
    ++plan_next_;
  const Vec3 wp = plan_[plan_next_];
  const bool last = plan_next_ + 1 == plan_.size();
  // Decide on where the drone will be once its current motion has decayed (first order, tau).
  const float z_err = t.z - (s_.z + s_.v_up * kTau);
  const float yaw_err = wrap_angle(std::atan2(wp.y - s_.y, wp.x - s_.x) - (s_.yaw + s_.yaw_rate * kTau));
  const float dist = std::hypot(wp.x - s_.x, wp.y - s_.y);
  if (std::fabs(z_err) > 0.15f) return z_err > 0 ? Up : Down;
  if (std::fabs(yaw_err) > 0.12f && dist > 0.3f) return yaw_err > 0 ? YawLeft : YawRight;
  if (last && dist < kSuccessDistance * 0.5f) return Hover;
  if (dist > 2.5f) return Fast;
  if (dist > 1.0f) return Cruise;
  return Slow;
}

}  // namespace glider::envs
