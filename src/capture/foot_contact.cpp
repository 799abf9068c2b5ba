// capture/foot_contact.cpp — see foot_contact.h.
#include "capture/foot_contact.h"

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "model/body_model.h"

namespace mtc {
namespace capture {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

struct Pose {
  std::vector<Matrix3d> G;  // global rotations (acting on camera-axis rest offsets)
  std::vector<Vector3d> P;  // joint positions, space S
};

Matrix3d local_rot(const io::MotionFrames& m, int f, int j) {
  const float* r = &m.rotations[(size_t(f) * size_t(m.joint_count) + size_t(j)) * 9];
  Matrix3d R;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) R(a, b) = r[3 * a + b];
  return R;
}

void set_local(io::MotionFrames* m, int f, int j, const Matrix3d& R) {
  float* r = &m->rotations[(size_t(f) * size_t(m->joint_count) + size_t(j)) * 9];
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r[3 * a + b] = float(R(a, b));
}

void fk(const io::SkeletonDesc& sk, const io::MotionFrames& m, int f, Pose* p) {
  const int J = sk.joint_count();
  p->G.resize(size_t(J));
  p->P.resize(size_t(J));
  for (int j = 0; j < J; ++j) {
    const Matrix3d L = local_rot(m, f, j);
    const int par = sk.parents[size_t(j)];
    if (par < 0) {
      p->G[0] = L;
      const float* t = &m.root_translation[3 * size_t(f)];
      p->P[0] = Vector3d(t[0], t[1], t[2]);
      continue;
    }
    const Vector3d o(sk.offsets[3 * size_t(j)], sk.offsets[3 * size_t(j) + 1], sk.offsets[3 * size_t(j) + 2]);
    p->G[size_t(j)] = p->G[size_t(par)] * L;
    p->P[size_t(j)] = p->P[size_t(par)] + p->G[size_t(par)] * o;
  }
}

// Rotation taking unit a onto unit b by the shortest arc.
Matrix3d arc(const Vector3d& a, const Vector3d& b) {
  const Vector3d v = a.cross(b);
  const double c = a.dot(b), s = v.norm();
  if (s < 1e-12) return Matrix3d::Identity();  // parallel (antiparallel does not arise for a leg step)
  return Eigen::AngleAxisd(std::atan2(s, c), v / s).toRotationMatrix();
}

}  // namespace

void plant_feet(const io::SkeletonDesc& sk, const double sole_h[4], const FootPlantOptions& opt,
                io::MotionFrames* m, FootPlantReport* rep) {
  *rep = FootPlantReport();
  const int F = m->frame_count;
  if (F < 2 || sk.joint_count() != model::kNumJoints) return;
  const double dt = 1.0 / m->fps;
  const int hip[2] = {model::kHipL, model::kHipR}, knee[2] = {model::kKneeL, model::kKneeR};
  const int ankle[2] = {model::kAnkleL, model::kAnkleR};
  // 1. contacts from the heel sole points
  std::vector<Pose> pose(static_cast<size_t>(F));
  for (int f = 0; f < F; ++f) fk(sk, *m, f, &pose[size_t(f)]);
  std::vector<char> planted[2];
  for (int s = 0; s < 2; ++s) {
    planted[s].assign(size_t(F), 0);
    Vector3d prev(0, 0, 0);
    for (int f = 0; f < F; ++f) {
      const Pose& p = pose[size_t(f)];
      const Vector3d heel = p.P[size_t(ankle[s])] + sole_h[2 * s] * p.G[size_t(ankle[s])] * Vector3d(0, 1, 0);
      bool c = -heel.y() < opt.contact_height;  // world height = −S_y
      if (f > 0) {
        const double dx = heel.x() - prev.x(), dz = heel.z() - prev.z();
        if (opt.contact_speed > 0) c = c && std::sqrt(dx * dx + dz * dz) / dt < opt.contact_speed;
      }
      planted[s][size_t(f)] = c;
      prev = heel;
    }
    // drop runs shorter than min_stance_frames
    for (int f = 0; f < F;) {
      if (!planted[s][size_t(f)]) { ++f; continue; }
      int e = f;
      while (e < F && planted[s][size_t(e)]) ++e;
      if (e - f < opt.min_stance_frames)
        for (int q = f; q < e; ++q) planted[s][size_t(q)] = 0;
      f = e;
    }
  }
  // stances and anchors
  struct Stance { int side, begin, end; Vector3d anchor; Matrix3d foot; };
  std::vector<Stance> st;
  std::vector<int> stance_of[2];
  for (int s = 0; s < 2; ++s) {
    stance_of[s].assign(size_t(F), -1);
    for (int f = 0; f < F;) {
      if (!planted[s][size_t(f)]) { ++f; continue; }
      int e = f;
      Vector3d sum(0, 0, 0);
      while (e < F && planted[s][size_t(e)]) sum += pose[size_t(e)].P[size_t(ankle[s])], ++e;
      for (int q = f; q < e; ++q) stance_of[s][size_t(q)] = int(st.size());
      st.push_back({s, f, e, sum / double(e - f), pose[size_t((f + e) / 2)].G[size_t(ankle[s])]});
      rep->planted_frames[s] += e - f;
      f = e;
    }
  }
  rep->stances = int(st.size());
  if (st.empty()) return;
  // 2. root shift along the floor (x, z of S), interpolated between planted frames
  std::vector<Vector3d> shift(static_cast<size_t>(F), Vector3d(0, 0, 0));
  std::vector<char> known(size_t(F), 0);
  for (int f = 0; f < F; ++f) {
    Vector3d d(0, 0, 0);
    int n = 0;
    for (int s = 0; s < 2; ++s) {
      const int k = stance_of[s][size_t(f)];
      if (k < 0) continue;
      d += st[size_t(k)].anchor - pose[size_t(f)].P[size_t(ankle[s])];
      ++n;
    }
    if (n) {
      shift[size_t(f)] = Vector3d(d.x() / n, 0, d.z() / n);
      known[size_t(f)] = 1;
    }
  }
  int last = -1;
  for (int f = 0; f < F; ++f) {
    if (!known[size_t(f)]) continue;
    if (last < 0) {
      for (int q = 0; q < f; ++q) shift[size_t(q)] = shift[size_t(f)];
    } else {
      for (int q = last + 1; q < f; ++q) {
        const double w = double(q - last) / double(f - last);
        shift[size_t(q)] = (1 - w) * shift[size_t(last)] + w * shift[size_t(f)];
      }
    }
    last = f;
  }
  for (int q = last + 1; q < F; ++q) shift[size_t(q)] = shift[size_t(last)];
  for (int f = 0; f < F; ++f)
    for (int a = 0; a < 3; ++a) m->root_translation[3 * size_t(f) + size_t(a)] += float(shift[size_t(f)][a]);
  // 3. legs: two-bone IK onto the anchor, blended at the stance ends
  for (const Stance& S : st) {
    const int s = S.side;
    for (int f = S.begin; f < S.end; ++f) {
      const int from_end = std::min(f - S.begin, S.end - 1 - f);
      const double w = opt.blend_frames > 0 ? std::min(1.0, (from_end + 1.0) / (opt.blend_frames + 1.0)) : 1.0;
      Pose p;
      fk(sk, *m, f, &p);
      const Vector3d H = p.P[size_t(hip[s])], K = p.P[size_t(knee[s])], A = p.P[size_t(ankle[s])];
      const Vector3d T = (1 - w) * A + w * S.anchor;
      const double a = (K - H).norm(), b = (A - K).norm();
      if (!(a > 1e-6 && b > 1e-6)) continue;
      const double d = std::max(std::fabs(a - b) + 1e-4, std::min(a + b - 1e-4, (T - H).norm()));
      // knee: interior angle from the law of cosines, bent in the current plane
      Vector3d n = (K - H).cross(A - K);
      if (n.norm() < 1e-9) n = p.G[size_t(hip[s])] * Vector3d(1, 0, 0);  // straight leg: bend about the hip's x
      n.normalize();
      const double cur = std::acos(std::max(-1.0, std::min(1.0, (H - K).normalized().dot((A - K).normalized()))));
      const double want = std::acos(std::max(-1.0, std::min(1.0, (a * a + b * b - d * d) / (2 * a * b))));
      // rotating the shin about n through K by (cur − want) opens the interior angle to `want`
      // when n = (K−H) x (A−K): the shin turns away from the thigh
      const Matrix3d Rk = Eigen::AngleAxisd(cur - want, n).toRotationMatrix();
      const Vector3d A1 = K + Rk * (A - K);
      const Matrix3d Rh = arc((A1 - H).normalized(), (T - H).normalized());
      const int par = sk.parents[size_t(hip[s])];
      const Matrix3d Ghip = Rh * p.G[size_t(hip[s])];
      const Matrix3d Gknee = Rh * Rk * p.G[size_t(knee[s])];
      // the foot holds the orientation of the stance's middle frame (blended like the position)
      const Eigen::Quaterniond q0(p.G[size_t(ankle[s])]), q1(S.foot);
      const Matrix3d Gankle = q0.slerp(w, q1).toRotationMatrix();
      set_local(m, f, hip[s], p.G[size_t(par)].transpose() * Ghip);
      set_local(m, f, knee[s], Ghip.transpose() * Gknee);
      set_local(m, f, ankle[s], Gknee.transpose() * Gankle);
    }
  }
}

}  // namespace capture
}  // namespace mtc
