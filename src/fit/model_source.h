// fit/model_source.h — the body model of model/body_model.h as the fitter's KeypointSource.
//
// Keypoints (local numbering of this layout; positions camera frame metres, from
// model::Evaluator::keypoints, Jacobian columns in the model's own layout θ, φ, σ, t):
//   [0, 33)   BlazePose's 33 landmarks (model keypoints 0..32)
//   33, 34    mid-shoulder, mid-hip (averages of the model's shoulder / hip keypoints)
//   [35, 56)  left hand, MediaPipe order; [56, 77) right hand
//   [77, 129) 52 face-mesh landmarks on the brows (10), nose (10), eyes (12) and lips (20 outer
//             and inner), no contour (Eq. 3.9, App. C.2); each is the model's barycentric point
//             of that MediaPipe face-mesh row
// Parts: the torso / limb parts of fit/skeleton.h over these keypoints, the model's 20 hand
// parts per hand, and ankle -> foot index per foot. Priors: the model's body prior (CMU) and
// hand priors. Expression: all kExprFit coefficients (at most the model's) are freed when the
// face is seen (Eq. 3.9), regularised by R_σ (Eq. 3.10).
#pragma once
#include <vector>

#include "core/zero_pages.h"
#include "fit/source.h"
#include "model/body_model.h"

namespace mtc {
namespace fit {

class ModelSource : public KeypointSource {
 public:
  static constexpr int kNumFace = 52;
  static constexpr int kNumKp = 77 + kNumFace;
  static constexpr int kHandL = 35, kHandR = 56, kFace = 77;
  static constexpr int kExprFit = 18;
  static const int kFaceRows[kNumFace];
  // MODEL must outlive the source. Allocates (once).
  Status init(const model::BodyModel* model);
  const Layout& layout() const override { return layout_; }
  void keypoints(const double* psi, const int* ids, int n, double* out, double* jac) override;
  void joint_rotation(const double* psi, int j, double R[9]) override;
  void joints(const double* psi, double* out) override;
  const model::BodyModel* model() const { return m_; }
  PriorDef body_prior() const override { return body_; }
  PriorDef hand_prior(int side) const override { return hand_[side]; }
  // The model's joint limits (model::BodyModel::limit_lo / limit_hi) of body joints 1..21.
  LimitDef body_limits() const override {
    return LimitDef{3, 3 * (model::kNumBodyJoints - 1), m_->limit_lo() + 3, m_->limit_hi() + 3};
  }

 private:
  void to_params(const double* psi);
  const model::BodyModel* m_ = nullptr;
  model::Evaluator ev_;
  model::Params p_;
  Layout layout_;
  int mid_[2][2];  // model keypoints averaged for local 33 (mid-shoulder), 34 (mid-hip)
  int model_id_[kNumKp];  // single model keypoint of each local keypoint (-1 for the averages)
  PriorDef body_, hand_[2];
  std::vector<int> ids_;
  std::vector<double> out_, joints_;
  // keypoint Jacobian planned for 2 kMaxKeypoints rows of 3: zero pages, resident only for the
  // rows evaluate() writes (the keypoints a frame has)
  std::vector<double, ZeroPageAllocator<double>> jac_;
};

}  // namespace fit
}  // namespace mtc
