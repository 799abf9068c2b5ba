// Tests of src/render: coverage counts under the top-left rule, a golden mask from an
// independent per-pixel point-in-triangle test, depth order, perspective-correct barycentrics,
// vertex visibility, texture extraction / synthetic image round trip (Eqs. 3.12, 3.13), overlays.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "core/prng.h"
#include "core/thread_pool.h"
#include "flow/vertex_targets.h"
#include "render/overlay.h"
#include "render/raster.h"
#include "render/texture.h"
#include "support.h"

using namespace mtc;
using namespace mtc::render;

namespace {

constexpr int kW = 64, kH = 48;
// Barycentric reconstruction: vertex snapping moves projections by <= 1/512 px.
constexpr double kRayTolPx = 5e-3;
// Depth: the same snapping times the depth gradient of a slanted plane (~0.1 m/px here).
constexpr double kDepthRelTol = 1e-4;
// Golden mask: pixel centres closer than this to an edge are ambiguous (snapping) and skipped.
constexpr double kEdgeBandPx = 1e-2;

PinholeCamera test_camera() {
  PinholeCamera c;
  c.fx = 80;
  c.fy = 90;
  c.cx = 31.25;
  c.cy = 23.5;
  c.width = kW;
  c.height = kH;
  return c;
}

// Back-projects pixel (u, v) to depth z in the camera frame.
void unproject(const PinholeCamera& c, double u, double v, double z, double* X) {
  X[0] = (u - c.cx) * z / c.fx;
  X[1] = (v - c.cy) * z / c.fy;
  X[2] = z;
}

struct Scene {
  std::vector<double> v;
  std::vector<int32_t> t;
  int add(const PinholeCamera& c, double u, double w, double z) {
    double X[3];
    unproject(c, u, w, z, X);
    v.insert(v.end(), X, X + 3);
    return int(v.size() / 3 - 1);
  }
  void tri(int a, int b, int c) { t.insert(t.end(), {a, b, c}); }
  MeshView view() const { return MeshView{v.data(), int(v.size() / 3), t.data(), int(t.size() / 3)}; }
  MeshView one(int k) const { return MeshView{v.data(), int(v.size() / 3), t.data() + 3 * k, 1}; }
};

int count_covered(const Rasterizer& r) {
  int n = 0;
  for (int i = 0; i < r.width() * r.height(); ++i) n += r.triangle_ids()[i] >= 0;
  return n;
}

}  // namespace

// ---- The stage-3 image chain on a rigid textured surface with known motion (paper Sec. 3.4):
// T_i = T(I_i, M_i) (Eq. 3.12), synthetic R(M^_{i+1}, T_i) at a jittered estimate M^_{i+1}
// (Eq. 3.13), Farneback flow synthetic -> I_{i+1}, destinations v'_n of the visible vertices:
// they must land on the true projections, undoing the jitter.
namespace {

// Seeded value noise in [0, 255] with octaves of CELLS px cells, smooth-step interpolated.
struct ValueNoise {
  std::vector<double> grid[3];
  int n[3] = {0, 0, 0};
  explicit ValueNoise(uint64_t seed) {
    Prng rng(seed);
    const int sizes[3] = {9, 17, 33};
    for (int o = 0; o < 3; ++o) {
      n[o] = sizes[o];
      grid[o].resize(size_t(n[o]) * n[o]);
      for (double& v : grid[o]) v = rng.uniform();
    }
  }
  double at(double u, double v) const {  // u, v in [0, 1]
    double s = 0, amp = 0.5, tot = 0;
    for (int o = 0; o < 3; ++o, amp *= 0.6) {
      const double x = u * (n[o] - 1), y = v * (n[o] - 1);
      const int x0 = std::min(int(x), n[o] - 2), y0 = std::min(int(y), n[o] - 2);
      double ax = x - x0, ay = y - y0;
      ax = ax * ax * (3 - 2 * ax);
      ay = ay * ay * (3 - 2 * ay);
      const double* g = grid[o].data();
      const double top = (1 - ax) * g[y0 * n[o] + x0] + ax * g[y0 * n[o] + x0 + 1];
      const double bot = (1 - ax) * g[(y0 + 1) * n[o] + x0] + ax * g[(y0 + 1) * n[o] + x0 + 1];
      s += amp * ((1 - ay) * top + ay * bot);
      tot += amp;
    }
    return 255 * s / tot;
  }
};

// Rigid pose: rotation by ANGLE (rad) about the camera-frame y axis through (0, 0, 2), then shift.
void pose(const std::vector<double>& rest, double angle, const double t[3], std::vector<double>* out) {
  out->resize(rest.size());
  const double c = std::cos(angle), s = std::sin(angle);
  for (size_t i = 0; i < rest.size(); i += 3) {
    const double x = rest[i], y = rest[i + 1], z = rest[i + 2] - 2.0;
    (*out)[i] = c * x + s * z + t[0];
    (*out)[i + 1] = y + t[1];
    (*out)[i + 2] = -s * x + c * z + 2.0 + t[2];
  }
}

// A bent sheet (a section of a vertical cylinder, camera frame, metres): GX x GY quads of two
// triangles over the angle span BEND (rad), radius R, height H, axis at x = 0, z = 2 + DZ; UVs
// span [0, 1]^2 with u along the bend.
void bent_sheet(int gx, int gy, double bend, double r, double h, double dz, std::vector<double>* V,
                std::vector<float>* UV, std::vector<int32_t>* T) {
  for (int j = 0; j <= gy; ++j)
    for (int i = 0; i <= gx; ++i) {
      const double s = double(i) / gx, t = double(j) / gy, ang = (s - 0.5) * bend;
      V->insert(V->end(), {r * std::sin(ang), (t - 0.5) * h, 2.0 - r * std::cos(ang) + dz});
      UV->insert(UV->end(), {float(s), float(t)});
    }
  for (int j = 0; j < gy; ++j)
    for (int i = 0; i < gx; ++i) {
      const int a = j * (gx + 1) + i, b = a + 1, c = a + gx + 1, d = c + 1;
      T->insert(T->end(), {a, b, d, a, d, c});
    }
}

// R_TEX sized W x H and drawn with MESH (T_i's raster), R with MESH2 (the next frame's).
void rasterize_pair(const PinholeCamera& cam, int w, int h, const MeshView& mesh, const MeshView& mesh2,
                    Rasterizer* r_tex, Rasterizer* r) {
  REQUIRE(r_tex->init(w, h, mesh.num_vertices).ok());
  REQUIRE(r->init(w, h, mesh2.num_vertices).ok());
  REQUIRE(r_tex->rasterize(cam, mesh).ok());
  REQUIRE(r->rasterize(cam, mesh2).ok());
}

// The 24x18-cell bent sheet of the SSE2 / depth-only tests (120x90 image) at rest (V) and moved
// by pose(0.15, (0.03, -0.02, 0.05)) (V2), with its UVs and triangles.
struct SheetPair {
  static constexpr int kIw = 120, kIh = 90;
  PinholeCamera cam = PinholeCamera::default_for(kIw, kIh);
  std::vector<double> V, V2;
  std::vector<float> UV;
  std::vector<int32_t> T;
  int nv = 0, nt = 0;
  SheetPair() {
    bent_sheet(24, 18, 2.0, 0.5, 0.8, 0.0, &V, &UV, &T);
    nv = int(V.size() / 3), nt = int(T.size() / 3);
    const double shift[3] = {0.03, -0.02, 0.05};
    pose(V, 0.15, shift, &V2);
  }
};

}  // namespace

TEST_SUITE("render") {

TEST_CASE("a rectangle covers exactly the pixel centres inside it, each once") {
  const PinholeCamera cam = test_camera();
  Rasterizer r;
  REQUIRE(r.init(kW, kH, 16).ok());
  struct Case {
    double x0, y0, x1, y1;
    int expected;  // number of integer (i, j) with x0 <= i + 0.5 < x1 and y0 <= j + 0.5 < y1 (top-left rule)
  };
  // Integer corners: centres never on an edge; 20 x 10. Fractional corners: columns 10..40
  // (31) x rows 6..24 (19). Corners on pixel centres: left/top edges are in, right/bottom out:
  // x centres 5.5..14.5 (10) x y centres 3.5..10.5 (8).
  const Case cases[] = {{10, 10, 30, 20, 200}, {10.3, 5.7, 40.8, 25.2, 31 * 19}, {5.5, 3.5, 15.5, 11.5, 10 * 8}};
  for (const Case& cs : cases) {
    Scene s;
    const int a = s.add(cam, cs.x0, cs.y0, 2.0), b = s.add(cam, cs.x1, cs.y0, 2.0);
    const int c = s.add(cam, cs.x1, cs.y1, 2.0), d = s.add(cam, cs.x0, cs.y1, 2.0);
    s.tri(a, b, c);
    s.tri(a, c, d);
    REQUIRE(r.rasterize(cam, s.one(0)).ok());
    const int n0 = count_covered(r);
    REQUIRE(r.rasterize(cam, s.one(1)).ok());
    const int n1 = count_covered(r);
    REQUIRE(r.rasterize(cam, s.view()).ok());
    CHECK(count_covered(r) == cs.expected);
    CHECK(r.num_covered() == cs.expected);
    CHECK(n0 + n1 == cs.expected);  // the shared diagonal is covered once, not twice or never
  }
}

TEST_CASE("a triangle fan around a pixel centre covers every pixel exactly once") {
  const PinholeCamera cam = test_camera();
  Rasterizer r;
  REQUIRE(r.init(kW, kH, 64).ok());
  Scene s;
  const int centre = s.add(cam, 30.5, 20.5, 3.0);  // on a pixel centre, so every edge passes through one
  const int kSpokes = 12;
  int first = -1, prev = -1;
  for (int k = 0; k < kSpokes; ++k) {
    const double ang = 2 * M_PI * k / kSpokes + 0.1;
    const int v = s.add(cam, 30.5 + 14 * std::cos(ang), 20.5 + 14 * std::sin(ang), 3.0 + 0.05 * k);
    if (prev >= 0) s.tri(centre, prev, v);
    if (first < 0) first = v;
    prev = v;
  }
  s.tri(centre, prev, first);
  // Axis-aligned spokes through pixel centres exercise the horizontal/vertical tie cases too.
  const int up = s.add(cam, 30.5, 2.5, 3.0), right = s.add(cam, 50.5, 20.5, 3.0);
  s.tri(centre, up, right);
  int sum = 0;
  std::vector<int> per_pixel(kW * kH, 0);
  for (int k = 0; k < kSpokes; ++k) {
    REQUIRE(r.rasterize(cam, s.one(k)).ok());
    sum += count_covered(r);
    for (int i = 0; i < kW * kH; ++i) per_pixel[i] += r.triangle_ids()[i] >= 0;
  }
  REQUIRE(r.rasterize(cam, MeshView{s.v.data(), int(s.v.size() / 3), s.t.data(), kSpokes}).ok());
  const int uni = count_covered(r);
  CHECK(sum == uni);
  int max_cover = 0;
  for (int c : per_pixel) max_cover = std::max(max_cover, c);
  CHECK(max_cover == 1);
  CHECK(uni > 400);
  // The extra triangle with axis-aligned edges through pixel centres: its top edge (y = 2.5)
  // is included, and the vertical edge x = 30.5 from (30.5, 2.5) to (30.5, 20.5) is a left edge.
  REQUIRE(r.rasterize(cam, s.one(kSpokes)).ok());
  CHECK(r.triangle_ids()[2 * kW + 30] == -1);   // centre (30.5, 2.5) is a vertex: top-left edge pixel
  CHECK(r.triangle_ids()[10 * kW + 30] >= 0);   // on the left edge -> covered
}

TEST_CASE("golden mask: random triangles match an analytic point-in-triangle test") {
  const PinholeCamera cam = test_camera();
  Rasterizer r;
  REQUIRE(r.init(kW, kH, 3).ok());
  Prng rng(1234);
  int compared = 0, mismatched = 0, inside_total = 0;
  for (int trial = 0; trial < 200; ++trial) {
    double P[3][2];
    Scene s;
    for (int k = 0; k < 3; ++k) {
      P[k][0] = rng.uniform(-10, kW + 10);
      P[k][1] = rng.uniform(-10, kH + 10);
      s.add(cam, P[k][0], P[k][1], rng.uniform(1, 5));
    }
    s.tri(0, 1, 2);
    REQUIRE(r.rasterize(cam, s.view()).ok());
    // Independent test: signed distances of the pixel centre to the three edges, in doubles.
    const double area = (P[1][0] - P[0][0]) * (P[2][1] - P[0][1]) - (P[1][1] - P[0][1]) * (P[2][0] - P[0][0]);
    if (std::fabs(area) < 1.0) continue;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        bool ambiguous = false, inside = true;
        for (int k = 0; k < 3; ++k) {
          const double* a = P[k];
          const double* b = P[(k + 1) % 3];
          const double e = ((b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0])) * (area > 0 ? 1 : -1);
          const double d = e / std::hypot(b[0] - a[0], b[1] - a[1]);
          if (std::fabs(d) < kEdgeBandPx) ambiguous = true;
          if (d < 0) inside = false;
        }
        if (ambiguous) continue;
        ++compared;
        inside_total += inside;
        mismatched += inside != (r.triangle_ids()[y * kW + x] == 0);
      }
  }
  CHECK(compared > 200000);
  CHECK(inside_total > 20000);
  CHECK(mismatched == 0);
}

TEST_CASE("barycentrics_2d recomputes rasterize_2d's weights bit for bit; the weights rebuild the pixel centre") {
  Prng rng(77);
  std::vector<int32_t> ids(size_t(kW) * kH), ids_only(ids.size());
  std::vector<float> bary(3 * ids.size());
  int covered = 0, differ = 0, far = 0;
  for (int trial = 0; trial < 300; ++trial) {
    double P[3][2];
    for (int k = 0; k < 3; ++k) P[k][0] = rng.uniform(-10, kW + 10), P[k][1] = rng.uniform(-10, kH + 10);
    std::fill(ids.begin(), ids.end(), -1);
    std::fill(ids_only.begin(), ids_only.end(), -1);
    rasterize_2d(P[0], P[1], P[2], 5, kW, kH, ids.data(), bary.data());
    rasterize_2d(P[0], P[1], P[2], 5, kW, kH, ids_only.data(), nullptr);  // ids alone: the same coverage
    REQUIRE(ids == ids_only);
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const size_t p = size_t(y) * kW + x;
        if (ids[p] < 0) continue;
        ++covered;
        float b[3];
        barycentrics_2d(P[0], P[1], P[2], x, y, b);
        differ += std::memcmp(b, &bary[3 * p], sizeof b) != 0;
        // Affine weights of the (snapped) corners: they rebuild the pixel centre within the snapping.
        const double u = b[0] * P[0][0] + b[1] * P[1][0] + b[2] * P[2][0];
        const double v = b[0] * P[0][1] + b[1] * P[1][1] + b[2] * P[2][1];
        far += std::hypot(u - (x + 0.5), v - (y + 0.5)) > 0.05;
      }
  }
  CHECK(covered > 20000);
  CHECK(differ == 0);
  CHECK(far == 0);
}

TEST_CASE("depth order of overlapping triangles does not depend on drawing order") {
  const PinholeCamera cam = test_camera();
  Rasterizer r;
  REQUIRE(r.init(kW, kH, 16).ok());
  for (int order = 0; order < 2; ++order) {
    Scene s;
    const double zs[2] = {order ? 1.5 : 2.5, order ? 2.5 : 1.5};  // triangle 0 far in order 0
    for (int k = 0; k < 2; ++k) {
      const double ox = k * 12;
      const int a = s.add(cam, 5 + ox, 5, zs[k]), b = s.add(cam, 40 + ox, 8, zs[k]), c = s.add(cam, 12 + ox, 40, zs[k]);
      s.tri(a, b, c);
    }
    REQUIRE(r.rasterize(cam, s.view()).ok());
    const int near_tri = zs[0] < zs[1] ? 0 : 1;
    // (25.5, 15.5) lies in both triangles (checked through each alone).
    const int p = 15 * kW + 25;
    REQUIRE(r.rasterize(cam, s.one(0)).ok());
    REQUIRE(r.triangle_ids()[p] == 0);
    REQUIRE(r.rasterize(cam, s.one(1)).ok());
    REQUIRE(r.triangle_ids()[p] == 0);
    REQUIRE(r.rasterize(cam, s.view()).ok());
    CHECK(r.triangle_ids()[p] == near_tri);
    CHECK(r.depth()[p] == doctest::Approx(std::min(zs[0], zs[1])).epsilon(1e-6));
    // Where only one triangle is, it is there whatever its depth.
    CHECK(r.triangle_ids()[8 * kW + 8] == 0);
  }
}

TEST_CASE("perspective-correct barycentrics reconstruct the surface point on the pixel ray") {
  const PinholeCamera cam = test_camera();
  Rasterizer r;
  REQUIRE(r.init(kW, kH, 3).ok());
  // A strongly slanted triangle: depth 1 m to 6 m across the image.
  const double X[3][3] = {{-0.4, -0.3, 1.0}, {2.4, -0.2, 6.0}, {0.1, 1.6, 3.0}};
  std::vector<double> v(&X[0][0], &X[0][0] + 9);
  const int32_t t[3] = {0, 1, 2};
  REQUIRE(r.rasterize(cam, MeshView{v.data(), 3, t, 1}).ok());
  // Plane of the triangle, for the analytic depth along each ray.
  const double e1[3] = {X[1][0] - X[0][0], X[1][1] - X[0][1], X[1][2] - X[0][2]};
  const double e2[3] = {X[2][0] - X[0][0], X[2][1] - X[0][1], X[2][2] - X[0][2]};
  const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
  const double nd = n[0] * X[0][0] + n[1] * X[0][1] + n[2] * X[0][2];
  int checked = 0;
  double worst_px = 0, worst_z = 0, worst_sum = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const int p = y * kW + x;
      if (r.triangle_ids()[p] != 0) continue;
      const float* b = r.barycentrics() + 3 * p;
      double P[3] = {0, 0, 0};
      for (int k = 0; k < 3; ++k)
        for (int d = 0; d < 3; ++d) P[d] += b[k] * X[k][d];
      double uv[2];
      cam.project(P, uv);
      worst_px = std::max({worst_px, std::fabs(uv[0] - (x + 0.5)), std::fabs(uv[1] - (y + 0.5))});
      // Ray through the pixel centre: (a, c, 1) * z; intersect with the plane n.X = nd.
      const double ax = (x + 0.5 - cam.cx) / cam.fx, ay = (y + 0.5 - cam.cy) / cam.fy;
      const double z = nd / (n[0] * ax + n[1] * ay + n[2]);
      worst_z = std::max(worst_z, std::fabs(r.depth()[p] - z) / z);
      worst_sum = std::max(worst_sum, std::fabs(double(b[0]) + b[1] + b[2] - 1));
      ++checked;
    }
  CHECK(checked > 300);
  CHECK(worst_px < kRayTolPx);
  CHECK(worst_z < kDepthRelTol);
  CHECK(worst_sum < 1e-6);
}

TEST_CASE("rasterize with a pool (row bands in parallel) writes the same buffers as without") {
  const PinholeCamera cam = test_camera();
  // Overlapping random triangles at random depths, some partly off-screen.
  Scene s;
  Prng rng(7);
  for (int k = 0; k < 60; ++k) {
    int idx[3];
    for (int c = 0; c < 3; ++c) idx[c] = s.add(cam, -8 + 80 * rng.uniform(), -6 + 60 * rng.uniform(), 1 + 3 * rng.uniform());
    s.tri(idx[0], idx[1], idx[2]);
  }
  ThreadPool pool(2);
  Rasterizer a, b;
  REQUIRE(a.init(kW, kH, 256).ok());
  REQUIRE(b.init(kW, kH, 256).ok());
  for (int cull = 0; cull < 2; ++cull) {
    RasterOptions o;
    o.cull_back_faces = cull == 1;
    REQUIRE(a.rasterize(cam, s.view(), o).ok());
    REQUIRE(b.rasterize(cam, s.view(), o, &pool).ok());
    CHECK(a.num_covered() > 300);
    CHECK(a.num_covered() == b.num_covered());
    CHECK(std::memcmp(a.triangle_ids(), b.triangle_ids(), sizeof(int32_t) * kW * kH) == 0);
    CHECK(std::memcmp(a.depth(), b.depth(), sizeof(float) * kW * kH) == 0);
    CHECK(std::memcmp(a.barycentrics(), b.barycentrics(), sizeof(float) * 3 * kW * kH) == 0);
    CHECK(std::memcmp(a.vertex_visible(), b.vertex_visible(), size_t(s.v.size() / 3)) == 0);
    int ra[4], rb[4];
    a.covered_bounds(&ra[0], &ra[1], &ra[2], &ra[3]);
    b.covered_bounds(&rb[0], &rb[1], &rb[2], &rb[3]);
    for (int k = 0; k < 4; ++k) CHECK(ra[k] == rb[k]);
  }
}

TEST_CASE("back-face culling: facing decided as the 3D normal says; a closed cube keeps its pixels") {
  const PinholeCamera cam = test_camera();
  // A cube of half-size 0.4 m at z = 3 m, turned about two axes so that three faces show.
  Scene s;
  const double ca = std::cos(0.5), sa = std::sin(0.5), cb = std::cos(0.7), sb = std::sin(0.7);
  for (int k = 0; k < 8; ++k) {
    const double p[3] = {k & 1 ? 0.4 : -0.4, k & 2 ? 0.4 : -0.4, k & 4 ? 0.4 : -0.4};
    const double q[3] = {ca * p[0] + sa * p[2], p[1], -sa * p[0] + ca * p[2]};  // about y
    s.v.insert(s.v.end(), {q[0], cb * q[1] - sb * q[2], sb * q[1] + cb * q[2] + 3.0});  // about x
  }
  const int quads[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
  const double centre[3] = {0, 0, 3.0};
  // Reference facing from the 3D geometry alone: wind each triangle outwards (normal away from the
  // cube's centre), then it is a front face when the normal points towards the camera.
  std::vector<bool> facing;
  for (const auto& f : quads)
    for (int h = 0; h < 2; ++h) {
      int a = f[0], b = f[1 + h], c = f[2 + h];
      const double* A = &s.v[3 * a];
      const double* B = &s.v[3 * b];
      const double* C = &s.v[3 * c];
      const double e1[3] = {B[0] - A[0], B[1] - A[1], B[2] - A[2]}, e2[3] = {C[0] - A[0], C[1] - A[1], C[2] - A[2]};
      const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
      double out = 0, view = 0;
      for (int d = 0; d < 3; ++d) out += n[d] * ((A[d] + B[d] + C[d]) / 3 - centre[d]), view += n[d] * A[d];
      if (out < 0) std::swap(b, c), view = -view;
      s.tri(a, b, c);
      facing.push_back(view < 0);
    }
  Rasterizer r;
  REQUIRE(r.init(kW, kH, 8).ok());
  RasterOptions cull;
  cull.cull_back_faces = true;
  int n_front = 0;
  for (int t = 0; t < 12; ++t) {
    REQUIRE(r.rasterize(cam, s.one(t), cull).ok());
    const int with = count_covered(r);
    REQUIRE(r.rasterize(cam, s.one(t)).ok());
    const int without = count_covered(r);
    CHECK(without > 0);
    CHECK(with == (facing[size_t(t)] ? without : 0));
    n_front += facing[size_t(t)];
  }
  CHECK(n_front == 6);  // three faces seen
  // The whole cube: the same pixels covered, at the same depths (the nearest surface is a front
  // face along every ray; only ties at the silhouette may pick a different triangle).
  REQUIRE(r.rasterize(cam, s.view()).ok());
  const std::vector<int32_t> ids(r.triangle_ids(), r.triangle_ids() + kW * kH);
  const std::vector<float> depth(r.depth(), r.depth() + kW * kH);
  REQUIRE(r.rasterize(cam, s.view(), cull).ok());
  int covered = 0, differ = 0;
  for (int p = 0; p < kW * kH; ++p) {
    REQUIRE((ids[size_t(p)] >= 0) == (r.triangle_ids()[p] >= 0));
    if (ids[size_t(p)] < 0) continue;
    ++covered;
    differ += ids[size_t(p)] != r.triangle_ids()[p];
    CHECK(r.depth()[p] == doctest::Approx(depth[size_t(p)]).epsilon(1e-6));
    CHECK(facing[size_t(r.triangle_ids()[p])]);
  }
  CHECK(covered > 200);
  CHECK(differ == 0);
}

TEST_CASE("vertex visibility: vertices behind an occluder are hidden") {
  const PinholeCamera cam = test_camera();
  Rasterizer r;
  REQUIRE(r.init(kW, kH, 200).ok());
  Scene s;
  // Occluder: a square over pixels [20, 44) x [12, 36) at 1 m, facing the camera.
  const int a = s.add(cam, 20, 12, 1.0), b = s.add(cam, 44, 12, 1.0), c = s.add(cam, 44, 36, 1.0), d = s.add(cam, 20, 36, 1.0);
  s.tri(a, b, c);
  s.tri(a, c, d);
  // A grid of lone points (degenerate triangles are never drawn) at 3 m.
  std::vector<int> pts;
  for (int j = 0; j < 8; ++j)
    for (int i = 0; i < 10; ++i) pts.push_back(s.add(cam, 3.3 + 6 * i, 2.2 + 6 * j, 3.0));
  REQUIRE(r.rasterize(cam, s.view()).ok());
  for (int k : {a, b, c, d}) CHECK(r.vertex_visible()[k] == 1);
  int hidden = 0;
  for (int k : pts) {
    const double u = r.vertex_pixels()[2 * k], v = r.vertex_pixels()[2 * k + 1];
    const bool behind = u >= 20 && u < 44 && v >= 12 && v < 36;
    CHECK(r.vertex_visible()[k] == (behind ? 0 : 1));
    hidden += behind;
  }
  CHECK(hidden == 16);
}

TEST_CASE("bad input is refused with a message; rasterize does not allocate") {
  const PinholeCamera cam = test_camera();
  Rasterizer r;
  REQUIRE(r.init(kW, kH, 3).ok());
  const double v[9] = {0, 0, 1, 0.1, 0, 1, 0, 0.1, 1};
  const int32_t bad[3] = {0, 1, 7};
  Status st = r.rasterize(cam, MeshView{v, 3, bad, 1});
  CHECK(!st.ok());
  CHECK(st.message().find("vertex 7") != std::string::npos);
  const int32_t bad2[6] = {0, 1, 2, 2, -1, 0};  // the second triangle, a negative index
  st = r.rasterize(cam, MeshView{v, 3, bad2, 2});
  CHECK(!st.ok());
  CHECK(st.message().find("triangle 1 refers to vertex -1") != std::string::npos);
  for (int pos = 0; pos < 15; ++pos)  // every position of the 4-wide check and its scalar tail
    for (int badv : {-1, 3, 1 << 30}) {
      int32_t tris[15] = {0, 1, 2, 2, 1, 0, 0, 2, 1, 1, 0, 2, 2, 0, 1};
      tris[pos] = badv;
      st = r.rasterize(cam, MeshView{v, 3, tris, 5});
      CHECK(!st.ok());
      const std::string want = "triangle " + std::to_string(pos / 3) + " refers to vertex " + std::to_string(badv);
      CHECK(st.message().find(want) != std::string::npos);
    }
  PinholeCamera big = cam;
  big.width = 2 * kW;
  st = r.rasterize(big, MeshView{v, 3, bad, 0});
  CHECK(!st.ok());
  CHECK(st.message().find("planned") != std::string::npos);
  const int32_t ok[3] = {0, 1, 2};
  mtc_test::AllocCounter ac;
  for (int i = 0; i < 5; ++i) REQUIRE(r.rasterize(cam, MeshView{v, 3, ok, 1}).ok());
  CHECK(ac.count() == 0);
}

TEST_CASE("texture round trip: render a textured surface, extract T (Eq. 3.12), re-render (Eq. 3.13)") {
  // A bent sheet (half cylinder, axis vertical, bulging toward the camera) with a grid UV map.
  constexpr int kGx = 40, kGy = 30, kIw = 160, kIh = 120, kAw = 128, kAh = 128;
  // Tolerances on interior pixels (8-bit grey levels): two bilinear resamplings of a smooth pattern.
  constexpr double kMeanTol = 1.5, kMaxTol = 8.0;
  PinholeCamera cam = PinholeCamera::default_for(kIw, kIh);
  std::vector<double> V;
  std::vector<float> UV;
  std::vector<int32_t> T;
  bent_sheet(kGx, kGy, 2.2, 0.5, 0.8, 0.0, &V, &UV, &T);
  const int nv = int(V.size() / 3), nt = int(T.size() / 3);
  const MeshView mesh{V.data(), nv, T.data(), nt};
  TextureMapper tm;
  REQUIRE(tm.init(kAw, kAh, 3, nt, T.data(), nv, UvView{UV.data(), nv, nullptr}).ok());
  TextureAtlas truth;
  tm.make_atlas(&truth);
  for (int y = 0; y < kAh; ++y)
    for (int x = 0; x < kAw; ++x) {
      const double u = (x + 0.5) / kAw, v = (y + 0.5) / kAh;
      truth.color.at(x, y, 0) = float(128 + 90 * std::sin(2 * M_PI * 3 * u) * std::cos(2 * M_PI * 2 * v));
      truth.color.at(x, y, 1) = float(128 + 100 * std::sin(2 * M_PI * (2 * u + 1.5 * v)));
      truth.color.at(x, y, 2) = float(60 + 150 * v);
      truth.valid.at(x, y) = 1;
    }
  Rasterizer r;
  REQUIRE(r.init(kIw, kIh, nv).ok());
  REQUIRE(r.rasterize(cam, mesh).ok());
  ImageU8 image, again, mask;
  REQUIRE(tm.render(r, truth, nullptr, &image, &mask).ok());
  TextureAtlas got;
  tm.make_atlas(&got);
  REQUIRE(tm.extract(image, cam, mesh, r, &got).ok());
  CHECK(got.num_valid > kAw * kAh / 2);
  REQUIRE(tm.render(r, got, nullptr, &again, nullptr).ok());
  {  // the same with a thread pool: byte-identical
    ThreadPool pool(3);
    TextureMapper tp;
    REQUIRE(tp.init(kAw, kAh, 3, nt, T.data(), nv, UvView{UV.data(), nv, nullptr}, &pool).ok());
    TextureAtlas got_p;
    tp.make_atlas(&got_p);
    REQUIRE(tp.extract(image, cam, mesh, r, &got_p).ok());
    CHECK(got_p.num_valid == got.num_valid);
    CHECK(std::equal(got.color.data(), got.color.data() + got.color.size(), got_p.color.data()));
    CHECK(std::equal(got.valid.data(), got.valid.data() + got.valid.size(), got_p.valid.data()));
    ImageU8 again_p;
    REQUIRE(tp.render(r, got_p, nullptr, &again_p, nullptr).ok());
    CHECK(std::equal(again.data(), again.data() + again.size(), again_p.data()));
  }
  double sum = 0, worst = 0;
  int n = 0;
  for (int y = 2; y < kIh - 2; ++y)
    for (int x = 2; x < kIw - 2; ++x) {
      bool interior = true;
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) interior = interior && r.triangle_ids()[(y + dy) * kIw + x + dx] >= 0;
      if (!interior) continue;
      for (int k = 0; k < 3; ++k) {
        const double d = std::fabs(double(image.at(x, y, k)) - again.at(x, y, k));
        sum += d;
        worst = std::max(worst, d);
        ++n;
      }
    }
  MESSAGE("texture round trip: " << n / 3 << " interior pixels, mean |diff| " << sum / n << ", max " << worst);
  CHECK(n > 3 * 4000);
  CHECK(sum / n < kMeanTol);
  CHECK(worst < kMaxTol);
}

TEST_CASE("texture extraction skips texels hidden behind an occluder") {
  constexpr int kIw = 80, kIh = 60, kA = 32;
  PinholeCamera cam = PinholeCamera::default_for(kIw, kIh);
  // Sheet 0: far (3 m) square covering the whole view; sheet 1: near (1 m) small square in front.
  std::vector<double> V;
  std::vector<float> UV;
  auto quad = [&](double u0, double v0, double u1, double v1, double z, float su0, float sv0, float su1, float sv1) {
    double X[3];
    const double c[4][2] = {{u0, v0}, {u1, v0}, {u1, v1}, {u0, v1}};
    const float t[4][2] = {{su0, sv0}, {su1, sv0}, {su1, sv1}, {su0, sv1}};
    for (int k = 0; k < 4; ++k) {
      unproject(cam, c[k][0], c[k][1], z, X);
      V.insert(V.end(), X, X + 3);
      UV.insert(UV.end(), {t[k][0], t[k][1]});
    }
  };
  quad(0, 0, kIw, kIh, 3.0, 0.f, 0.f, 0.5f, 1.f);    // far sheet -> left half of the atlas
  quad(30, 20, 50, 40, 1.0, 0.5f, 0.f, 1.f, 1.f);    // near sheet -> right half
  const int32_t T[12] = {0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7};
  const MeshView mesh{V.data(), 8, T, 4};
  TextureMapper tm;
  REQUIRE(tm.init(kA, kA, 1, 4, T, 8, UvView{UV.data(), 8, nullptr}).ok());
  Rasterizer r;
  REQUIRE(r.init(kIw, kIh, 8).ok());
  REQUIRE(r.rasterize(cam, mesh).ok());
  ImageU8 img(kIw, kIh, 1);
  for (int y = 0; y < kIh; ++y)
    for (int x = 0; x < kIw; ++x) img.at(x, y) = uint8_t((x * 3 + y) & 255);
  TextureAtlas at;
  tm.make_atlas(&at);
  REQUIRE(tm.extract(img, cam, mesh, r, &at).ok());
  // Far-sheet texel whose surface point projects to image (40, 30) (inside the occluder):
  // atlas x = 40/80 * 16 = 8, y = 30/60 * 32 = 16 -> hidden; texel (2, 2) -> visible.
  CHECK(at.valid.at(8, 16) == 0);
  CHECK(at.valid.at(2, 2) == 1);
  // Every near-sheet texel is visible.
  int near_valid = 0;
  for (int y = 0; y < kA; ++y)
    for (int x = kA / 2; x < kA; ++x) near_valid += at.valid.at(x, y);
  CHECK(near_valid == kA * kA / 2);
  // The visible far texel holds the image colour at its projection (bilinear).
  const double u = (2 + 0.5) / 16 * kIw, v = (2 + 0.5) / kA * kIh;
  float ref;
  sample_bilinear(img, u, v, &ref);
  CHECK(at.color.at(2, 2) == doctest::Approx(ref).epsilon(1e-3));
}

TEST_CASE("RGB paths of sample_bilinear and sample_atlas give the bits of the per-channel general path") {
  // The 3-channel code (stage 3's hot path) is unrolled; the 1-channel code is the general loop.
  // Channel k of a 3-channel lookup must equal, bit for bit, the lookup in channel k alone.
  constexpr int kAw = 13, kAh = 11, kIw = 17, kIh = 9, kSamples = 20000;
  Prng rng(7);
  TextureAtlas rgb, grey[3];
  rgb.color.reset(kAw, kAh, 3);
  rgb.valid.reset(kAw, kAh, 1);
  for (TextureAtlas& g : grey) g.color.reset(kAw, kAh, 1), g.valid.reset(kAw, kAh, 1);
  for (int y = 0; y < kAh; ++y)
    for (int x = 0; x < kAw; ++x) {
      const uint8_t ok = rng.uniform() < 0.6 ? 1 : 0;
      rgb.valid.at(x, y) = ok;
      for (int k = 0; k < 3; ++k) {
        const float c = float(rng.uniform(0, 255));
        rgb.color.at(x, y, k) = c;
        grey[k].color.at(x, y) = c;
        grey[k].valid.at(x, y) = ok;
      }
    }
  ImageU8 img(kIw, kIh, 3), chan[3];
  for (ImageU8& c : chan) c.reset(kIw, kIh, 1);
  for (int y = 0; y < kIh; ++y)
    for (int x = 0; x < kIw; ++x)
      for (int k = 0; k < 3; ++k) chan[k].at(x, y) = img.at(x, y, k) = uint8_t(rng.uniform(0, 256));
  int found = 0, bits_differ = 0;
  for (int s = 0; s < kSamples; ++s) {
    // Half the samples on texel / pixel grid lines (zero weights), the rest anywhere, borders included.
    double u = rng.uniform(-0.2, 1.2), v = rng.uniform(-0.2, 1.2);
    if (s % 2) u = std::floor(u * kAw * 2) / (kAw * 2), v = std::floor(v * kAh * 2) / (kAh * 2);
    float a3[3], a1[3], b3[3], b1[3];
    const bool ok3 = sample_atlas(rgb, u, v, a3);
    for (int k = 0; k < 3; ++k) {
      const bool ok1 = sample_atlas(grey[k], u, v, &a1[k]);
      REQUIRE(ok1 == ok3);
    }
    if (ok3) {
      ++found;
      bits_differ += std::memcmp(a3, a1, sizeof(a3)) != 0;
    }
    const double x = u * kIw, y = v * kIh;
    sample_bilinear(img, x, y, b3);
    for (int k = 0; k < 3; ++k) sample_bilinear(chan[k], x, y, &b1[k]);
    bits_differ += std::memcmp(b3, b1, sizeof(b3)) != 0;
  }
  CHECK(found > kSamples / 3);
  CHECK(found < kSamples);
  CHECK(bits_differ == 0);
}

TEST_CASE("extract_needed after mark_needed: the texels render reads, the same bits as a full extract") {
  // A bent sheet whose UVs span the whole atlas (pixels near its edges read texels outside it).
  constexpr int kGx = 24, kGy = 18, kIw = 120, kIh = 90, kAw = 64, kAh = 48;
  PinholeCamera cam = PinholeCamera::default_for(kIw, kIh);
  std::vector<double> V, V2;
  std::vector<float> UV;
  std::vector<int32_t> T;
  bent_sheet(kGx, kGy, 2.0, 0.5, 0.8, 0.0, &V, &UV, &T);
  const int nv = int(V.size() / 3), nt = int(T.size() / 3);
  const double shift[3] = {0.03, -0.02, 0.05};
  pose(V, 0.15, shift, &V2);  // the next frame's mesh: it reads other texels
  const MeshView mesh{V.data(), nv, T.data(), nt}, mesh2{V2.data(), nv, T.data(), nt};
  TextureMapper tm;
  REQUIRE(tm.init(kAw, kAh, 3, nt, T.data(), nv, UvView{UV.data(), nv, nullptr}).ok());
  ImageU8 image(kIw, kIh, 3), bg(kIw, kIh, 3);
  for (int y = 0; y < kIh; ++y)
    for (int x = 0; x < kIw; ++x)
      for (int k = 0; k < 3; ++k) {
        image.at(x, y, k) = uint8_t((x * (3 + k) + y * (5 - k)) & 255);
        bg.at(x, y, k) = uint8_t((x + 2 * y + 40 * k) & 255);
      }
  Rasterizer r_tex, r;
  rasterize_pair(cam, kIw, kIh, mesh, mesh2, &r_tex, &r);
  TextureAtlas full, part;
  tm.make_atlas(&full);
  tm.make_atlas(&part);
  REQUIRE(tm.extract(image, cam, mesh, r_tex, &full).ok());
  std::vector<uint8_t> need(size_t(kAw) * kAh, 0);
  tm.mark_needed(r, need.data());
  REQUIRE(tm.extract_needed(image, cam, mesh, r_tex, need.data(), &part).ok());
  int needed = 0, edge = 0, differ = 0, stray = 0, valid_needed = 0;
  for (int y = 0; y < kAh; ++y)
    for (int x = 0; x < kAw; ++x) {
      const size_t q = size_t(y) * kAw + x;
      CHECK(need[q] != 1);
      if (need[q] == 2) {
        ++needed;
        edge += x == 0 || y == 0 || x == kAw - 1 || y == kAh - 1;
        valid_needed += full.valid.data()[q];
        differ += part.valid.data()[q] != full.valid.data()[q] ||
                  (full.valid.data()[q] && std::memcmp(&part.color.data()[3 * q], &full.color.data()[3 * q], 12) != 0);
      } else {
        stray += part.valid.data()[q];
      }
    }
  CHECK(needed > 200);
  CHECK(needed < kAw * kAh);
  CHECK(edge > 0);  // the border (partial neighbourhood) case was exercised
  CHECK(differ == 0);
  CHECK(stray == 0);
  CHECK(part.num_valid == valid_needed);
  // The synthetic image from the partial atlas is the one from the full atlas, byte for byte.
  ImageU8 a, b;
  REQUIRE(tm.render(r, full, &bg, &a, nullptr).ok());
  REQUIRE(tm.render(r, part, &bg, &b, nullptr).ok());
  CHECK(std::equal(a.data(), a.data() + a.size(), b.data()));
  // render_again over an earlier render (another raster, other bounds) = a fresh render, both ways.
  for (int order = 0; order < 2; ++order) {
    const Rasterizer& first = order == 0 ? r_tex : r;
    const Rasterizer& second = order == 0 ? r : r_tex;
    ImageU8 fresh, again;
    REQUIRE(tm.render(second, full, &bg, &fresh, nullptr).ok());
    REQUIRE(tm.render(first, full, &bg, &again, nullptr).ok());
    int pb[4];
    first.covered_bounds(&pb[0], &pb[1], &pb[2], &pb[3]);
    CHECK(pb[0] < pb[2]);
    REQUIRE(tm.render_again(second, full, bg, pb, &again).ok());
    CHECK(std::equal(fresh.data(), fresh.data() + fresh.size(), again.data()));
  }
  {  // a re-render into an image of another size is refused
    ImageU8 wrong(kIw / 2, kIh, 3);
    const int pb[4] = {0, 0, kIw, kIh};
    CHECK_FALSE(tm.render_again(r, full, bg, pb, &wrong).ok());
  }
  {  // marking on a pool (row bands at once) = marking on one thread, also over earlier marks (2)
    ThreadPool pool(3);
    std::vector<uint8_t> serial = need, pooled = need;
    tm.mark_needed(r_tex, serial.data());
    tm.mark_needed(r_tex, pooled.data(), &pool);
    CHECK(std::count(serial.begin(), serial.end(), uint8_t(1)) > 0);
    CHECK(serial == pooled);
  }
  // A second extract_needed with nothing newly marked changes nothing.
  const int before = part.num_valid;
  REQUIRE(tm.extract_needed(image, cam, mesh, r_tex, need.data(), &part).ok());
  CHECK(part.num_valid == before);
}

TEST_CASE("RGB extraction and synthetic image (SSE2 lanes) give the bits of the per-channel general path") {
  // The 3-channel extract (bilinear's interior case in SSE2 lanes) and render (branch-free masked
  // atlas lookup) against the same scene through 1-channel mappers (the scalar general path), one
  // channel at a time; some texels invalidated so that the masked neighbours are exercised.
  constexpr int kIw = SheetPair::kIw, kIh = SheetPair::kIh, kAw = 64, kAh = 48;
  const SheetPair sp;
  const auto& [cam, V, V2, UV, T, nv, nt] = sp;
  const MeshView mesh{V.data(), nv, T.data(), nt}, mesh2{V2.data(), nv, T.data(), nt};
  ImageU8 image(kIw, kIh, 3), bg(kIw, kIh, 3);
  for (int y = 0; y < kIh; ++y)
    for (int x = 0; x < kIw; ++x)
      for (int k = 0; k < 3; ++k) {
        image.at(x, y, k) = uint8_t((x * (7 + k) + y * (5 - k) + x * y) & 255);
        bg.at(x, y, k) = uint8_t((x + 2 * y + 40 * k) & 255);
      }
  Rasterizer r_tex, r;
  rasterize_pair(cam, kIw, kIh, mesh, mesh2, &r_tex, &r);
  TextureMapper rgb, one;
  REQUIRE(rgb.init(kAw, kAh, 3, nt, T.data(), nv, UvView{UV.data(), nv, nullptr}).ok());
  REQUIRE(one.init(kAw, kAh, 1, nt, T.data(), nv, UvView{UV.data(), nv, nullptr}).ok());
  TextureAtlas a3, a1[3];
  rgb.make_atlas(&a3);
  REQUIRE(rgb.extract(image, cam, mesh, r_tex, &a3).ok());
  CHECK(a3.num_valid > kAw * kAh / 4);
  int invalidated = 0;
  for (size_t q = 0; q < a3.valid.size(); q += 7) invalidated += a3.valid.data()[q], a3.valid.data()[q] = 0;
  CHECK(invalidated > 50);
  ImageU8 out3, mask3;
  REQUIRE(rgb.render(r, a3, &bg, &out3, &mask3).ok());
  int differ_tex = 0, differ_px = 0, textured = 0;
  for (int k = 0; k < 3; ++k) {
    ImageU8 ch(kIw, kIh, 1), bgk(kIw, kIh, 1), out1, mask1;
    for (int y = 0; y < kIh; ++y)
      for (int x = 0; x < kIw; ++x) ch.at(x, y, 0) = image.at(x, y, k), bgk.at(x, y, 0) = bg.at(x, y, k);
    one.make_atlas(&a1[k]);
    REQUIRE(one.extract(ch, cam, mesh, r_tex, &a1[k]).ok());
    for (size_t q = 0; q < a1[k].valid.size(); ++q) {
      if (q % 7 == 0) a1[k].valid.data()[q] = 0;
      const bool d = a1[k].valid.data()[q] != a3.valid.data()[q] ||
                     (a3.valid.data()[q] && std::memcmp(&a1[k].color.data()[q], &a3.color.data()[3 * q + k], 4) != 0);
      differ_tex += d;
    }
    REQUIRE(one.render(r, a1[k], &bgk, &out1, &mask1).ok());
    for (int y = 0; y < kIh; ++y)
      for (int x = 0; x < kIw; ++x) {
        differ_px += out1.at(x, y, 0) != out3.at(x, y, k) || mask1.at(x, y, 0) != mask3.at(x, y, 0);
        textured += k == 0 && mask3.at(x, y, 0);
      }
  }
  CHECK(differ_tex == 0);
  CHECK(differ_px == 0);
  CHECK(textured > 1000);
}

TEST_CASE("the two-lane paths (SSE2, NEON) of the texture mapper give the plain paths' bytes") {
  // Reference versus optimised: the bent sheet's extract, extract_needed, synthetic image and
  // re-render with use_lanes(false) (the plain C++) and the default (SSE2 on x86-64; NEON on
  // AArch64 at the level neon, else the plain paths again), some texels invalidated so that the
  // masked neighbours of the atlas lookup are exercised.
  Prng rng(77);
  constexpr int kIw = SheetPair::kIw, kIh = SheetPair::kIh, kAw = 64, kAh = 48;
  const SheetPair sp;
  const auto& [scam, V, V2, UV, T, nv, nt] = sp;
  const MeshView mesh{V.data(), nv, T.data(), nt}, mesh2{V2.data(), nv, T.data(), nt};
  ImageU8 image(kIw, kIh, 3), bg(kIw, kIh, 3);
  for (size_t i = 0; i < image.size(); ++i) image.data()[i] = uint8_t(rng.next_u64() & 0xff), bg.data()[i] = uint8_t(i * 7);
  Rasterizer r_tex, r;
  rasterize_pair(scam, kIw, kIh, mesh, mesh2, &r_tex, &r);
  TextureMapper m[2];  // 0 plain, 1 lanes
  TextureAtlas a[2], b[2];
  ImageU8 out[2], mask[2], again[2];
  std::vector<uint8_t> need[2];
  for (int k = 0; k < 2; ++k) {
    REQUIRE(m[k].init(kAw, kAh, 3, nt, T.data(), nv, UvView{UV.data(), nv, nullptr}).ok());
    m[k].use_lanes(k == 1);
    m[k].make_atlas(&a[k]);
    m[k].make_atlas(&b[k]);
    REQUIRE(m[k].extract(image, scam, mesh, r_tex, &a[k]).ok());
    for (size_t q = 0; q < a[k].valid.size(); q += 5) a[k].valid.data()[q] = 0;  // masked neighbours
    REQUIRE(m[k].render(r, a[k], &bg, &out[k], &mask[k]).ok());
    need[k].assign(size_t(kAw) * kAh, 0);
    m[k].mark_needed(r, need[k].data());
    std::fill(b[k].valid.data(), b[k].valid.data() + b[k].valid.size(), uint8_t(0));
    REQUIRE(m[k].extract_needed(image, scam, mesh, r_tex, need[k].data(), &b[k]).ok());
    int bounds[4];
    r.covered_bounds(&bounds[0], &bounds[1], &bounds[2], &bounds[3]);
    again[k] = out[k];
    REQUIRE(m[k].render_again(r, b[k], bg, bounds, &again[k]).ok());
  }
  CHECK(a[0].num_valid > kAw * kAh / 4);
  CHECK(a[0].num_valid == a[1].num_valid);
  CHECK(std::memcmp(a[0].valid.data(), a[1].valid.data(), a[0].valid.size()) == 0);
  CHECK(std::memcmp(a[0].color.data(), a[1].color.data(), a[0].color.size() * sizeof(float)) == 0);
  CHECK(b[0].num_valid == b[1].num_valid);
  CHECK(std::memcmp(b[0].color.data(), b[1].color.data(), b[0].color.size() * sizeof(float)) == 0);
  CHECK(std::memcmp(out[0].data(), out[1].data(), out[0].size()) == 0);
  CHECK(std::memcmp(mask[0].data(), mask[1].data(), mask[0].size()) == 0);
  CHECK(std::memcmp(again[0].data(), again[1].data(), again[0].size()) == 0);
  int textured = 0;
  for (size_t i = 0; i < mask[0].size(); ++i) textured += mask[0].data()[i];
  CHECK(textured > 1000);
}

TEST_CASE("a depth-only rasterization writes the full one's depth, count and bounds, and extraction from it is the same") {
  constexpr int kIw = SheetPair::kIw, kIh = SheetPair::kIh, kAw = 64, kAh = 48;
  const SheetPair sp;
  const auto& [cam, V, V2, UV, T, nv, nt] = sp;
  std::vector<int32_t> Tf = T;  // the other winding: front faces under culling
  for (int t = 0; t < nt; ++t) std::swap(Tf[3 * t + 1], Tf[3 * t + 2]);
  ImageU8 image(kIw, kIh, 3);
  for (int y = 0; y < kIh; ++y)
    for (int x = 0; x < kIw; ++x)
      for (int k = 0; k < 3; ++k) image.at(x, y, k) = uint8_t((x * (3 + k) + y * (5 - k)) & 255);
  for (int cull = 0; cull < 2; ++cull) {
    CAPTURE(cull);
    const int32_t* tris = cull ? Tf.data() : T.data();
    const MeshView mesh{V.data(), nv, tris, nt}, mesh2{V2.data(), nv, tris, nt};
    RasterOptions full_opt, depth_opt;
    full_opt.cull_back_faces = depth_opt.cull_back_faces = cull == 1;
    depth_opt.depth_only = true;
    Rasterizer full, zonly;
    REQUIRE(full.init(kIw, kIh, nv).ok());
    REQUIRE(zonly.init(kIw, kIh, nv).ok());
    // zonly first draws another mesh fully, so its depth-only pass also clears what that wrote.
    REQUIRE(zonly.rasterize(cam, mesh2, full_opt).ok());
    REQUIRE(full.rasterize(cam, mesh, full_opt).ok());
    REQUIRE(zonly.rasterize(cam, mesh, depth_opt).ok());
    const size_t np = size_t(kIw) * kIh;
    CHECK(full.num_covered() > 1000);
    CHECK(zonly.num_covered() == full.num_covered());
    CHECK(std::memcmp(full.depth(), zonly.depth(), np * sizeof(float)) == 0);
    int fb[4], zb[4];
    full.covered_bounds(&fb[0], &fb[1], &fb[2], &fb[3]);
    zonly.covered_bounds(&zb[0], &zb[1], &zb[2], &zb[3]);
    CHECK(std::equal(fb, fb + 4, zb));
    CHECK(std::all_of(zonly.triangle_ids(), zonly.triangle_ids() + np, [](int32_t t) { return t == -1; }));
    CHECK(std::all_of(zonly.barycentrics(), zonly.barycentrics() + 3 * np, [](float b) { return b == 0.f; }));
    CHECK(std::all_of(zonly.vertex_visible(), zonly.vertex_visible() + nv, [](uint8_t v) { return v == 0; }));
    TextureMapper tm;
    REQUIRE(tm.init(kAw, kAh, 3, nt, tris, nv, UvView{UV.data(), nv, nullptr}).ok());
    TextureAtlas a, b;
    tm.make_atlas(&a);
    tm.make_atlas(&b);
    REQUIRE(tm.extract(image, cam, mesh, full, &a).ok());
    REQUIRE(tm.extract(image, cam, mesh, zonly, &b).ok());
    CHECK(a.num_valid > 500);
    CHECK(a.num_valid == b.num_valid);
    CHECK(std::memcmp(a.valid.data(), b.valid.data(), a.valid.size()) == 0);
    CHECK(std::memcmp(a.color.data(), b.color.data(), a.color.size() * sizeof(float)) == 0);
    // A full rasterization after the depth-only one is a fresh one.
    Rasterizer fresh;
    REQUIRE(fresh.init(kIw, kIh, nv).ok());
    REQUIRE(fresh.rasterize(cam, mesh2, full_opt).ok());
    REQUIRE(zonly.rasterize(cam, mesh2, full_opt).ok());
    CHECK(std::memcmp(fresh.triangle_ids(), zonly.triangle_ids(), np * sizeof(int32_t)) == 0);
    CHECK(std::memcmp(fresh.barycentrics(), zonly.barycentrics(), 3 * np * sizeof(float)) == 0);
    CHECK(std::memcmp(fresh.depth(), zonly.depth(), np * sizeof(float)) == 0);
    CHECK(std::memcmp(fresh.vertex_visible(), zonly.vertex_visible(), size_t(nv)) == 0);
    // Two depth-only passes in a row (the second resets depth alone: ids are still clean after the
    // first), then a full one: again a fresh one's buffers.
    REQUIRE(zonly.rasterize(cam, mesh, depth_opt).ok());
    REQUIRE(zonly.rasterize(cam, mesh2, depth_opt).ok());
    CHECK(std::all_of(zonly.triangle_ids(), zonly.triangle_ids() + np, [](int32_t t) { return t == -1; }));
    CHECK(std::all_of(zonly.barycentrics(), zonly.barycentrics() + 3 * np, [](float b) { return b == 0.f; }));
    REQUIRE(zonly.rasterize(cam, mesh, full_opt).ok());
    REQUIRE(fresh.init(kIw, kIh, nv).ok());
    REQUIRE(fresh.rasterize(cam, mesh, full_opt).ok());
    CHECK(std::memcmp(fresh.triangle_ids(), zonly.triangle_ids(), np * sizeof(int32_t)) == 0);
    CHECK(std::memcmp(fresh.barycentrics(), zonly.barycentrics(), 3 * np * sizeof(float)) == 0);
    CHECK(std::memcmp(fresh.depth(), zonly.depth(), np * sizeof(float)) == 0);
  }
}

TEST_CASE("a rasterization after a larger or smaller previous one writes the buffers of a fresh one") {
  // The rasterizer clears only the rectangle the previous call wrote: compare against a fresh one.
  Scene big, small;
  const PinholeCamera c = test_camera();
  {
    const int a = big.add(c, 2, 2, 2.0), b = big.add(c, 60, 3, 2.5), d = big.add(c, 30, 45, 3.0);
    big.tri(a, b, d);
    const int e = small.add(c, 20, 20, 1.5), f = small.add(c, 28, 22, 1.6), g = small.add(c, 24, 30, 1.7);
    small.tri(e, f, g);
  }
  const int np = kW * kH;
  auto same = [&](const Rasterizer& x, const Rasterizer& y) {
    return std::memcmp(x.triangle_ids(), y.triangle_ids(), sizeof(int32_t) * np) == 0 &&
           std::memcmp(x.depth(), y.depth(), sizeof(float) * np) == 0 &&
           std::memcmp(x.barycentrics(), y.barycentrics(), sizeof(float) * 3 * np) == 0 &&
           x.num_covered() == y.num_covered();
  };
  for (int order = 0; order < 2; ++order) {
    const Scene& first = order == 0 ? big : small;
    const Scene& second = order == 0 ? small : big;
    Rasterizer reused, fresh;
    REQUIRE(reused.init(kW, kH, 3).ok());
    REQUIRE(fresh.init(kW, kH, 3).ok());
    REQUIRE(reused.rasterize(c, first.view()).ok());
    REQUIRE(reused.rasterize(c, second.view()).ok());
    REQUIRE(fresh.rasterize(c, second.view()).ok());
    CHECK(reused.num_covered() > 0);
    CHECK(same(reused, fresh));
  }
}

TEST_CASE("overlays: line pixel count, shaded facing square, skeleton bounds") {
  ImageU8 f(40, 30, 3);
  std::memset(f.data(), 0, f.size());
  draw_line(&f, 5, 10.5, 25, 10.5, Rgb{255, 0, 0}, 1.0);  // centres (x+0.5, 10.5), x = 5..24
  int red = 0;
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) red += f.at(x, y, 0) == 255;
  CHECK(red == 20);
  const double pts[6] = {2, 2, 38, 28, -100, -100};
  const int pairs[4] = {0, 1, 1, 5};  // the second pair is out of range and skipped
  draw_skeleton(&f, pts, 3, pairs, 2, Rgb{0, 255, 0}, Rgb{0, 0, 255});
  CHECK(f.at(20, 15, 1) == 255);
  // Shaded square facing the camera through the principal point: cos ~ 1 at the centre.
  PinholeCamera cam = PinholeCamera::default_for(40, 30);
  Scene s;
  const int a = s.add(cam, 10, 5, 2), b = s.add(cam, 30, 5, 2), c = s.add(cam, 30, 25, 2), d = s.add(cam, 10, 25, 2);
  s.tri(a, b, c);
  s.tri(a, c, d);
  Rasterizer r;
  REQUIRE(r.init(40, 30, 4).ok());
  REQUIRE(r.rasterize(cam, s.view()).ok());
  ImageU8 g(40, 30, 3);
  std::memset(g.data(), 0, g.size());
  REQUIRE(draw_shaded_mesh(&g, r, s.view(), Rgb{200, 200, 200}, 1.0f, 0.25f).ok());
  CHECK(int(g.at(20, 15, 0)) >= 199);
  CHECK(int(g.at(10, 5, 0)) >= 180);  // corner: cos of the ray angle
  CHECK(int(g.at(5, 5, 0)) == 0);
}

TEST_CASE("stage-3 chain: flow of the synthetic image moves jittered vertices onto their true projections") {
  constexpr int kGx = 48, kGy = 36, kIw = 320, kIh = 240, kA = 256;
  // Destination error allowed (px) and the fraction of the jitter it may keep.
  constexpr double kDestTolPx = 0.3, kJitterRatio = 0.15;
  const PinholeCamera cam = PinholeCamera::default_for(kIw, kIh);
  std::vector<double> rest;
  std::vector<float> uvs;
  std::vector<int32_t> tris;
  bent_sheet(kGx, kGy, 2.0, 0.6, 0.9, 0.3, &rest, &uvs, &tris);
  const int nv = int(rest.size() / 3), nt = int(tris.size() / 3);
  TextureMapper tm;
  REQUIRE(tm.init(kA, kA, 3, nt, tris.data(), nv, UvView{uvs.data(), nv, nullptr}).ok());
  TextureAtlas truth;
  tm.make_atlas(&truth);
  const ValueNoise nr(11), ng(12), nb(13), bg(14);
  for (int y = 0; y < kA; ++y)
    for (int x = 0; x < kA; ++x) {
      const double u = (x + 0.5) / kA, v = (y + 0.5) / kA;
      truth.color.at(x, y, 0) = float(nr.at(u, v));
      truth.color.at(x, y, 1) = float(ng.at(u, v));
      truth.color.at(x, y, 2) = float(nb.at(u, v));
      truth.valid.at(x, y) = 1;
    }
  ImageU8 background(kIw, kIh, 3);
  for (int y = 0; y < kIh; ++y)
    for (int x = 0; x < kIw; ++x)
      for (int k = 0; k < 3; ++k) background.at(x, y, k) = uint8_t(0.6 * bg.at((x + 0.5) / kIw, (y + 0.5) / kIh) + 40 * k);

  // Frames i and i+1 with the true motion; the stage-2 estimate of i+1 carries jitter.
  const double t0[3] = {0, 0, 0}, t1[3] = {0.02, -0.01, 0.0}, t1_hat[3] = {0.035, 0.0, 0.0};
  const double a0 = 0, a1 = 3 * M_PI / 180, a1_hat = 4.5 * M_PI / 180;
  std::vector<double> V0, V1, V1h;
  pose(rest, a0, t0, &V0);
  pose(rest, a1, t1, &V1);
  pose(rest, a1_hat, t1_hat, &V1h);
  Rasterizer r;
  REQUIRE(r.init(kIw, kIh, nv).ok());
  ImageU8 I0, I1, synth;
  REQUIRE(r.rasterize(cam, MeshView{V0.data(), nv, tris.data(), nt}).ok());
  REQUIRE(tm.render(r, truth, &background, &I0, nullptr).ok());
  TextureAtlas Ti;
  tm.make_atlas(&Ti);
  REQUIRE(tm.extract(I0, cam, MeshView{V0.data(), nv, tris.data(), nt}, r, &Ti).ok());  // Eq. 3.12
  REQUIRE(r.rasterize(cam, MeshView{V1.data(), nv, tris.data(), nt}).ok());
  REQUIRE(tm.render(r, truth, &background, &I1, nullptr).ok());
  REQUIRE(r.rasterize(cam, MeshView{V1h.data(), nv, tris.data(), nt}).ok());
  REQUIRE(tm.render(r, Ti, &I1, &synth, nullptr).ok());  // Eq. 3.13, frame i+1 outside the mesh

  std::vector<double> vhat(r.vertex_pixels(), r.vertex_pixels() + 2 * nv), dest(2 * nv);
  std::vector<uint8_t> vis(r.vertex_visible(), r.vertex_visible() + nv), ok(nv);
  flow::VertexFlowTargets vt;
  REQUIRE(vt.init(kIw, kIh, nv, flow::TargetOptions()).ok());
  int kept = 0;
  REQUIRE(vt.compute(synth, I1, vhat.data(), vis.data(), nv, dest.data(), ok.data(), &kept).ok());
  std::vector<double> before, after;
  int visible = 0;
  for (int n = 0; n < nv; ++n) {
    visible += vis[n];
    if (!ok[n]) continue;
    double uv[2];
    cam.project(&V1[3 * n], uv);
    before.push_back(std::hypot(vhat[2 * n] - uv[0], vhat[2 * n + 1] - uv[1]));
    after.push_back(std::hypot(dest[2 * n] - uv[0], dest[2 * n + 1] - uv[1]));
  }
  REQUIRE(after.size() > 100);
  auto med = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const double mb = med(before), ma = med(after);
  MESSAGE("stage-3 chain: " << visible << " visible vertices, " << kept << " kept by the forward-backward check; median "
                            << "distance to the true projection " << mb << " px before, " << ma << " px after the flow");
  CHECK(kept >= 0.8 * visible);
  CHECK(mb > 2.0);  // the jitter is real
  CHECK(ma < kDestTolPx);
  CHECK(ma < kJitterRatio * mb);

  // ROI-size-adaptive resolution (TargetOptions::half_resolution_min_roi_px): a threshold above the
  // ROI's area gives the full-resolution targets, one at or below it downscale 2's, byte for byte.
  const int roi_area = vt.roi().width * vt.roi().height;
  REQUIRE(vt.last_downscale() == 1);
  flow::TargetOptions half_opt;
  half_opt.downscale = 2;
  flow::VertexFlowTargets vh;
  REQUIRE(vh.init(kIw, kIh, nv, half_opt).ok());
  std::vector<double> dest_half(2 * nv);
  std::vector<uint8_t> ok_half(nv);
  REQUIRE(vh.compute(synth, I1, vhat.data(), vis.data(), nv, dest_half.data(), ok_half.data()).ok());
  CHECK(dest_half != dest);  // the two resolutions differ, so the comparisons below can fail
  for (const int threshold : {roi_area + 1, roi_area}) {
    flow::TargetOptions ad_opt;
    ad_opt.half_resolution_min_roi_px = threshold;
    flow::VertexFlowTargets va;
    REQUIRE(va.init(kIw, kIh, nv, ad_opt).ok());
    std::vector<double> dest_ad(2 * nv);
    std::vector<uint8_t> ok_ad(nv);
    REQUIRE(va.compute(synth, I1, vhat.data(), vis.data(), nv, dest_ad.data(), ok_ad.data()).ok());
    const bool half = threshold <= roi_area;
    CHECK(va.last_downscale() == (half ? 2 : 1));
    CHECK(dest_ad == (half ? dest_half : dest));
    CHECK(ok_ad == (half ? ok_half : ok));
  }
  // compute(..., half_resolution = true) (TrackOptions::round1_half_resolution): downscale 2's.
  std::vector<double> dest_forced(2 * nv);
  std::vector<uint8_t> ok_forced(nv);
  REQUIRE(vt.compute(synth, I1, vhat.data(), vis.data(), nv, dest_forced.data(), ok_forced.data(), nullptr, true).ok());
  CHECK(vt.last_downscale() == 2);
  CHECK(dest_forced == dest_half);
  CHECK(ok_forced == ok_half);
}

}  // TEST_SUITE
