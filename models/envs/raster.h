// The deterministic software renderer shared by boxroom and drone.
//
// Scenes are what both need: a rectangular room (walls of a height, a floor, a ceiling or an
// open sky), vertical solids standing on the floor (oriented boxes, cylinders) and spheres.
// The camera has a position, a yaw and a vertical field of view and never pitches or rolls,
// so every screen column is one vertical plane through the camera: the renderer casts one
// horizontal ray per column against the room and the solids, paints their side and top faces
// far to near as row spans computed in closed form, then fills each sphere's exact pixel
// footprint with a per-pixel depth test. Cost is O(columns x solids + covered pixels), which
// is what makes thousands of frames per second possible on one core. Floats only, no
// threads, no globals: the same scene and camera give the same bytes.
#pragma once

#include <vector>

#include "models/envs/image.h"

namespace glider::envs {

class Rng;

constexpr float kPi = 3.14159265358979f;

// An angle brought into (-pi, pi].
float wrap_angle(float a);
// Each channel scaled by a factor drawn from [lo, 1): domain randomisation within a hue.
Rgb jitter(Rng& rng, Rgb c, float lo);

struct Vec3 {
  float x = 0, y = 0, z = 0;
};

struct Camera {
  float x = 0, y = 0, z = 0;  // metres; z up
  float yaw = 0;              // radians, counter-clockwise from +x
  float pitch = 0;            // radians, up positive; small angles (rendered as a vertical shear)
  float fov_y = 1.0472f;      // vertical field of view, radians (60 degrees, Mini-World's default)
};

// A vertical solid from z0 to z1: an oriented box (half sizes hx, hy along its own axes,
// turned by yaw) or a cylinder of radius `radius`.
struct Solid {
  enum Shape { Box, Cylinder } shape = Box;
  float cx = 0, cy = 0;
  float hx = 0, hy = 0, yaw = 0;
  float radius = 0;
  float z0 = 0, z1 = 1;
  Rgb color;
};

struct Sphere {
  float x = 0, y = 0, z = 0, r = 0.5f;
  Rgb color;
};

struct Scene {
  float x0 = 0, y0 = 0, x1 = 10, y1 = 10;  // the room's inner extent
  float wall_height = 2.5f;
  bool ceiling = true;  // false: open sky above the walls
  Rgb wall{180, 180, 180}, wall_stripe{150, 150, 150};
  Rgb floor_a{90, 90, 90}, floor_b{110, 110, 110};
  Rgb ceiling_color{200, 200, 200}, sky_horizon{190, 215, 235}, sky_top{90, 140, 210};
  float floor_tile = 1.0f;   // checker size on the floor, metres
  float wall_stripe_every = 1.0f;  // a darker vertical band on the walls every this many metres
  Vec3 light{0.4f, 0.3f, 0.866f};  // unit vector towards the light
  float ambient = 0.45f;
  std::vector<Solid> solids;
  std::vector<Sphere> spheres;
};

class Renderer {
 public:
  // Renders `scene` seen from `cam` into `out`, which must already have its size (RGB).
  void render(const Scene& scene, const Camera& cam, Image& out);

 private:
  struct View;
  void paint_column(const Scene& scene, const Camera& cam, const View& view, int c, Image& out);
  void paint_spheres(const Scene& scene, const Camera& cam, const View& view, Image& out);

  struct Hit {
    float t0, t1;  // entry and exit along the column's ray
    float nx, ny;  // entry face normal
    int solid;
  };
  std::vector<float> depth_;
  std::vector<float> row_slope_;
  std::vector<Hit> hits_;
};

// A top-down picture of a scene (for people): floor, walls, solids, spheres, the agent as a
// circle with a heading line, and an optional trail of past positions.
struct MapMarker {
  float x = 0, y = 0, yaw = 0, radius = 0.2f;
  Rgb color{255, 255, 255};
};
Image render_top_down(const Scene& scene, const MapMarker& agent, const std::vector<Vec3>& trail,
                      int pixels_per_metre, int highlight_sphere = -1, int highlight_solid = -1);

}  // namespace glider::envs
