// capture/world_frame.h — a world frame on the ground, estimated from the captured motion.
//
// Frames and units
//   camera frame: metres, x right, y down, z forward (core/camera.h).
//   world frame : metres, right-handed, Y up (against gravity), the floor is the plane y = 0,
//                 the origin is on the floor under the pelvis of the first frame with a person,
//                 and +Z is that frame's facing direction projected onto the floor (the body
//                 model's rest faces +Z and has its LEFT at +X, so the person starts in the
//                 model's own rest frame). X_world = R (X_cam − o): R's rows are the world axes
//                 in camera coordinates, o the world origin in the camera frame. R holds the
//                 camera's pitch and roll (and the yaw that turns the person to +Z).
//
// Estimate (both modes share it):
//   up     u = normalised Σ_f unit(neck_f − mean of frame f's four sole points): the body's
//          vertical, averaged over the frames (standing and walking bodies are vertical on
//          average; the camera's pitch and roll are what u measures in camera coordinates).
//   floor  per frame the sole points (heel and toe of each foot: points on the sole under the
//          ankle and toe joints, rigidly attached to those joints) within contact_band of the
//          frame's lowest sole point along u are contact candidates; the floor's normal n is the
//          least-variance direction of the candidates with a prior towards u,
//              n = argmin_|n|=1  nᵀ (Cov(candidates) + λ (I − u uᵀ)) n,   λ = prior_m²,
//          so a still (candidates in a few cm) keeps n = u and a walk over metres tilts n to the
//          floor the feet actually touch; the floor height is the candidates' mean along n (for
//          a single image: the lowest foot).
//   The causal estimator (WorldFrameEstimator) folds frames in as they come (running sums, no
//   allocation: params.jsonl lines and the live VMC stream); estimate_world_frame() runs the
//   same on a whole sequence in two passes (u from every frame first, then the candidates and a
//   refit without the points more than 3 RMS off the plane): motion.bvh and motion.glb.
#pragma once
#include <vector>

namespace mtc {
namespace capture {

enum SolePoint : int { kHeelL = 0, kToeL, kHeelR, kToeR, kSolePoints };

// One frame's observations, camera frame, metres.
struct FootSample {
  bool person = false;
  double pelvis[3] = {}, neck[3] = {};
  double sole[kSolePoints][3] = {};  // SolePoint order
  double forward[3] = {0, 0, 1};     // facing direction of the body (Rg_0 · (0, 0, 1))
};

struct WorldFrame {
  bool valid = false;  // false until a frame with a person has been seen (R = I, o = 0)
  double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  double o[3] = {0, 0, 0};
  void to_world(const double c[3], double w[3]) const;
  // The camera-to-world transform as X_world = Rcw X_cam + t (t = −R o).
  void translation(double t[3]) const;
  // Height of camera-frame point C above the floor (world y), metres.
  double height(const double c[3]) const;
};

struct WorldFrameOptions {
  double contact_band = 0.03;  // m above the frame's lowest sole point: a contact candidate
  double prior_m = 0.05;       // λ = prior_m²: the spread below which the floor keeps n = u
};

class WorldFrameEstimator {
 public:
  explicit WorldFrameEstimator(const WorldFrameOptions& opt = WorldFrameOptions()) : opt_(opt) {}
  void reset();
  void add(const FootSample& s);  // allocation-free
  WorldFrame current() const;
  int frames_with_person() const { return n_up_; }

 private:
  WorldFrameOptions opt_;
  double up_sum_[3] = {0, 0, 0};
  int n_up_ = 0;
  double s1_[3] = {0, 0, 0}, s2_[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  double w_ = 0;
  bool have_first_ = false;
  FootSample first_;
};

// Per-frame heel/toe contact: a sole point touches the floor when it is within height_m of the
// floor (world y) and moves less than speed_mps along the floor since the previous frame
// (height alone on the first frame and after a frame without a person).
struct FootContactOptions {
  double height_m = 0.05;
  double speed_mps = 0.6;
};
class FootContactDetector {
 public:
  explicit FootContactDetector(const FootContactOptions& opt = FootContactOptions()) : opt_(opt) {}
  void reset() { have_prev_ = false; }
  // CONTACT[kSolePoints] of S against W; DT seconds since the previous sample. No allocation.
  void update(const FootSample& s, const WorldFrame& W, double dt, bool contact[kSolePoints]);

 private:
  FootContactOptions opt_;
  double prev_[kSolePoints][3] = {};
  bool have_prev_ = false;
};

WorldFrame estimate_world_frame(const std::vector<FootSample>& seq, const WorldFrameOptions& opt = WorldFrameOptions());

}  // namespace capture
}  // namespace mtc
