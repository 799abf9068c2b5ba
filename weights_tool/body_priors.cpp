// weights_tool/body_priors.cpp — build-body step 7: the body pose prior (Eq. 3.6) from CMU mocap
// retargeted onto the skeleton, the hand prior from anatomical finger frames, the joint limits.
#include <algorithm>

#include "body_builder.h"

namespace wt {
namespace body {

Matrix3d rot_between(const Vector3d& a, const Vector3d& b) {  // minimal rotation taking a to b
  const Vector3d u = a.normalized(), w = b.normalized();
  const Vector3d c = u.cross(w);
  const double s = c.norm(), d = u.dot(w);
  if (s < 1e-12) return Matrix3d::Identity();
  return Eigen::AngleAxisd(std::atan2(s, d), c / s).toRotationMatrix();
}
Vector3d log_so3(const Matrix3d& R) {
  Eigen::AngleAxisd aa(R);
  Vector3d w = aa.axis() * aa.angle();
  if (!std::isfinite(w.x())) w.setZero();
  return w;
}

// The pose seen in a mirror through the model's midplane x = 0: joint j takes the rotation of its
// left/right counterpart, reflected (R -> S R S with S = diag(-1, 1, 1): axis-angle (x, y, z) ->
// (x, -y, -z)). θ is parent-relative in the rest axes, and the rest skeleton is left/right
// symmetric (the MakeHuman mesh is), so the mirrored pose is a pose of the same body.
VectorXd mirror_pose(const VectorXd& th) {  // θ of joints 1..21, [63]
  static const int pairs[][2] = {{M::kHipL, M::kHipR},           {M::kKneeL, M::kKneeR},         {M::kAnkleL, M::kAnkleR},
                                 {M::kToeL, M::kToeR},           {M::kCollarL, M::kCollarR},     {M::kShoulderL, M::kShoulderR},
                                 {M::kElbowL, M::kElbowR},       {M::kWristL, M::kWristR}};
  int other[22];
  for (int j = 0; j < 22; ++j) other[j] = j;
  for (auto& p : pairs) other[p[0]] = p[1], other[p[1]] = p[0];
  VectorXd r(63);
  for (int j = 1; j < 22; ++j) {
    const int o = other[j];
    r.segment<3>(3 * (j - 1)) = Vector3d(th[3 * (o - 1)], -th[3 * (o - 1) + 1], -th[3 * (o - 1) + 2]);
  }
  return r;
}

Status BodyBuilder::build_body_prior(const std::vector<wt::Bvh>& clips, const std::vector<std::string>& labels,
                                     const std::vector<wt::Bvh>& score_clips) {
  // CMU joint driving each of our body joints (global rotation), and the CMU child whose rest
  // offset gives the bone direction.
  struct Map { int ours; const char* cmu; const char* cmu_child; };
  static const Map maps[] = {
      {M::kPelvis, "Hips", nullptr},
      {M::kHipL, "LeftUpLeg", "LeftLeg"}, {M::kKneeL, "LeftLeg", "LeftFoot"},
      {M::kAnkleL, "LeftFoot", "LeftToeBase"}, {M::kToeL, "LeftToeBase", "End"},
      {M::kHipR, "RightUpLeg", "RightLeg"}, {M::kKneeR, "RightLeg", "RightFoot"},
      {M::kAnkleR, "RightFoot", "RightToeBase"}, {M::kToeR, "RightToeBase", "End"},
      {M::kSpine1, "LowerBack", "Spine"}, {M::kSpine2, "Spine", "Spine1"}, {M::kSpine3, "Spine1", "Neck1"},
      {M::kNeck, "Neck1", "Head"}, {M::kHead, "Head", "End"},
      {M::kCollarL, "LeftShoulder", "LeftArm"}, {M::kShoulderL, "LeftArm", "LeftForeArm"},
      {M::kElbowL, "LeftForeArm", "LeftHand"}, {M::kWristL, "LeftHand", "LFingers"},
      {M::kCollarR, "RightShoulder", "RightArm"}, {M::kShoulderR, "RightArm", "RightForeArm"},
      {M::kElbowR, "RightForeArm", "RightHand"}, {M::kWristR, "RightHand", "RFingers"},
  };
  std::vector<Eigen::VectorXd> train, test, scored;
  const size_t n_train_clips = clips.size();
  std::vector<const wt::Bvh*> all;
  for (auto& b : clips) all.push_back(&b);
  for (auto& b : score_clips) all.push_back(&b);
  for (size_t c = 0; c < all.size(); ++c) {
    const wt::Bvh& b = *all[c];
    const std::string label = c < n_train_clips ? labels[c] : "scored clip";
    auto find = [&](const char* name, int after) {
      for (int i = std::max(0, after); i < int(b.joints.size()); ++i)
        if (b.joints[i].name == name && (after < 0 || b.joints[i].parent == after || std::string(name) != "End")) {
          if (std::string(name) == "End" && b.joints[i].parent != after) continue;
          return i;
        }
      return -1;
    };
    int cj[22], cc[22];
    Matrix3d D[22];
    std::vector<double> r0, p0;
    std::vector<double> zero(b.num_channels, 0.0);
    wt::Bvh rest = b;
    rest.values = zero;
    rest.num_frames = 1;
    wt::bvh_pose(rest, 0, &r0, &p0);
    for (const Map& mp : maps) {
      cj[mp.ours] = find(mp.cmu, -1);
      if (cj[mp.ours] < 0) return Status::Error(label + ": no joint " + mp.cmu);
      if (!mp.cmu_child) { D[mp.ours] = Matrix3d::Identity(); continue; }
      cc[mp.ours] = std::string(mp.cmu_child) == "End" ? find("End", cj[mp.ours]) : find(mp.cmu_child, -1);
      if (cc[mp.ours] < 0) return Status::Error(label + ": no joint " + mp.cmu_child);
      const Vector3d cmu_dir(p0[3 * cc[mp.ours]] - p0[3 * cj[mp.ours]], p0[3 * cc[mp.ours] + 1] - p0[3 * cj[mp.ours] + 1],
                             p0[3 * cc[mp.ours] + 2] - p0[3 * cj[mp.ours] + 2]);
      const Vector3d our_dir = bone_end(mp.ours) - J[mp.ours];
      D[mp.ours] = rot_between(our_dir, cmu_dir);
    }
    // Frames: every 4th (30 Hz); every training clip but the last trains whole, the last one's
    // first 70% trains and its rest is held out (the model stores those frames: the capture's
    // plausibility check scales from their scores). Each training frame also trains mirrored
    // (left and right swapped, see mirror_pose). Frames of the scored clips only score.
    std::vector<double> rg, pg;
    for (int f = 0; f < b.num_frames; f += 4) {
      wt::bvh_pose(b, f, &rg, &pg);
      Matrix3d G[22];
      for (int j = 0; j < 22; ++j) {
        Matrix3d C;
        for (int q = 0; q < 9; ++q) C(q / 3, q % 3) = rg[9 * cj[j] + q];
        G[j] = C * D[j];
      }
      VectorXd th(63);
      for (int j = 1; j < 22; ++j) th.segment<3>(3 * (j - 1)) = log_so3(G[M::kJointParents[j]].transpose() * G[j]);
      if (c >= n_train_clips) {
        scored.push_back(th);
        continue;
      }
      const bool held = c + 1 == n_train_clips && f >= int(0.7 * b.num_frames);
      (held ? test : train).push_back(th);
      if (!held && mirror_prior) train.push_back(mirror_pose(th));
    }
  }
  const int N = int(train.size());
  VectorXd mu = VectorXd::Zero(63);
  for (auto& t : train) mu += t;
  mu /= N;
  MatrixXd C = MatrixXd::Zero(63, 63);
  for (auto& t : train) C += (t - mu) * (t - mu).transpose();
  C /= N;
  C += 0.05 * 0.05 * MatrixXd::Identity(63, 63);  // floor: 0.05 rad std on every axis
  Eigen::SelfAdjointEigenSolver<MatrixXd> es(C);
  const MatrixXd A = es.eigenvectors() * es.eigenvalues().cwiseInverse().cwiseSqrt().asDiagonal() * es.eigenvectors().transpose();
  body_mu.assign(mu.data(), mu.data() + 63);
  body_A.resize(63 * 63);
  for (int r = 0; r < 63; ++r)
    for (int c = 0; c < 63; ++c) body_A[63 * r + c] = A(r, c);
  n_holdout = int(test.size());
  for (auto& t : test)
    for (int k = 0; k < 63; ++k) holdout.push_back(float(t[k]));
  double tr = 0, te = 0;
  for (auto& t : train) tr += (A * (t - mu)).squaredNorm();
  for (auto& t : test) te += (A * (t - mu)).squaredNorm();
  double sc = 0, sc_max = 0, te_max = 0;
  for (auto& t : test) te_max = std::max(te_max, (A * (t - mu)).squaredNorm());
  for (auto& t : scored) {
    const double q = (A * (t - mu)).squaredNorm();
    sc += q;
    sc_max = std::max(sc_max, q);
  }
  LOG("body prior: %d training frames%s, %d held out; mean ||A(θ-μ)||² train %.1f, held-out %.1f (max %.1f)\n", N,
      mirror_prior ? " (half of them mirrored)" : "", n_holdout, tr / N, te / std::max(1, n_holdout), te_max);
  if (!scored.empty())
    LOG("body prior: %zu frames of the scored clips: mean ||A(θ-μ)||² %.1f, max %.1f, over 4 x the held-out max: %.1f %%\n",
        scored.size(), sc / double(scored.size()), sc_max,
        100.0 * double(std::count_if(scored.begin(), scored.end(), [&](const VectorXd& t) { return (A * (t - mu)).squaredNorm() > 4 * te_max; })) /
            double(scored.size()));
  return Status::Ok();
}

void BodyBuilder::build_hand_prior_and_limits() {
  lim_lo.assign(M::kNumDof, 0);
  lim_hi.assign(M::kNumDof, 0);
  auto box = [&](int j, double a) {
    for (int k = 0; k < 3; ++k) { lim_lo[3 * j + k] = -a; lim_hi[3 * j + k] = a; }
  };
  box(M::kPelvis, M_PI);
  for (int j : {M::kSpine1, M::kSpine2, M::kSpine3}) box(j, 0.8);
  box(M::kNeck, 1.0);
  box(M::kHead, 1.0);
  for (int s = 0; s < 2; ++s) {
    box(s ? M::kCollarR : M::kCollarL, 0.6);
    box(s ? M::kShoulderR : M::kShoulderL, 2.8);
    box(s ? M::kElbowR : M::kElbowL, 2.8);
    box(s ? M::kWristR : M::kWristL, 1.6);
    box(s ? M::kHipR : M::kHipL, 2.4);
    const int kn = s ? M::kKneeR : M::kKneeL;
    box(kn, 0.4);
    lim_lo[3 * kn] = -0.1;
    lim_hi[3 * kn] = 2.7;  // knee flexion: +x rotation swings the shank backward (-z)
    box(s ? M::kAnkleR : M::kAnkleL, 1.0);
    box(s ? M::kToeR : M::kToeL, 0.8);
  }
  for (int s = 0; s < 2; ++s) {
    hand_mu[s].assign(60, 0);
    hand_A[s].assign(60 * 60, 0);
    const int base = s == 0 ? M::kHandL : M::kHandR;
    // Palm normal (toward the palm side): from the index->pinky direction and the finger
    // direction, mirrored per side.
    const Vector3d fdir = (J[M::hand_joint(M::Side(s), M::kMiddle, 3)] - J[M::hand_joint(M::Side(s), M::kMiddle, 0)]).normalized();
    const Vector3d across = (J[M::hand_joint(M::Side(s), M::kPinky, 0)] - J[M::hand_joint(M::Side(s), M::kIndex, 0)]).normalized();
    Vector3d palm = fdir.cross(across).normalized();
    if (s == 0) palm = -palm;
    LOG("hand %d palm normal %.2f %.2f %.2f\n", s, palm.x(), palm.y(), palm.z());
    for (int f = 0; f < 5; ++f) {
      for (int k = 0; k < 4; ++k) {
        const int j = base + 4 * f + k;
        const int q = 4 * f + k;
        Vector3d b = k < 3 ? (J[j + 1] - J[j]).normalized() : (J[j] - J[j - 1]).normalized();
        Vector3d flex = b.cross(palm).normalized();   // rotation +about flex moves b toward the palm
        Vector3d abd = b.cross(flex).normalized();
        // Anatomical std (rad) of flexion, abduction, twist and mean flexion.
        double sf = 0.5, sa = k == 0 ? 0.18 : 0.05, st = 0.05, mf = k == 0 ? 0.15 : 0.2;
        double rf = 1.7, ra = k == 0 ? 0.35 : 0.1, rt = 0.15;
        if (f == 0) { sf = 0.35; sa = k == 0 ? 0.3 : 0.1; st = k == 0 ? 0.2 : 0.05; mf = 0.1; rf = 1.2; ra = k == 0 ? 0.8 : 0.2; rt = k == 0 ? 0.5 : 0.15; }
        if (k == 3) { sf = sa = st = 0.02; mf = 0; rf = ra = rt = 0; }  // tips: no effect
        Matrix3d Fm;
        Fm.col(0) = flex;
        Fm.col(1) = abd;
        Fm.col(2) = b;
        const Matrix3d Ablk = Fm * Vector3d(1 / sf, 1 / sa, 1 / st).asDiagonal() * Fm.transpose();
        const Vector3d mean = mf * flex;
        for (int r = 0; r < 3; ++r) {
          hand_mu[s][3 * q + r] = mean[r];
          for (int c = 0; c < 3; ++c) hand_A[s][(3 * q + r) * 60 + 3 * q + c] = Ablk(r, c);
          // Box containing the anatomical range: flexion [-0.3 rf .. rf], |abd| <= ra, |twist| <= rt.
          const double ext = 0.5 * 1.3 * rf * std::fabs(flex[r]) + ra * std::fabs(abd[r]) + rt * std::fabs(b[r]);
          const double mid = 0.5 * 0.7 * rf * flex[r];
          lim_lo[3 * j + r] = mid - ext;
          lim_hi[3 * j + r] = mid + ext;
        }
      }
    }
  }
}

}  // namespace body
}  // namespace wt
