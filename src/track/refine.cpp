// track/refine.cpp — stage 3 refinement (paper Sec. 3.4, Eqs. 3.12–3.16); see refine.h.
#include "track/refine.h"

#include <cmath>
#include <cstring>

namespace mtc {
namespace track {

namespace {
constexpr int kFreeJoints = model::kNumBodyJoints;  // θ_0..θ_21 free
constexpr int kFreeTheta = 3 * kFreeJoints;         // 66
constexpr int kFree = kFreeTheta + 3;               // + t
constexpr double kCmPerM = 100.0;                   // Eq. 3.15 in centimetres (Adam's unit)
}  // namespace

TrackOptions::TrackOptions() {
  lm.max_iterations = 30;
  lm.function_tolerance = 1e-6;
  lm.parameter_tolerance = 1e-8;
  lm.gradient_tolerance = 1e-10;
}

// The LM problem of Eq. 3.16 over x = (θ_0..θ_21, t); everything else fixed at Tracker::base_.
class Tracker::Problem : public fit::LmProblem {
 public:
  explicit Problem(Tracker* t) : t_(t) {}
  int num_residuals() const override { return 2 * t_->n_tex_ + kFreeJoints + 3 * t_->n_parts_; }
  int num_parameters() const override { return kFree; }

  bool evaluate(const double* x, double* r, double* J) override {
    Tracker& T = *t_;
    model::Params p = T.base_;
    for (int j = 0; j < kFreeJoints; ++j)
      for (int a = 0; a < 3; ++a) p.theta[j][a] = x[3 * j + a];
    for (int a = 0; a < 3; ++a) p.t[a] = x[kFreeTheta + a];
    const int P = T.P_;
    int col[kFree];
    for (int c = 0; c < kFreeTheta; ++c) col[c] = c;  // model column 3j + a
    for (int a = 0; a < 3; ++a) col[kFreeTheta + a] = T.m_->col_t(a);
    const bool want = J != nullptr;
    int row = 0;

    // Eq. 3.14: r = sqrt(2 w_tex stride) (Π(v_n^+) − v'_n).
    T.ev_.vertices(p, T.verts_.data(), want ? T.tex_ids_.data() : nullptr, want ? T.n_tex_ : 0,
                   want ? T.vjac_.data() : nullptr);
    const double s_tex = std::sqrt(2.0 * T.opt_.w_tex * T.opt_.vertex_stride);
    for (int i = 0; i < T.n_tex_; ++i, row += 2) {
      const double* X = &T.verts_[3 * size_t(T.tex_ids_[i])];
      if (!(X[2] > T.opt_.raster.near_z)) return false;
      double uv[2];
      T.cam_.project(X, uv);
      r[row] = s_tex * (uv[0] - T.tex_dest_[2 * i]);
      r[row + 1] = s_tex * (uv[1] - T.tex_dest_[2 * i + 1]);
      if (!want) continue;
      double pj[6];
      T.cam_.project_jacobian(X, pj);
      const double* d0 = &T.vjac_[(3 * size_t(i)) * P];
      const double* d1 = d0 + P;
      const double* d2 = d1 + P;
      double* J0 = J + size_t(row) * kFree;
      double* J1 = J0 + kFree;
      for (int c = 0; c < kFree; ++c) {
        const int k = col[c];
        J0[c] = s_tex * (pj[0] * d0[k] + pj[2] * d2[k]);
        J1[c] = s_tex * (pj[4] * d1[k] + pj[5] * d2[k]);
      }
    }

    // Eq. 3.15: r = sqrt(2 w_Δz) (J_m^{+z} − J_m^z(i)), centimetres.
    T.ev_.joints(p, T.joints_.data(), want ? T.jjac_.data() : nullptr);
    const double s_dz = std::sqrt(2.0 * T.opt_.w_dz) * kCmPerM;
    for (int m = 0; m < kFreeJoints; ++m, ++row) {
      r[row] = s_dz * (T.joints_[3 * m + 2] - T.prev_jz_[m]);
      if (!want) continue;
      const double* d = &T.jjac_[size_t(3 * m + 2) * P];
      double* Jr = J + size_t(row) * kFree;
      for (int c = 0; c < kFree; ++c) Jr[c] = s_dz * d[col[c]];
    }

    // Eq. 3.5 in 3.16: r = sqrt(w c) (P̃ − P̂), P̃ = d / |d|, d = K_n − K_m.
    if (T.n_parts_ > 0) {
      T.ev_.keypoints(p, T.kp_ids_.data(), T.n_kp_, T.kp_.data(), want ? T.kjac_.data() : nullptr);
      for (int q = 0; q < T.n_parts_; ++q, row += 3) {
        const int a = T.part_a_[q], b = T.part_b_[q];
        double d[3], u[3];
        for (int k = 0; k < 3; ++k) d[k] = T.kp_[3 * b + k] - T.kp_[3 * a + k];
        const double L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        if (!(L > 1e-9)) return false;
        for (int k = 0; k < 3; ++k) u[k] = d[k] / L;
        const double w = T.part_w_[q];
        for (int k = 0; k < 3; ++k) r[row + k] = w * (u[k] - T.part_dir_[3 * q + k]);
        if (!want) continue;
        // dP̃/dd = (I − u uᵀ) / |d|.
        double G[9];
        for (int i = 0; i < 3; ++i)
          for (int k = 0; k < 3; ++k) G[3 * i + k] = w * ((i == k ? 1.0 : 0.0) - u[i] * u[k]) / L;
        for (int i = 0; i < 3; ++i) {
          double* Jr = J + size_t(row + i) * kFree;
          for (int c = 0; c < kFree; ++c) {
            double s = 0;
            for (int k = 0; k < 3; ++k)
              s += G[3 * i + k] * (T.kjac_[size_t(3 * b + k) * P + col[c]] - T.kjac_[size_t(3 * a + k) * P + col[c]]);
            Jr[c] = s;
          }
        }
      }
    }
    return true;
  }

 private:
  Tracker* t_;
};

Status Tracker::init(const model::BodyModel* model, const PinholeCamera& cam, int max_width, int max_height,
                     const TrackOptions& opt, ThreadPool* pool) {
  if (!model || model->num_vertices() <= 0) return Status::Error("track: init needs a loaded body model");
  if (cam.width <= 0 || cam.height <= 0 || cam.width > max_width || cam.height > max_height)
    return Status::Errorf("track: camera frame %dx%d outside the planned maximum %dx%d", cam.width, cam.height,
                          max_width, max_height);
  if (opt.vertex_stride < 1 || opt.atlas_size < 8)
    return Status::Errorf("track: bad options (vertex_stride %d, atlas_size %d)", opt.vertex_stride, opt.atlas_size);
  m_ = model;
  cam_ = cam;
  opt_ = opt;
  V_ = model->num_vertices();
  P_ = model->num_params();
  Status st = ev_.init(model);
  if (!st.ok()) return st;
  st = raster_.init(max_width, max_height, V_);
  if (!st.ok()) return st;
  // The model's UVs have v up (OBJ); render/texture.h wants v down.
  const int nuv = model->num_uvs();
  uv_flipped_.resize(2 * size_t(nuv));
  for (int i = 0; i < nuv; ++i) {
    uv_flipped_[2 * i] = model->uvs()[2 * i];
    uv_flipped_[2 * i + 1] = 1.0f - model->uvs()[2 * i + 1];
  }
  render::UvView uv{uv_flipped_.data(), nuv, model->triangle_uvs()};
  st = mapper_.init(opt.atlas_size, opt.atlas_size, 3, model->num_triangles(), model->triangles(), V_, uv, pool);
  if (!st.ok()) return st;
  mapper_.make_atlas(&atlas_);
  st = targets_.init(max_width, max_height, V_, opt.flow, pool);
  if (!st.ok()) return st;
  synth_.reserve(max_width, max_height, 3);

  max_tex_ = (V_ + opt.vertex_stride - 1) / opt.vertex_stride;
  max_parts_ = int(model->body_parts().size());
  max_kp_ = 2 * max_parts_;
  verts_.assign(3 * size_t(V_), 0.0);
  vpx_.assign(2 * size_t(V_), 0.0);
  dest_.assign(2 * size_t(V_), 0.0);
  vis_.assign(V_, 0);
  ok_.assign(V_, 0);
  tex_ids_.assign(max_tex_, 0);
  tex_dest_.assign(2 * size_t(max_tex_), 0.0);
  prev_jz_.assign(kFreeJoints, 0.0);
  joints_.assign(3 * model::kNumJoints, 0.0);
  jjac_.assign(size_t(3 * model::kNumJoints) * P_, 0.0);
  vjac_.assign(3 * size_t(max_tex_) * P_, 0.0);
  kp_ids_.assign(std::max(1, max_kp_), 0);
  part_a_.assign(std::max(1, max_parts_), 0);
  part_b_.assign(std::max(1, max_parts_), 0);
  part_dir_.assign(3 * size_t(std::max(1, max_parts_)), 0.0);
  part_w_.assign(std::max(1, max_parts_), 0.0);
  kp_.assign(3 * size_t(std::max(1, max_kp_)), 0.0);
  kjac_.assign(3 * size_t(std::max(1, max_kp_)) * P_, 0.0);
  kp_slot_.assign(model::kNumKeypoints, -1);
  const int max_m = 2 * max_tex_ + kFreeJoints + 3 * max_parts_;
  return lm_.init(max_m, kFree);
}

void Tracker::mesh_view(const double* verts, render::MeshView* mv) const {
  mv->vertices = verts;
  mv->num_vertices = V_;
  mv->triangles = m_->triangles();
  mv->num_triangles = m_->num_triangles();
}

Status Tracker::refine(const ImageU8& prev_frame, const model::Params& prev_psi_plus, const ImageU8& frame,
                       const model::Params& psi_stage2, const PartObservations* parts, model::Params* psi_plus_out,
                       TrackReport* report) {
  if (!m_) return Status::Error("track: refine before init");
  if (!psi_plus_out) return Status::Error("track: refine needs an output");
  for (const ImageU8* im : {&prev_frame, &frame})
    if (im->width() != cam_.width || im->height() != cam_.height || im->channels() != 3)
      return Status::Errorf("track: %s frame is %dx%dx%d, expected %dx%dx3 (the tracker's camera)",
                            im == &frame ? "current" : "previous", im->width(), im->height(), im->channels(),
                            cam_.width, cam_.height);
  if (parts && parts->num_parts != max_parts_)
    return Status::Errorf("track: %d part orientations given, the model has %d body parts", parts->num_parts,
                          max_parts_);
  TrackReport rep;
  render::MeshView mv;
  mesh_view(verts_.data(), &mv);

  // Eq. 3.12: T_i from I_i and M(Ψ_i^+).
  ev_.vertices(prev_psi_plus, verts_.data(), nullptr, 0, nullptr);
  Status st = raster_.rasterize(cam_, mv, opt_.raster);
  if (!st.ok()) return st;
  st = mapper_.extract(prev_frame, cam_, mv, raster_, &atlas_, opt_.raster);
  if (!st.ok()) return st;
  ev_.joints(prev_psi_plus, joints_.data(), nullptr);
  for (int m = 0; m < kFreeJoints; ++m) prev_jz_[m] = joints_[3 * m + 2];

  base_ = psi_stage2;
  std::memcpy(base_.phi, prev_psi_plus.phi, sizeof(base_.phi));  // φ_{i+1}^+ = φ_i^+
  // Body POF measurements (Eq. 3.5 with w = 25).
  n_parts_ = n_kp_ = 0;
  if (parts) {
    const std::vector<model::Part>& bp = m_->body_parts();
    for (int q = 0; q < max_parts_; ++q) {
      const double c = parts->conf ? parts->conf[q] : 1.0;
      const double* d = parts->dir[q];
      const double L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      if (!(c > 0) || !(L > 1e-6)) continue;
      int slot[2];
      const int ids[2] = {bp[q].parent_kp, bp[q].child_kp};
      for (int e = 0; e < 2; ++e) {
        if (kp_slot_[ids[e]] < 0) {
          kp_slot_[ids[e]] = n_kp_;
          kp_ids_[n_kp_++] = ids[e];
        }
        slot[e] = kp_slot_[ids[e]];
      }
      part_a_[n_parts_] = slot[0];
      part_b_[n_parts_] = slot[1];
      for (int k = 0; k < 3; ++k) part_dir_[3 * n_parts_ + k] = d[k] / L;
      part_w_[n_parts_] = std::sqrt(opt_.w_pof_body * c);
      ++n_parts_;
    }
    for (int i = 0; i < n_kp_; ++i) kp_slot_[kp_ids_[i]] = -1;
  }
  rep.pof_parts = n_parts_;

  *psi_plus_out = base_;
  // Each round: synthetic image at the current estimate, flow, LM (round 1 is the paper's).
  for (int round = 0; round < opt_.rounds; ++round) {
    if (round > 0) base_ = *psi_plus_out;
    // Eq. 3.13: the synthetic image R(M(Ψ_{i+1}), T_i) over I_{i+1}, and its flow to I_{i+1}.
    ev_.vertices(base_, verts_.data(), nullptr, 0, nullptr);
    st = raster_.rasterize(cam_, mv, opt_.raster);
    if (!st.ok()) return st;
    st = mapper_.render(raster_, atlas_, &frame, &synth_, nullptr);
    if (!st.ok()) return st;
    std::memcpy(vpx_.data(), raster_.vertex_pixels(), sizeof(double) * 2 * size_t(V_));
    std::memcpy(vis_.data(), raster_.vertex_visible(), size_t(V_));
    rep.visible = 0;
    for (int n = 0; n < V_; ++n) rep.visible += vis_[n];
    st = targets_.compute(synth_, frame, vpx_.data(), vis_.data(), V_, dest_.data(), ok_.data(), &rep.flow_kept);
    if (!st.ok()) return Status::Error("track: flow of the synthetic image: " + st.message());

    n_tex_ = 0;
    for (int n = 0; n < V_; n += opt_.vertex_stride) {
      if (!ok_[n]) continue;
      tex_ids_[n_tex_] = n;
      tex_dest_[2 * n_tex_] = dest_[2 * size_t(n)];
      tex_dest_[2 * n_tex_ + 1] = dest_[2 * size_t(n) + 1];
      ++n_tex_;
    }
    rep.tex_vertices = n_tex_;
    if (n_tex_ < opt_.min_tex_vertices) break;
    // Eq. 3.16, initialised from Ψ_{i+1} (first round) or the previous round.
    double x[kFree];
    for (int j = 0; j < kFreeJoints; ++j)
      for (int a = 0; a < 3; ++a) x[3 * j + a] = base_.theta[j][a];
    for (int a = 0; a < 3; ++a) x[kFreeTheta + a] = base_.t[a];
    Problem problem(this);
    st = lm_.solve(problem, opt_.lm, x, &rep.lm);
    if (!st.ok()) return st;
    if (rep.lm.termination == fit::LmTermination::kInvalidStart ||
        rep.lm.termination == fit::LmTermination::kNumericalFailure)
      break;
    for (int j = 0; j < kFreeJoints; ++j)
      for (int a = 0; a < 3; ++a) psi_plus_out->theta[j][a] = x[3 * j + a];
    for (int a = 0; a < 3; ++a) psi_plus_out->t[a] = x[kFreeTheta + a];
    rep.refined = true;
  }
  if (report) *report = rep;
  return Status::Ok();
}

}  // namespace track
}  // namespace mtc
