// mtc model-pose --theta FILE -o mesh.obj [--model models/body.mtcmodel] — poses the body model and
// writes a Wavefront OBJ with UVs, in the model frame (metres, Y up; the pelvis stays at its rest
// position), so any viewer shows it upright.
//
// FILE is text, one entry per line ('#' starts a comment):
//   JOINT_NAME ax ay az     axis-angle (radians) of that joint, parent-relative (e.g. "elbow_l 0 0 1.2")
//   phi K value             shape coefficient K (index or shape name, e.g. "phi stature 2")
//   sigma K value           expression coefficient K (index or name, e.g. "sigma jaw_open 1")
//   flex FINGER_JOINT angle rotation (radians) of a hand joint about its flexion axis (the direction
//                           of the hand prior's mean, anatomical; e.g. "flex l_index2 1.3")
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "app/commands.h"
#include "model/body_model.h"

namespace {
using namespace mtc::model;

mtc::Status read_pose(const std::string& path, const BodyModel& m, Params* p) {
  FILE* f = std::fopen(path.c_str(), "r");
  if (!f) return mtc::Status::Error(path + ": cannot open");
  char line[512];
  int ln = 0;
  while (std::fgets(line, sizeof line, f)) {
    ++ln;
    if (char* h = std::strchr(line, '#')) *h = 0;
    char name[128], k[128];
    double a, b, c;
    if (std::sscanf(line, " %127s", name) != 1) continue;
    if (!std::strcmp(name, "phi") || !std::strcmp(name, "sigma")) {
      const bool phi = name[0] == 'p';
      if (std::sscanf(line, " %*s %127s %lf", k, &a) != 2) {
        std::fclose(f);
        return mtc::Status::Errorf("%s:%d: expected '%s K value'", path.c_str(), ln, name);
      }
      const int n = phi ? m.num_shape() : m.num_expr();
      int idx = -1;
      for (int q = 0; q < n; ++q)
        if ((phi ? m.shape_name(q) : m.expr_name(q)) == k) idx = q;
      if (idx < 0) {
        char* e = nullptr;
        const long v = std::strtol(k, &e, 10);
        if (e && !*e && v >= 0 && v < n) idx = int(v);
      }
      if (idx < 0) {
        std::fclose(f);
        return mtc::Status::Errorf("%s:%d: no %s basis '%s' (the model has %d)", path.c_str(), ln, name, k, n);
      }
      (phi ? p->phi : p->sigma)[idx] = a;
      continue;
    }
    if (!std::strcmp(name, "flex")) {  // flex FINGER_JOINT angle: about the hand prior's flexion axis
      int fj = -1;
      if (std::sscanf(line, " %*s %127s %lf", k, &a) == 2)
        for (int q = kHandL; q < kNumJoints; ++q)
          if (!std::strcmp(kJointNames[q], k)) fj = q;
      if (fj < 0) {
        std::fclose(f);
        return mtc::Status::Errorf("%s:%d: expected 'flex FINGER_JOINT angle' (e.g. 'flex l_index2 1.2')", path.c_str(), ln);
      }
      const GaussianPrior hp = m.hand_prior(fj < kHandR ? kLeft : kRight);
      const double* mu = hp.mean + 3 * (fj - (fj < kHandR ? kHandL : kHandR));
      const double n = std::sqrt(mu[0] * mu[0] + mu[1] * mu[1] + mu[2] * mu[2]);
      for (int c = 0; c < 3; ++c) p->theta[fj][c] = n > 0 ? a * mu[c] / n : 0.0;
      continue;
    }
    int j = -1;
    for (int q = 0; q < kNumJoints; ++q)
      if (!std::strcmp(kJointNames[q], name)) j = q;
    if (j < 0 || std::sscanf(line, " %*s %lf %lf %lf", &a, &b, &c) != 3) {
      std::fclose(f);
      return mtc::Status::Errorf("%s:%d: expected 'JOINT ax ay az' with a joint name (see mtc model-info --joints)",
                                 path.c_str(), ln);
    }
    p->theta[j][0] = a;
    p->theta[j][1] = b;
    p->theta[j][2] = c;
  }
  std::fclose(f);
  return mtc::Status::Ok();
}

int run(int argc, char** argv) {
  std::string path = "models/body.mtcmodel", theta, out;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--model") && i + 1 < argc) path = argv[++i];
    else if (!std::strcmp(argv[i], "--theta") && i + 1 < argc) theta = argv[++i];
    else if (!std::strcmp(argv[i], "-o") && i + 1 < argc) out = argv[++i];
    else {
      out.clear();
      break;
    }
  }
  if (out.empty()) {
    std::fprintf(stderr, "usage: mtc model-pose [--theta FILE] -o mesh.obj [--model FILE.mtcmodel]\n");
    return 2;
  }
  BodyModel m;
  mtc::Status st = BodyModel::load_file(path, &m);
  Params p;
  if (st.ok() && !theta.empty()) st = read_pose(theta, m, &p);
  Evaluator ev;
  if (st.ok()) st = ev.init(&m);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc model-pose: %s\n", st.message().c_str());
    return 1;
  }
  // Put the pelvis at C·J_pelvis(φ) so that C maps the camera-frame result back to model axes.
  std::vector<double> J(3 * kNumJoints);
  ev.joints(p, J.data(), nullptr);
  const double* jr = ev.rest_joints();
  p.t[0] = jr[0];
  p.t[1] = -jr[1];
  p.t[2] = -jr[2];
  std::vector<double> v(3 * size_t(m.num_vertices()));
  ev.vertices(p, v.data(), nullptr, 0, nullptr);
  FILE* f = std::fopen(out.c_str(), "w");
  if (!f) {
    std::fprintf(stderr, "mtc model-pose: %s: cannot write\n", out.c_str());
    return 1;
  }
  std::fprintf(f, "# mtc model-pose: %s, model frame (metres, Y up)\n", path.c_str());
  for (int i = 0; i < m.num_vertices(); ++i) std::fprintf(f, "v %.6f %.6f %.6f\n", v[3 * i], -v[3 * i + 1], -v[3 * i + 2]);
  for (int i = 0; i < m.num_uvs(); ++i) std::fprintf(f, "vt %.6f %.6f\n", m.uvs()[2 * i], m.uvs()[2 * i + 1]);
  const int32_t* t = m.triangles();
  const int32_t* tu = m.triangle_uvs();
  for (int k = 0; k < m.num_triangles(); ++k)
    std::fprintf(f, "f %d/%d %d/%d %d/%d\n", t[3 * k] + 1, tu[3 * k] + 1, t[3 * k + 1] + 1, tu[3 * k + 1] + 1,
                 t[3 * k + 2] + 1, tu[3 * k + 2] + 1);
  const bool ok = std::fclose(f) == 0;
  if (!ok) {
    std::fprintf(stderr, "mtc model-pose: %s: write failed\n", out.c_str());
    return 1;
  }
  std::printf("wrote %s (%d vertices, %d triangles)\n", out.c_str(), m.num_vertices(), m.num_triangles());
  return 0;
}

mtc::app::Registrar reg("model-pose", "pose the body model (--theta FILE) and write an OBJ with UVs", &run);
}  // namespace
