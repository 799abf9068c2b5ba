// io/bvh_writer.cpp — see bvh_writer.h.
#include "io/bvh_writer.h"

#include <cmath>
#include <vector>

#include "io/file.h"
#include "io/text.h"

namespace mtc {
namespace io {

void matrix_to_euler_zxy(const float R[9], double* z, double* x, double* y) {
  // R = Rz Rx Ry = [[cz cy - sz sx sy, -sz cx, cz sy + sz sx cy],
  //                 [sz cy + cz sx sy,  cz cx, sz sy - cz sx cy],
  //                 [-cx sy,            sx,    cx cy          ]]
  const double r21 = R[7] > 1 ? 1 : (R[7] < -1 ? -1 : R[7]);
  *x = std::asin(r21);
  if (std::fabs(r21) < 0.9999995) {
    *z = std::atan2(-double(R[1]), double(R[4]));
    *y = std::atan2(-double(R[6]), double(R[8]));
  } else {  // cx ~ 0: only z + y (or z - y) is defined; put it all in z
    *y = 0;
    *z = std::atan2(double(R[3]), double(R[0]));
  }
}

namespace {

void conj_yup(float R[9]) {  // C R C with C = diag(1, -1, -1)
  static const float s[3] = {1, -1, -1};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R[3 * r + c] *= s[r] * s[c];
}

void indent(std::string* s, int depth) { s->append(size_t(depth), '\t'); }

void append_vec(std::string* s, double x, double y, double z) {
  append_fixed(s, x, 6);
  s->push_back(' ');
  append_fixed(s, y, 6);
  s->push_back(' ');
  append_fixed(s, z, 6);
}

}  // namespace

Status write_bvh(const std::string& path, const SkeletonDesc& skel, const MotionFrames& motion, const BvhOptions& opt) {
  MTC_TRY(skel.validate(path));
  MTC_TRY(motion.validate(path, skel.joint_count()));
  if (!(opt.scale > 0) || !std::isfinite(opt.scale)) return Status::Errorf("%s: scale %g must be positive", path.c_str(), opt.scale);
  const int J = skel.joint_count();
  if (!opt.end_site.empty() && opt.end_site.size() != size_t(J))
    return Status::Errorf("%s: end_site has %zu entries for %d joints", path.c_str(), opt.end_site.size(), J);
  auto is_end = [&](int j) { return !opt.end_site.empty() && opt.end_site[size_t(j)]; };
  std::vector<std::vector<int>> children(static_cast<size_t>(J));
  std::vector<int> end_child(size_t(J), -1), all_children(size_t(J), 0);
  for (int j = 1; j < J; ++j) {
    const int p = skel.parents[size_t(j)];
    ++all_children[size_t(p)];
    if (is_end(j)) {
      end_child[size_t(p)] = j;
    } else {
      children[size_t(p)].push_back(j);
    }
  }
  for (int j = 1; j < J; ++j)
    if (is_end(j) && (all_children[size_t(j)] != 0 || all_children[size_t(skel.parents[size_t(j)])] != 1))
      return Status::Errorf("%s: joint %d ('%s') cannot be an End Site: it has children or siblings", path.c_str(), j,
                            skel.names[size_t(j)].c_str());
  if (is_end(0)) return Status::Error(path + ": the root cannot be an End Site");
  const double sy = opt.camera_to_yup ? -1 : 1;
  auto off = [&](int j, int k) { return double(skel.offsets[size_t(3 * j + k)]) * opt.scale * (k ? sy : 1); };

  std::string s;
  std::vector<int> order;  // depth-first order = channel order
  order.reserve(size_t(J));
  s.append("HIERARCHY\n");
  // Iterative DFS that writes braces correctly.
  struct Item { int joint; size_t next_child; int depth; };
  std::vector<Item> stack;
  stack.push_back({0, 0, 0});
  s.append("ROOT " + skel.names[0] + "\n{\n\tOFFSET 0.000000 0.000000 0.000000\n");
  s.append("\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
  order.push_back(0);
  while (!stack.empty()) {
    Item& it = stack.back();
    const auto& ch = children[size_t(it.joint)];
    if (ch.empty() && it.next_child == 0) {
      indent(&s, it.depth + 1);
      s.append("End Site\n");
      indent(&s, it.depth + 1);
      s.append("{\n");
      indent(&s, it.depth + 2);
      s.append("OFFSET ");
      double ex = 0.5 * off(it.joint, 0), ey = 0.5 * off(it.joint, 1), ez = 0.5 * off(it.joint, 2);
      if (end_child[size_t(it.joint)] >= 0) {
        const int e = end_child[size_t(it.joint)];
        ex = off(e, 0), ey = off(e, 1), ez = off(e, 2);
      }
      if (it.joint == 0 || (ex == 0 && ey == 0 && ez == 0)) { ex = 0; ey = 0.05 * opt.scale; ez = 0; }
      append_vec(&s, ex, ey, ez);
      s.push_back('\n');
      indent(&s, it.depth + 1);
      s.append("}\n");
      it.next_child = 1;
    }
    if (it.next_child >= ch.size() || ch.empty()) {
      indent(&s, it.depth);
      s.append("}\n");
      stack.pop_back();
      continue;
    }
    const int c = ch[it.next_child++];
    const int d = it.depth + 1;
    indent(&s, d);
    s.append("JOINT " + skel.names[size_t(c)] + "\n");
    indent(&s, d);
    s.append("{\n");
    indent(&s, d + 1);
    s.append("OFFSET ");
    append_vec(&s, off(c, 0), off(c, 1), off(c, 2));
    s.push_back('\n');
    indent(&s, d + 1);
    s.append("CHANNELS 3 Zrotation Xrotation Yrotation\n");
    order.push_back(c);
    stack.push_back({c, 0, d});
  }
  s.append("MOTION\nFrames: ");
  append_int(&s, motion.frame_count);
  s.append("\nFrame Time: ");
  append_fixed(&s, 1.0 / motion.fps, 8);
  s.push_back('\n');
  const double deg = 180.0 / 3.14159265358979323846;
  for (int f = 0; f < motion.frame_count; ++f) {
    const float* t = &motion.root_translation[size_t(3 * f)];
    append_vec(&s, t[0] * opt.scale, sy * t[1] * opt.scale, sy * t[2] * opt.scale);
    for (int j : order) {
      float R[9];
      motion.rotation_matrix(f, j, R);
      if (opt.camera_to_yup) conj_yup(R);
      double z, x, y;
      matrix_to_euler_zxy(R, &z, &x, &y);
      s.push_back(' ');
      append_vec(&s, z * deg, x * deg, y * deg);
    }
    s.push_back('\n');
  }
  return write_file_atomic(path, s.data(), s.size());
}

}  // namespace io
}  // namespace mtc
