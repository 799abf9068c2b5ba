// tools/e2e/gt.h — the rendered benchmark's ground-truth file (gt.txt, one per clip): writer and
// reader, shared by tools/e2e/e2e.cpp and tests/test_e2e.cpp. The format is documented in
// tools/e2e/README.md. Frames and units: camera frame (x right, y down, z forward, metres);
// projections in image px (x right, y down, origin at the top-left corner of the top-left pixel);
// Ψ = (θ, φ, σ, t) as model::Params (θ axis-angle radians, t the pelvis in the camera frame).
#pragma once
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/status.h"
#include "model/body_model.h"

namespace mtc {
namespace e2e {

constexpr int kJ = model::kNumJoints;

struct GtFrame {
  int index = 0;
  std::string image;          // file name inside the clip's frame folder
  double azimuth_deg = 0;     // camera around the subject: 0 front, ±180 back (+: subject's left)
  double elevation_deg = 0;   // camera above the pelvis's horizontal plane
  double distance_m = 0;      // camera to pelvis
  bool partial = false;       // a body joint (0..21) projects outside the image
  bool occluded = false;      // a body joint (0..21) is hidden by the occluder
  double box[4] = {0, 0, 0, 0};  // bounding box of the projected mesh clipped to the image: x0 y0 x1 y1
  double person_px = 0;       // height of the unclipped projected mesh, px
  model::Params psi;
  double joints[kJ][3] = {};  // camera frame, metres
  double uv[kJ][2] = {};      // image px
  int vis[kJ] = {};           // 1: inside the image and not behind the occluder (self-occlusion not counted)
};

struct GtClip {
  std::string name, part, motion, background, light;
  int width = 0, height = 0, num_shape = 0, num_expr = 0;
  double focal_px = 0, fps = 30;
  std::vector<GtFrame> frames;
};

inline Status write_gt(const std::string& path, const GtClip& c) {
  FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return Status::Error(path + ": cannot write");
  std::fprintf(f, "mtc-e2e-gt 1\n");
  std::fprintf(f, "clip %s part %s motion %s background %s light %s size %d %d focal %.6f fps %.6f shape %d expr %d frames %d\n",
               c.name.c_str(), c.part.c_str(), c.motion.c_str(), c.background.c_str(), c.light.c_str(), c.width, c.height,
               c.focal_px, c.fps, c.num_shape, c.num_expr, int(c.frames.size()));
  for (const GtFrame& g : c.frames) {
    std::fprintf(f, "frame %d image %s azimuth %.3f elevation %.3f distance %.4f partial %d occluded %d box %.2f %.2f %.2f %.2f person_px %.2f\n",
                 g.index, g.image.c_str(), g.azimuth_deg, g.elevation_deg, g.distance_m, int(g.partial), int(g.occluded),
                 g.box[0], g.box[1], g.box[2], g.box[3], g.person_px);
    std::fprintf(f, "theta");
    for (int j = 0; j < kJ; ++j)
      for (int a = 0; a < 3; ++a) std::fprintf(f, " %.9g", g.psi.theta[j][a]);
    std::fprintf(f, "\nphi");
    for (int k = 0; k < c.num_shape; ++k) std::fprintf(f, " %.9g", g.psi.phi[k]);
    std::fprintf(f, "\nsigma");
    for (int k = 0; k < c.num_expr; ++k) std::fprintf(f, " %.9g", g.psi.sigma[k]);
    std::fprintf(f, "\nt %.9g %.9g %.9g\n", g.psi.t[0], g.psi.t[1], g.psi.t[2]);
    for (int j = 0; j < kJ; ++j)
      std::fprintf(f, "joint %d %.6f %.6f %.6f %.3f %.3f %d\n", j, g.joints[j][0], g.joints[j][1], g.joints[j][2], g.uv[j][0],
                   g.uv[j][1], g.vis[j]);
  }
  const bool ok = std::fflush(f) == 0;
  return std::fclose(f) == 0 && ok ? Status::Ok() : Status::Error(path + ": write failed");
}

inline Status read_gt(const std::string& path, GtClip* c) {
  std::ifstream in(path);
  if (!in) return Status::Error(path + ": cannot open");
  std::string line, key;
  auto bad = [&](const std::string& what) { return Status::Error(path + ": " + what); };
  if (!std::getline(in, line) || line != "mtc-e2e-gt 1") return bad("not an mtc-e2e-gt 1 file");
  if (!std::getline(in, line)) return bad("no clip line");
  {
    std::istringstream s(line);
    std::string k[11];
    int nf = 0;
    s >> k[0] >> c->name >> k[1] >> c->part >> k[2] >> c->motion >> k[3] >> c->background >> k[4] >> c->light >> k[5] >>
        c->width >> c->height >> k[6] >> c->focal_px >> k[7] >> c->fps >> k[8] >> c->num_shape >> k[9] >> c->num_expr >> k[10] >> nf;
    if (!s || k[0] != "clip" || k[10] != "frames" || nf < 0 || c->num_shape > model::kMaxShape || c->num_expr > model::kMaxExpr)
      return bad("bad clip line '" + line + "'");
    c->frames.assign(nf, GtFrame());
  }
  for (GtFrame& g : c->frames) {
    std::string k[11];
    int partial = 0, occluded = 0;
    if (!std::getline(in, line)) return bad("truncated (frame line)");
    std::istringstream s(line);
    s >> k[0] >> g.index >> k[1] >> g.image >> k[2] >> g.azimuth_deg >> k[3] >> g.elevation_deg >> k[4] >> g.distance_m >> k[5] >>
        partial >> k[6] >> occluded >> k[7] >> g.box[0] >> g.box[1] >> g.box[2] >> g.box[3] >> k[8] >> g.person_px;
    if (!s || k[0] != "frame") return bad("bad frame line '" + line + "'");
    g.partial = partial != 0, g.occluded = occluded != 0;
    in >> key;
    if (key != "theta") return bad("frame " + std::to_string(g.index) + ": expected theta");
    for (int j = 0; j < kJ; ++j)
      for (int a = 0; a < 3; ++a) in >> g.psi.theta[j][a];
    in >> key;
    if (key != "phi") return bad("expected phi");
    for (int q = 0; q < c->num_shape; ++q) in >> g.psi.phi[q];
    in >> key;
    if (key != "sigma") return bad("expected sigma");
    for (int q = 0; q < c->num_expr; ++q) in >> g.psi.sigma[q];
    in >> key;
    if (key != "t") return bad("expected t");
    in >> g.psi.t[0] >> g.psi.t[1] >> g.psi.t[2];
    for (int j = 0; j < kJ; ++j) {
      int jj = -1;
      in >> key >> jj >> g.joints[j][0] >> g.joints[j][1] >> g.joints[j][2] >> g.uv[j][0] >> g.uv[j][1] >> g.vis[j];
      if (key != "joint" || jj != j) return bad("frame " + std::to_string(g.index) + ": bad joint row " + std::to_string(j));
    }
    if (!in) return bad("truncated (frame " + std::to_string(g.index) + ")");
    std::getline(in, line);  // end of the last joint row
  }
  return Status::Ok();
}

}  // namespace e2e
}  // namespace mtc
