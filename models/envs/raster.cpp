#include "models/envs/raster.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "models/envs/rng.h"

namespace glider::envs {

float wrap_angle(float a) {
  while (a > kPi) a -= 2 * kPi;
  while (a < -kPi) a += 2 * kPi;
  return a;
}

Rgb jitter(Rng& rng, Rgb c, float lo) {
  auto ch = [&](uint8_t v) { return static_cast<uint8_t>(v * rng.uniform(lo, 1.0f)); };
  return {ch(c.r), ch(c.g), ch(c.b)};
}

namespace {

constexpr float kNear = 1e-3f;
constexpr float kFar = std::numeric_limits<float>::max();

Rgb scale(Rgb c, float k) {
  auto ch = [k](uint8_t v) { return static_cast<uint8_t>(std::min(255.0f, v * k + 0.5f)); };
  return {ch(c.r), ch(c.g), ch(c.b)};
}

float lambert(const Scene& s, float nx, float ny, float nz) {
  const float d = nx * s.light.x + ny * s.light.y + nz * s.light.z;
  return s.ambient + (1.0f - s.ambient) * std::max(0.0f, d);
}

// Rows whose ray slope lies in [lo, hi]: slope(r) = (horizon - r - 0.5) / f decreases with
// r (horizon = H/2 for a level camera).
void row_span(float lo, float hi, float horizon, float f, int h, int& first, int& last) {
  const float a = std::clamp(horizon - 0.5f - hi * f, -1.0f, static_cast<float>(h));
  const float b = std::clamp(horizon - 0.5f - lo * f, -1.0f, static_cast<float>(h));
  first = std::max(0, static_cast<int>(std::ceil(a)));
  last = std::min(h - 1, static_cast<int>(std::floor(b)));
}

// Entry/exit of the horizontal ray o + t d against a solid; false on a miss.
bool intersect(const Solid& s, float ox, float oy, float dx, float dy, float& t0, float& t1, float& nx, float& ny) {
  const float px = ox - s.cx, py = oy - s.cy;
  if (s.shape == Solid::Cylinder) {
    const float a = dx * dx + dy * dy, b = 2 * (px * dx + py * dy), c = px * px + py * py - s.radius * s.radius;
    const float disc = b * b - 4 * a * c;
    if (disc <= 0) return false;
    const float sq = std::sqrt(disc);
    t0 = (-b - sq) / (2 * a);
    t1 = (-b + sq) / (2 * a);
    nx = (px + t0 * dx) / s.radius;
    ny = (py + t0 * dy) / s.radius;
    return true;
  }
  const float cs = std::cos(s.yaw), sn = std::sin(s.yaw);
  const float lo[2] = {cs * px + sn * py, -sn * px + cs * py};  // into the box's frame
  const float ld[2] = {cs * dx + sn * dy, -sn * dx + cs * dy};
  const float half[2] = {s.hx, s.hy};
  t0 = -kFar;
  t1 = kFar;
  int axis = 0;
  float sign = 1;
  for (int k = 0; k < 2; ++k) {
    if (std::fabs(ld[k]) < 1e-9f) {
      if (std::fabs(lo[k]) > half[k]) return false;
      continue;
    }
    float ta = (-half[k] - lo[k]) / ld[k], tb = (half[k] - lo[k]) / ld[k];
    float sg = -1;  // entering through the -half face
    if (ta > tb) {
      std::swap(ta, tb);
      sg = 1;
    }
    if (ta > t0) {
      t0 = ta;
      axis = k;
      sign = sg;
    }
    t1 = std::min(t1, tb);
  }
  if (t0 >= t1) return false;
  const float lnx = axis == 0 ? sign : 0, lny = axis == 1 ? sign : 0;
  nx = cs * lnx - sn * lny;
  ny = sn * lnx + cs * lny;
  return true;
}

}  // namespace

// A frame's constants, shared by its columns and its spheres: the screen, the focal length
// in pixels, the horizon row, the camera's forward and right directions, the lit floor and
// ceiling colours.
struct Renderer::View {
  int w, h;
  float half_w, f, horizon;
  float fx, fy, rx, ry;  // forward, right
  Rgb floor_a, floor_b, ceiling;
  float tan_half, inv_tile;
};

void Renderer::render(const Scene& scene, const Camera& cam, Image& out) {
  View view;
  const int w = view.w = out.width, h = view.h = out.height;
  const float half_h = 0.5f * h;
  view.half_w = 0.5f * w;
  const float f = view.f = half_h / std::tan(0.5f * cam.fov_y);
  depth_.assign(static_cast<size_t>(w) * h, kFar);
  row_slope_.resize(h);
  // A pitched camera as a vertical shear: the horizon moves by f tan(pitch) rows and every
  // ray's slope by tan(pitch); exact for pitch 0, first order in the pitch otherwise.
  const float horizon = view.horizon = cam.pitch != 0 ? half_h + f * std::tan(cam.pitch) : half_h;
  for (int r = 0; r < h; ++r) row_slope_[r] = (horizon - r - 0.5f) / f;

  view.fx = std::cos(cam.yaw);
  view.fy = std::sin(cam.yaw);
  view.rx = view.fy;
  view.ry = -view.fx;
  const float floor_k = lambert(scene, 0, 0, 1);
  view.floor_a = scale(scene.floor_a, floor_k);
  view.floor_b = scale(scene.floor_b, floor_k);
  view.ceiling = scale(scene.ceiling_color, scene.ambient + 0.35f);
  view.tan_half = std::tan(0.5f * cam.fov_y);
  view.inv_tile = scene.floor_tile > 0 ? 1.0f / scene.floor_tile : 0.0f;

  for (int c = 0; c < w; ++c) paint_column(scene, cam, view, c, out);
  paint_spheres(scene, cam, view, out);
}

// Column c: one horizontal ray against the floor, the room and the solids, painted far to
// near.
void Renderer::paint_column(const Scene& scene, const Camera& cam, const View& view, int c, Image& out) {
  const int w = view.w, h = view.h;
  const float half_w = view.half_w, f = view.f, horizon = view.horizon;
  const float fx = view.fx, fy = view.fy, rx = view.rx, ry = view.ry;
  const Rgb floor_a = view.floor_a, floor_b = view.floor_b, ceiling = view.ceiling;
  const float tan_half = view.tan_half, inv_tile = view.inv_tile;

  const float u = (c + 0.5f - half_w) / f;
  const float dx = fx + rx * u, dy = fy + ry * u;
  auto put = [&](int r, Rgb col, float t) {
    uint8_t* p = out.at(c, r);
    p[0] = col.r;
    p[1] = col.g;
    p[2] = col.b;
    depth_[static_cast<size_t>(r) * w + c] = t;
  };

  // Floor, ceiling or sky.
  for (int r = 0; r < h; ++r) {
    const float v = row_slope_[r];
    if (v < 0 && cam.z > 0) {
      const float t = -cam.z / v;
      bool odd = false;
      if (inv_tile > 0) {
        const int gx = static_cast<int>(std::floor((cam.x + t * dx) * inv_tile));
        const int gy = static_cast<int>(std::floor((cam.y + t * dy) * inv_tile));
        odd = ((gx + gy) & 1) != 0;
      }
      put(r, odd ? floor_b : floor_a, t);
    } else if (scene.ceiling && v > 0) {
      put(r, ceiling, (scene.wall_height - cam.z) / v);
    } else {
      const float s = std::clamp(v / tan_half, 0.0f, 1.0f);
      const Rgb sky{static_cast<uint8_t>(scene.sky_horizon.r + (scene.sky_top.r - scene.sky_horizon.r) * s),
                    static_cast<uint8_t>(scene.sky_horizon.g + (scene.sky_top.g - scene.sky_horizon.g) * s),
                    static_cast<uint8_t>(scene.sky_horizon.b + (scene.sky_top.b - scene.sky_horizon.b) * s)};
      put(r, sky, kFar);
    }
  }

  // The room's walls: where the ray leaves the room.
  float tw = kFar, nwx = 0, nwy = 0, along = 0;
  if (dx > 0 && (scene.x1 - cam.x) / dx < tw) { tw = (scene.x1 - cam.x) / dx; nwx = -1; nwy = 0; }
  if (dx < 0 && (scene.x0 - cam.x) / dx < tw) { tw = (scene.x0 - cam.x) / dx; nwx = 1; nwy = 0; }
  if (dy > 0 && (scene.y1 - cam.y) / dy < tw) { tw = (scene.y1 - cam.y) / dy; nwx = 0; nwy = -1; }
  if (dy < 0 && (scene.y0 - cam.y) / dy < tw) { tw = (scene.y0 - cam.y) / dy; nwx = 0; nwy = 1; }
  if (tw < kFar && tw > kNear) {
    along = nwx != 0 ? cam.y + tw * dy : cam.x + tw * dx;
    const float k = lambert(scene, nwx, nwy, 0);
    bool stripe = false;
    if (scene.wall_stripe_every > 0) {
      const float q = along / scene.wall_stripe_every;
      stripe = q - std::floor(q) < 0.06f;
    }
    const Rgb col = scale(stripe ? scene.wall_stripe : scene.wall, k);
    int r0, r1;
    row_span(-cam.z / tw, (scene.wall_height - cam.z) / tw, horizon, f, h, r0, r1);
    for (int r = r0; r <= r1; ++r) put(r, col, tw);
  }

  // Solids, far to near.
  hits_.clear();
  for (size_t i = 0; i < scene.solids.size(); ++i) {
    Hit hit;
    if (!intersect(scene.solids[i], cam.x, cam.y, dx, dy, hit.t0, hit.t1, hit.nx, hit.ny)) continue;
    if (hit.t1 <= kNear || hit.t0 >= tw) continue;
    hit.t0 = std::max(hit.t0, kNear);
    hit.solid = static_cast<int>(i);
    hits_.push_back(hit);
  }
  std::sort(hits_.begin(), hits_.end(), [](const Hit& a, const Hit& b) {
    return a.t0 != b.t0 ? a.t0 > b.t0 : a.solid < b.solid;
  });
  for (const Hit& hit : hits_) {
    const Solid& s = scene.solids[hit.solid];
    int r0, r1;
    if (cam.z > s.z1) {  // the top face, seen from above
      const Rgb top = scale(s.color, lambert(scene, 0, 0, 1));
      row_span((s.z1 - cam.z) / hit.t0, (s.z1 - cam.z) / hit.t1, horizon, f, h, r0, r1);
      for (int r = r0; r <= r1; ++r) put(r, top, (s.z1 - cam.z) / row_slope_[r]);
    }
    if (cam.z < s.z0) {  // the bottom face, seen from below
      const Rgb bottom = scale(s.color, scene.ambient * 0.7f);
      row_span((s.z0 - cam.z) / hit.t1, (s.z0 - cam.z) / hit.t0, horizon, f, h, r0, r1);
      for (int r = r0; r <= r1; ++r) put(r, bottom, (s.z0 - cam.z) / row_slope_[r]);
    }
    const Rgb side = scale(s.color, lambert(scene, hit.nx, hit.ny, 0));
    row_span((s.z0 - cam.z) / hit.t0, (s.z1 - cam.z) / hit.t0, horizon, f, h, r0, r1);
    for (int r = r0; r <= r1; ++r) put(r, side, hit.t0);
  }
}

// The spheres over the columns' picture, each pixel depth-tested (they are not vertical
// solids: a column's ray cannot paint them in closed form).
void Renderer::paint_spheres(const Scene& scene, const Camera& cam, const View& view, Image& out) {
  const int w = view.w, h = view.h;
  const float half_w = view.half_w, f = view.f, horizon = view.horizon;
  const float fx = view.fx, fy = view.fy, rx = view.rx, ry = view.ry;
  // Spheres: exact column range, exact row range per column, then a per-pixel depth test.
  for (const Sphere& sp : scene.spheres) {
    const float px = sp.x - cam.x, py = sp.y - cam.y, pu = sp.z - cam.z;
    const float pf = px * fx + py * fy, pr = px * rx + py * ry;
    const float rr = sp.r * sp.r;
    if (pf + sp.r <= 0) continue;  // behind the camera
    int c0 = 0, c1 = w - 1;
    const float a = pf * pf - rr;
    if (a > 0) {
      const float sq = sp.r * std::sqrt(std::max(0.0f, pf * pf + pr * pr - rr));
      const float u0 = (pf * pr - sq) / a, u1 = (pf * pr + sq) / a;
      c0 = std::max(0, static_cast<int>(std::ceil(std::clamp(u0 * f + half_w - 0.5f, -1.0f, float(w)))));
      c1 = std::min(w - 1, static_cast<int>(std::floor(std::clamp(u1 * f + half_w - 0.5f, -1.0f, float(w)))));
    }
    for (int c = c0; c <= c1; ++c) {
      const float u = (c + 0.5f - half_w) / f;
      const float norm = std::sqrt(1 + u * u);
      const float s = (pf + u * pr) / norm, q = (pr - u * pf) / norm;
      const float rr2 = rr - q * q;
      if (rr2 <= 0) continue;
      int r0 = 0, r1 = h - 1;
      const float a2 = s * s - rr2;
      if (a2 > 0) {
        const float sq = std::sqrt(rr2) * std::sqrt(std::max(0.0f, s * s + pu * pu - rr2));
        const float m0 = (s * pu - sq) / a2, m1 = (s * pu + sq) / a2;
        row_span(m0 * norm, m1 * norm, horizon, f, h, r0, r1);
      }
      const float dx = fx + rx * u, dy = fy + ry * u;
      const float ox = -px, oy = -py, oz = -pu;  // camera relative to the sphere's centre
      for (int r = r0; r <= r1; ++r) {
        const float v = row_slope_[r];
        const float qa = dx * dx + dy * dy + v * v;
        const float qb = 2 * (dx * ox + dy * oy + v * oz);
        const float qc = ox * ox + oy * oy + oz * oz - rr;
        const float disc = qb * qb - 4 * qa * qc;
        if (disc < 0) continue;
        const float t = (-qb - std::sqrt(disc)) / (2 * qa);
        float& depth = depth_[static_cast<size_t>(r) * w + c];
        if (t <= kNear || t >= depth) continue;
        depth = t;
        const float inv_r = 1.0f / sp.r;
        const float nx = (ox + t * dx) * inv_r, ny = (oy + t * dy) * inv_r, nz = (oz + t * v) * inv_r;
        const Rgb col = scale(sp.color, lambert(scene, nx, ny, nz));
        uint8_t* p = out.at(c, r);
        p[0] = col.r;
        p[1] = col.g;
        p[2] = col.b;
      }
    }
  }
}

Image render_top_down(const Scene& scene, const MapMarker& agent, const std::vector<Vec3>& trail,
                      int pixels_per_metre, int highlight_sphere, int highlight_solid) {
  const int margin = 8;
  const float ppm = static_cast<float>(pixels_per_metre);
  Image img;
  img.resize(static_cast<int>((scene.x1 - scene.x0) * ppm) + 2 * margin,
             static_cast<int>((scene.y1 - scene.y0) * ppm) + 2 * margin, 3);
  auto world = [&](int px, int py, float& x, float& y) {
    x = scene.x0 + (px + 0.5f - margin) / ppm;
    y = scene.y1 - (py + 0.5f - margin) / ppm;  // north is up
  };
  auto inside_solid = [](const Solid& s, float x, float y, float grow) {
    const float px = x - s.cx, py = y - s.cy;
    if (s.shape == Solid::Cylinder) return px * px + py * py <= (s.radius + grow) * (s.radius + grow);
    const float cs = std::cos(s.yaw), sn = std::sin(s.yaw);
    return std::fabs(cs * px + sn * py) <= s.hx + grow && std::fabs(-sn * px + cs * py) <= s.hy + grow;
  };
  const float ring = 2.5f / ppm;
  for (int py = 0; py < img.height; ++py)
    for (int px = 0; px < img.width; ++px) {
      float x, y;
      world(px, py, x, y);
      Rgb col{40, 40, 40};  // outside the room
      if (x >= scene.x0 && x <= scene.x1 && y >= scene.y0 && y <= scene.y1) {
        const int gx = static_cast<int>(std::floor(x / std::max(0.05f, scene.floor_tile)));
        const int gy = static_cast<int>(std::floor(y / std::max(0.05f, scene.floor_tile)));
        col = ((gx + gy) & 1) ? scene.floor_b : scene.floor_a;
      }
      for (size_t i = 0; i < scene.solids.size(); ++i) {
        const Solid& s = scene.solids[i];
        if (inside_solid(s, x, y, 0)) col = s.color;
        else if (static_cast<int>(i) == highlight_solid && inside_solid(s, x, y, ring)) col = {255, 255, 255};
      }
      for (size_t i = 0; i < scene.spheres.size(); ++i) {
        const Sphere& s = scene.spheres[i];
        const float d2 = (x - s.x) * (x - s.x) + (y - s.y) * (y - s.y);
        if (d2 <= s.r * s.r) col = s.color;
        else if (static_cast<int>(i) == highlight_sphere && d2 <= (s.r + ring) * (s.r + ring)) col = {255, 255, 255};
      }
      for (const Vec3& p : trail)
        if ((x - p.x) * (x - p.x) + (y - p.y) * (y - p.y) <= (1.2f / ppm) * (1.2f / ppm) * 4) col = {230, 230, 230};
      const float ax = x - agent.x, ay = y - agent.y;
      if (ax * ax + ay * ay <= agent.radius * agent.radius) col = agent.color;
      // Heading: a short segment ahead of the agent.
      const float hx = std::cos(agent.yaw), hy = std::sin(agent.yaw);
      const float along = ax * hx + ay * hy, across = std::fabs(-ax * hy + ay * hx);
      if (along >= 0 && along <= agent.radius * 2.2f && across <= 1.5f / ppm) col = {0, 0, 0};
      img.set(px, py, col);
    }
  return img;
}

}  // namespace glider::envs
