// mtc model-info [--model models/body.mtcmodel] [--joints] — prints what a body model holds:
// sizes, shape/expression bases, skeleton (joint, parent, rest position in model metres), keypoint
// sets and parts, priors.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>
#include <cstring>
#include <string>

#include "app/commands.h"
#include "model/body_model.h"

namespace {
using namespace mtc::model;

int run(int argc, char** argv) {
  std::string path = "models/body.mtcmodel";
  bool joints = false, bench = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--model") && i + 1 < argc) path = argv[++i];
    else if (!std::strcmp(argv[i], "--joints")) joints = true;
    else if (!std::strcmp(argv[i], "--bench")) bench = true;
    else {
      std::fprintf(stderr, "usage: mtc model-info [--model FILE.mtcmodel] [--joints] [--bench]\n");
      return 2;
    }
  }
  BodyModel m;
  mtc::Status st = BodyModel::load_file(path, &m);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc model-info: %s\n", st.message().c_str());
    return 1;
  }
  std::printf("model        %s\n", path.c_str());
  std::printf("mesh         %d vertices, %d triangles, %d uvs (model frame: metres, Y up, facing +Z)\n",
              m.num_vertices(), m.num_triangles(), m.num_uvs());
  std::printf("skeleton     %d joints (22 body + 2 x 20 hand, Adam layout)\n", kNumJoints);
  std::printf("parameters   %d = theta %d + phi %d + sigma %d + t 3\n", m.num_params(), kNumDof, m.num_shape(),
              m.num_expr());
  std::printf("shape        ");
  for (int k = 0; k < m.num_shape(); ++k) std::printf("%s%s", k ? ", " : "", m.shape_name(k).c_str());
  std::printf("\nexpression   %d face-region vertices: ", m.num_expr_vertices());
  for (int k = 0; k < m.num_expr(); ++k) std::printf("%s%s", k ? ", " : "", m.expr_name(k).c_str());
  std::printf("\nkeypoints    %d: body %d (BlazePose) [%d,%d), hands 2 x %d [%d,%d), face %d landmarks [%d,%d)\n",
              kNumKeypoints, kNumBodyKp, kKpBody, kKpHandL, kNumHandKp, kKpHandL, kKpFace, kNumFaceKp, kKpFace,
              kNumKeypoints);
  std::printf("POF parts    body %zu, hand 2 x %zu\n", m.body_parts().size(), m.hand_parts(kLeft).size());
  const GaussianPrior bp = m.body_prior();
  std::printf("body prior   dofs [%d,%d) from CMU mocap; %d held-out frames\n", bp.first_dof, bp.first_dof + bp.dim,
              m.num_holdout());
  const GaussianPrior hp = m.hand_prior(kLeft);
  std::printf("hand prior   %d dofs per hand (anatomical)\n", hp.dim);
  const double* J = m.rest_joints();
  double hmax = 0;
  for (int v = 0; v < m.num_vertices(); ++v) hmax = std::fmax(hmax, m.rest_vertices()[3 * v + 1]);
  std::printf("stature      %.3f m (rest mesh)\n", hmax);
  if (joints) {
    std::printf("%-3s %-12s %-12s %9s %9s %9s\n", "#", "joint", "parent", "x", "y", "z");
    for (int j = 0; j < kNumJoints; ++j)
      std::printf("%-3d %-12s %-12s %9.4f %9.4f %9.4f\n", j, kJointNames[j],
                  kJointParents[j] < 0 ? "-" : kJointNames[kJointParents[j]], J[3 * j], J[3 * j + 1], J[3 * j + 2]);
  }
  std::printf("%s", m.metadata().c_str());
  if (bench) {
    // Median wall time of each evaluator call, one thread, 200 repetitions after a warm-up.
    Evaluator ev;
    st = ev.init(&m);
    if (!st.ok()) {
      std::fprintf(stderr, "mtc model-info: %s\n", st.message().c_str());
      return 1;
    }
    Params p;
    for (int j = 0; j < kNumJoints; ++j) p.theta[j][0] = 0.1 * std::sin(j);
    for (int k = 0; k < m.num_shape(); ++k) p.phi[k] = 0.5;
    for (int k = 0; k < m.num_expr(); ++k) p.sigma[k] = 0.2;
    p.t[2] = 3;
    const int P = m.num_params();
    std::vector<int> ids(kNumKeypoints);
    for (int k = 0; k < kNumKeypoints; ++k) ids[k] = k;
    std::vector<double> out(3 * size_t(std::max(m.num_vertices(), kNumKeypoints))), jac(size_t(3 * kNumKeypoints) * P);
    auto time = [&](const char* what, auto fn) {
      std::vector<double> t;
      for (int r = 0; r < 220; ++r) {
        const auto a = std::chrono::steady_clock::now();
        fn();
        const auto b = std::chrono::steady_clock::now();
        if (r >= 20) t.push_back(std::chrono::duration<double, std::milli>(b - a).count());
      }
      std::sort(t.begin(), t.end());
      std::printf("bench  %-52s %8.4f ms (median of %zu)\n", what, t[t.size() / 2], t.size());
    };
    const int nbh = kNumBodyKp + 2 * kNumHandKp;
    time("joints (62), no Jacobian", [&] { ev.joints(p, out.data(), nullptr); });
    time("joints (62) + Jacobian", [&] { ev.joints(p, out.data(), jac.data()); });
    time("keypoints body+hands (75), no Jacobian", [&] { ev.keypoints(p, ids.data(), nbh, out.data(), nullptr); });
    time("keypoints body+hands (75) + Jacobian", [&] { ev.keypoints(p, ids.data(), nbh, out.data(), jac.data()); });
    time("keypoints all (543 incl. 468 face), no Jacobian", [&] { ev.keypoints(p, ids.data(), kNumKeypoints, out.data(), nullptr); });
    time("keypoints all (543) + Jacobian", [&] { ev.keypoints(p, ids.data(), kNumKeypoints, out.data(), jac.data()); });
    time("full skinned mesh, no Jacobian", [&] { ev.vertices(p, out.data(), nullptr, 0, nullptr); });
  }
  return 0;
}

mtc::app::Registrar reg("model-info", "print the body model (sizes, bases, skeleton, keypoints, priors)", &run);
}  // namespace
