// mtc model-info [--model models/body.mtcmodel] [--joints] — prints what a body model holds:
// sizes, shape/expression bases, skeleton (joint, parent, rest position in model metres), keypoint
// sets and parts, priors.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "app/commands.h"
#include "model/body_model.h"

namespace {
using namespace mtc::model;

int run(int argc, char** argv) {
  std::string path = "models/body.mtcmodel";
  bool joints = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--model") && i + 1 < argc) path = argv[++i];
    else if (!std::strcmp(argv[i], "--joints")) joints = true;
    else {
      std::fprintf(stderr, "usage: mtc model-info [--model FILE.mtcmodel] [--joints]\n");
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
  return 0;
}

mtc::app::Registrar reg("model-info", "print the body model (sizes, bases, skeleton, keypoints, priors)", &run);
}  // namespace
