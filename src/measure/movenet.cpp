// measure/movenet.cpp — see movenet.h.
#include "measure/movenet.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "core/small_sort.h"
#include "nn/embedded.h"

namespace mtc {
namespace measure {

namespace {

constexpr int kPool = 5;                    // centre peak max-pool window (SAME)
constexpr float kPeakTolerance = 1.0132789611816406e-06f;  // |c - maxpool(c)| below this: a peak
constexpr float kSpread = 0.3f;             // keypoint weighting: exp(-d^2 / (kSpread min(H, W)))
constexpr float kMinKeypointScore = 0.126953125f;

const char* const kHeadNames[6] = {
    "StatefulPartitionedCall/Sigmoid", "StatefulPartitionedCall/Sigmoid_1",
    "StatefulPartitionedCall/kpt_regress_0/conv2d_8/BiasAdd", "StatefulPartitionedCall/kpt_offset_0/conv2d_9/BiasAdd",
    "StatefulPartitionedCall/box_scale_0/conv2d_5/BiasAdd", "StatefulPartitionedCall/box_offset_0/conv2d_6/BiasAdd"};

}  // namespace

void movenet_decode(const MoveNetHeads& m, MoveNetPerson out[kMoveNetPeople]) {
  const int H = m.h, W = m.w, K = kMoveNetKeypoints, P = kMoveNetPeople;
  // 1. the P best peaks of the centre heatmap (descending score, ties by lower index)
  float best[kMoveNetPeople];
  int at[kMoveNetPeople];
  int nb = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float c = m.centre[y * W + x];
      float mx = -1e30f;
      for (int dy = -kPool / 2; dy <= kPool / 2; ++dy)
        for (int dx = -kPool / 2; dx <= kPool / 2; ++dx) {
          const int yy = y + dy, xx = x + dx;
          if (yy >= 0 && yy < H && xx >= 0 && xx < W) mx = std::max(mx, m.centre[yy * W + xx]);
        }
      const float v = std::fabs(c - mx) < kPeakTolerance ? c : 0.f;
      // insert into the sorted list (a later equal value goes after: lower index first)
      int pos = nb;
      while (pos > 0 && best[pos - 1] < v) --pos;
      if (pos >= P) continue;
      for (int k = std::min(nb, P - 1); k > pos; --k) best[k] = best[k - 1], at[k] = at[k - 1];
      best[pos] = v;
      at[pos] = y * W + x;
      nb = std::min(nb + 1, P);
    }
  // 2. boxes and regressed keypoints, in grid cells
  float box[kMoveNetPeople][4];  // ymin, xmin, ymax, xmax
  float ry[kMoveNetPeople][kMoveNetKeypoints], rx[kMoveNetPeople][kMoveNetKeypoints];
  for (int i = 0; i < P; ++i) {
    const int y = at[i] / W, x = at[i] % W, c = at[i];
    const float h = std::max(0.f, m.box_scale[2 * c]), w = std::max(0.f, m.box_scale[2 * c + 1]);
    const float cy = float(y) + m.box_offset[2 * c], cx = float(x) + m.box_offset[2 * c + 1];
    box[i][0] = std::min(std::max(cy - 0.5f * h, 0.f), float(H));
    box[i][1] = std::min(std::max(cx - 0.5f * w, 0.f), float(W));
    box[i][2] = std::min(std::max(cy + 0.5f * h, 0.f), float(H));
    box[i][3] = std::min(std::max(cx + 0.5f * w, 0.f), float(W));
    for (int k = 0; k < K; ++k) {
      ry[i][k] = float(y) + m.regress[c * 2 * K + 2 * k];
      rx[i][k] = float(x) + m.regress[c * 2 * K + 2 * k + 1];
    }
    MoveNetPerson& o = out[i];
    o = MoveNetPerson();
    o.ymin = std::min(std::max(box[i][0] / float(H), 0.f), 1.f);
    o.xmin = std::min(std::max(box[i][1] / float(W), 0.f), 1.f);
    o.ymax = std::min(std::max(box[i][2] / float(H), 0.f), 1.f);
    o.xmax = std::min(std::max(box[i][3] / float(W), 0.f), 1.f);
  }
  const float inv_spread = 1.f / (kSpread * float(std::min(H, W)));
  auto weight = [&](int j, int k, int y, int x) {
    if (!(float(y) >= box[j][0] && float(y) < box[j][2] && float(x) >= box[j][1] && float(x) < box[j][3])) return 0.f;
    const float dy = float(y) - ry[j][k], dx = float(x) - rx[j][k];
    return m.heat[(y * W + x) * K + k] * std::exp(-(dy * dy + dx * dx) * inv_spread);
  };
  // 3. keypoints: the best weighted heatmap cell inside the box (ArgMax: first maximum)
  for (int i = 0; i < P; ++i) {
    MoveNetPerson& o = out[i];
    float sum = 0;
    int count = 0;
    for (int k = 0; k < K; ++k) {
      float bw = -1.f;
      int by = 0, bx = 0;
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
          const float v = weight(i, k, y, x);
          if (v > bw) bw = v, by = y, bx = x;
        }
      const int q = by * W + bx;
      o.kp[k] = {(float(bx) + m.offset[q * 2 * K + 2 * k + 1]) / float(W),
                 (float(by) + m.offset[q * 2 * K + 2 * k]) / float(H)};
      float s = 0;
      for (int j = 0; j < P; ++j) s = std::max(s, weight(j, k, by, bx));
      o.kp_score[k] = s;
      if (s > kMinKeypointScore) sum += best[i] * s, ++count;
    }
    // 4. person score
    o.score = sum / float(std::max(count, 1));
  }
}

namespace {
std::string movenet_path(const std::string& models_dir) { return models_dir + "/movenet-multipose.mtcnet"; }
}  // namespace

bool movenet_available(const std::string& models_dir) {
  const std::string path = movenet_path(models_dir);
  if (nn::is_embedded_path(path)) return nn::find_embedded_file(path) != nullptr;
  return access(path.c_str(), R_OK) == 0;
}

Status MoveNet::init(const std::string& models_dir, ThreadPool* pool) {
  const std::string path = movenet_path(models_dir);
  MTC_TRY(nn::Net::load_file(path, pool, &net_));
  for (int h = 0; h < 6; ++h) {
    out_[h] = net_.output_index(kHeadNames[h]);
    if (out_[h] < 0) return Status::Error(path + ": no output '" + std::string(kHeadNames[h]) + "' (convert it with mk/people.mk)");
  }
  const std::vector<int>& is = net_.input_shape(0);
  if (net_.input_count() != 1 || is.size() != 4 || is[3] != 3 || is[1] % 4 || is[2] % 4)
    return Status::Error(path + ": expected one NHWC RGB input with sides divisible by 4");
  return Status::Ok();
}

Status MoveNet::replicate(const MoveNet& src, ThreadPool* pool) {
  if (!src.ready()) return Status::Error("movenet: replicate() of a MoveNet that was not initialised");
  MTC_TRY(src.net_.replicate(pool, &net_));
  for (int h = 0; h < 6; ++h) out_[h] = src.out_[h];
  return Status::Ok();
}

Status MoveNet::decode(MoveNetPerson out[kMoveNetPeople]) const {
  const std::vector<int>& s = net_.output_shape(out_[0]);
  const int h = s[1], w = s[2];
  const int ch[6] = {1, kMoveNetKeypoints, 2 * kMoveNetKeypoints, 2 * kMoveNetKeypoints, 2, 2};
  for (int i = 0; i < 6; ++i) {
    const std::vector<int>& t = net_.output_shape(out_[i]);
    if (t.size() != 4 || t[1] != h || t[2] != w || t[3] != ch[i])
      return Status::Errorf("movenet: head %d has an unexpected shape", i);
  }
  MoveNetHeads m{net_.output_data(out_[0]), net_.output_data(out_[1]), net_.output_data(out_[2]),
                 net_.output_data(out_[3]), net_.output_data(out_[4]), net_.output_data(out_[5]), h, w};
  movenet_decode(m, out);
  return Status::Ok();
}

Status MoveNet::detect(const ImageU8& frame, float min_score, MoveNetPerson* out, int* n) {
  *n = 0;
  if (!ready()) return Status::Error("movenet: not initialised");
  const int IH = net_.input_shape(0)[1], IW = net_.input_shape(0)[2];
  // tensor px -> image px: one scale, the longer side filling the input, origin at the top-left
  const float s = std::max(float(frame.width()) / float(IW), float(frame.height()) / float(IH));
  return detect_mapped(frame, s, 0.f, 0.f, min_score, out, n);
}

Status MoveNet::detect_square(const ImageU8& frame, float x0, float y0, float side, float min_score, MoveNetPerson* out,
                              int* n) {
  *n = 0;
  if (!ready()) return Status::Error("movenet: not initialised");
  if (!(side > 1.f)) return Status::Errorf("movenet: square of side %g px", double(side));
  const int IH = net_.input_shape(0)[1], IW = net_.input_shape(0)[2];
  return detect_mapped(frame, side / float(std::max(IW, IH)), x0, y0, min_score, out, n);
}

Status MoveNet::detect_mapped(const ImageU8& frame, float s, float x0, float y0, float min_score, MoveNetPerson* out,
                              int* n) {
  *n = 0;
  if (frame.channels() != 3 || frame.empty())
    return Status::Errorf("movenet: expected an RGB8 image, got %dx%dx%d", frame.width(), frame.height(), frame.channels());
  const int IH = net_.input_shape(0)[1], IW = net_.input_shape(0)[2];
  Affine2 A;
  A.a = A.e = s;
  A.c = x0, A.f = y0;
  float* in = net_.input_data(0);
  MTC_TRY(warp_to_tensor(frame, A, IW, IH, {0.f, 255.f}, Border::kZeroOutside, in));
  for (size_t i = 0, e = size_t(IW) * IH * 3; i < e; ++i) in[i] = std::nearbyint(in[i]);
  MTC_TRY(net_.forward().prepend("movenet-multipose"));
  MoveNetPerson c[kMoveNetPeople];
  MTC_TRY(decode(c));
  for (int i = 0; i < kMoveNetPeople; ++i) {
    if (!(c[i].score >= min_score)) continue;
    MoveNetPerson& o = out[(*n)++];
    o = c[i];
    o.xmin = o.xmin * (IW * s) + x0, o.xmax = o.xmax * (IW * s) + x0, o.ymin = o.ymin * (IH * s) + y0,
    o.ymax = o.ymax * (IH * s) + y0;
    for (int k = 0; k < kMoveNetKeypoints; ++k) o.kp[k] = {o.kp[k].x * IW * s + x0, o.kp[k].y * IH * s + y0};
  }
  small_stable_sort(out, out + *n, [](const MoveNetPerson& a, const MoveNetPerson& b) { return a.score > b.score; });
  return Status::Ok();
}

}  // namespace measure
}  // namespace mtc
