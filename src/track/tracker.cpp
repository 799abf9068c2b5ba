// track/tracker.cpp — stage 3 refinement (paper Sec. 3.4, Eqs. 3.12–3.16); see tracker.h.
#include "track/tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "core/timing.h"

namespace mtc {
namespace track {

namespace {
using Clock = std::chrono::steady_clock;
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

constexpr int kMaxWorkScale = 32;

// IN (RGB8) area-averaged by S (a power of two, >= 2) into OUT, (W / S) x (H / S): pixel (x, y) of
// OUT is the rounded mean of IN's S x S pixels [S x, S x + S) x [S y, S y + S), so a frame position
// p (pixel centres at i + 0.5, core/image.h) is p / S in OUT; a last partial block row or column is
// dropped. SUMS: (W / S) x 3 scratch.
void area_average(const ImageU8& in, int s, ImageU8* out, uint32_t* sums) {
  const int ow = in.width() / s, oh = in.height() / s;
  out->reset(ow, oh, 3);
  int shift = 0;
  while ((1 << shift) < s * s) ++shift;
  const uint32_t half = uint32_t(s) * uint32_t(s) / 2;
  for (int y = 0; y < oh; ++y) {
    uint8_t* o = out->row(y);
    if (s == 2) {  // the common case: two rows, 2 x 2 blocks
      const uint8_t* r0 = in.row(2 * y);
      const uint8_t* r1 = in.row(2 * y + 1);
      for (int x = 0; x < ow; ++x, r0 += 6, r1 += 6, o += 3) {
        o[0] = uint8_t((r0[0] + r0[3] + r1[0] + r1[3] + 2) >> 2);
        o[1] = uint8_t((r0[1] + r0[4] + r1[1] + r1[4] + 2) >> 2);
        o[2] = uint8_t((r0[2] + r0[5] + r1[2] + r1[5] + 2) >> 2);
      }
      continue;
    }
    std::fill(sums, sums + 3 * size_t(ow), uint32_t(0));
    for (int dy = 0; dy < s; ++dy) {
      const uint8_t* r = in.row(s * y + dy);
      for (int x = 0; x < ow; ++x) {
        uint32_t a = 0, b = 0, c = 0;
        for (int dx = 0; dx < s; ++dx, r += 3) a += r[0], b += r[1], c += r[2];
        sums[3 * x] += a, sums[3 * x + 1] += b, sums[3 * x + 2] += c;
      }
    }
    for (int k = 0; k < 3 * ow; ++k) o[k] = uint8_t((sums[k] + half) >> shift);
  }
}
}  // namespace

const char* term_name(Term t) {
  switch (t) {
    case Term::kTexture: return "F_tex (Eq. 3.14)";
    case Term::kDepth: return "F_dz (Eq. 3.15)";
    case Term::kDepthRelative: return "pelvis-relative F_dz (not in the paper)";
    case Term::kStage2Pull: return "pull to stage 2 (not in the paper)";
    case Term::kUnseen: return "smoothness of unseen joints (not in the paper)";
    case Term::kPof: return "F_POF (Eq. 3.5 in 3.16)";
    case Term::kFace: return "F^F (Eq. 3.9 in 3.16)";
    case Term::kBody2d: return "body 2D anchor (not in the paper)";
    case Term::kThetaPrior: return "theta prior (not in the paper)";
  }
  return "?";
}

int Tracker::term_rows(Term t) const {
  switch (t) {
    case Term::kTexture: return tex_.rows();
    case Term::kDepth: return depth_.rows();
    case Term::kDepthRelative: return depth_.relative_rows();
    case Term::kStage2Pull: return pull_.rows();
    case Term::kUnseen: return unseen_.rows();
    case Term::kPof: return pof_.rows();
    case Term::kFace: return face_.rows();
    case Term::kBody2d: return body2d_.rows();
    case Term::kThetaPrior: return prior_.rows();
  }
  return 0;
}

Tracker::RowLayout Tracker::row_layout_() const {
  RowLayout L;
  L.first[0] = 0;
  for (int t = 0; t < kNumTerms; ++t) L.first[t + 1] = L.first[t] + term_rows(Term(t));
  return L;
}

// The LM problem of Eq. 3.16 over x = (θ of the free joints, t); everything else fixed at base_.
class Tracker::Problem : public fit::LmProblem {
 public:
  explicit Problem(Tracker* t) : t_(t) {}
  int num_residuals() const override { return t_->last_num_residuals(); }
  int num_parameters() const override { return t_->last_num_parameters(); }
  bool evaluate(const double* x, double* r, double* J) override {
    const auto a = Clock::now();
    const bool ok = t_->evaluate_last(x, r, J);
    ms_eval += ms_between(a, Clock::now());
    ++evals;
    return ok;
  }
  // The LM gets JᵀJ and Jᵀr from the moments (no dense m x n J).
  bool has_normal_equations() const override { return true; }
  bool evaluate_normal(const double* x, double* r, double* A, double* g) override {
    const auto a = Clock::now();
    const bool ok = t_->evaluate_last_normal(x, r, A, g);
    ms_eval += ms_between(a, Clock::now());
    ++evals;
    return ok;
  }
  // Trial points: r only (posed vertices, no Jacobian blocks, the same values as
  // evaluate_last_normal's r); a rejected step then costs ~1/5 of a full evaluation.
  bool has_residuals() const override { return true; }
  bool evaluate_residuals(const double* x, double* r) override {
    const auto a = Clock::now();
    const bool ok = t_->evaluate_last(x, r, nullptr);
    ms_eval += ms_between(a, Clock::now());
    ++res_evals;
    return ok;
  }
  double ms_eval = 0;
  int evals = 0, res_evals = 0;

 private:
  Tracker* t_;
};

void Tracker::pack(const model::Params& p, double* x) const {
  const int n = kin_.num_free();
  for (int s = 0; s < n; ++s)
    for (int a = 0; a < 3; ++a) x[3 * s + a] = p.theta[kin_.free_joint(s)][a];
  for (int a = 0; a < 3; ++a) x[3 * n + a] = p.t[a];
}

void Tracker::pose_(const double* x, bool want_jac) {
  tex_.use(x, last_num_parameters(), want_jac);
  cur_ = base_;
  const int n = kin_.num_free();
  for (int s = 0; s < n; ++s)
    for (int a = 0; a < 3; ++a) cur_.theta[kin_.free_joint(s)][a] = x[3 * s + a];
  for (int a = 0; a < 3; ++a) cur_.t[a] = x[3 * n + a];
  kin_.pose(cur_, want_jac);
}

// The rows after F_tex, in the term list's order, into R (from the first of them) and, when
// non-null, the dense J (its row of the first of them). The point Jacobians of point_rows_ and the
// keypoints are kept zero between calls (only touched columns cleared).
bool Tracker::other_residuals_(double* r, double* J) {
  const bool want = J != nullptr;
  const int nf = last_num_parameters();
  const RowLayout L = row_layout_();
  const int r0 = L.first[int(Term::kDepth)];
  const auto at = [&](Term t) { return r + (L.first[int(t)] - r0); };
  const auto jat = [&](Term t) { return want ? J + size_t(L.first[int(t)] - r0) * nf : nullptr; };
  depth_.residuals(kin_, point_rows_, at(Term::kDepth), jat(Term::kDepth));
  depth_.relative_residuals(kin_, point_rows_, at(Term::kDepthRelative), jat(Term::kDepthRelative));
  pull_.residuals(kin_, point_rows_, at(Term::kStage2Pull), jat(Term::kStage2Pull));
  unseen_.residuals(kin_, point_rows_, at(Term::kUnseen), jat(Term::kUnseen));
  // The keypoints F_POF and F^F use, posed with their Jacobians.
  kp_.pose(kin_, want);
  const bool ok = pof_.residuals(kin_, kp_, point_rows_, at(Term::kPof), jat(Term::kPof)) &&
                  face_.residuals(kin_, kp_, point_rows_, at(Term::kFace), jat(Term::kFace)) &&
                  body2d_.residuals(kin_, kp_, point_rows_, at(Term::kBody2d), jat(Term::kBody2d));
  if (want) kp_.clear_jacobians(kin_, point_rows_.cand.data());
  if (!ok) return false;
  prior_.residuals(kin_, cur_, at(Term::kThetaPrior), jat(Term::kThetaPrior));
  return true;
}

// The same rows' R, and their JᵀJ, Jᵀr into S: a point costs O(tree depth), not O(columns²).
bool Tracker::other_normal_(double* r, MomentSink& S) {
  if (!other_residuals_(r, nullptr)) return false;  // r and the posed keypoints
  const RowLayout L = row_layout_();
  const int r0 = L.first[int(Term::kDepth)];
  const auto at = [&](Term t) { return r + (L.first[int(t)] - r0); };
  JointMoments jm;
  depth_.add_normal(at(Term::kDepth), &jm);
  pull_.add_normal(at(Term::kStage2Pull), &jm);
  unseen_.add_normal(at(Term::kUnseen), &jm);
  depth_.add_relative_normal(at(Term::kDepthRelative), &jm);
  jm.flush(kin_, S);
  kp_.make_terms(kin_);
  pof_.add_normal(kin_, kp_, at(Term::kPof), S);
  face_.add_normal(kin_, kp_, at(Term::kFace), S);
  body2d_.add_normal(kin_, kp_, at(Term::kBody2d), S);
  prior_.add_normal(at(Term::kThetaPrior), S);
  return true;
}

bool Tracker::evaluate_last(const double* x, double* r, double* J) {
  const bool want = J != nullptr;
  pose_(x, want);
  const int nf = last_num_parameters();
  // F_tex and the other terms' rows in two fixed tasks of one pool job: task 0 the other rows and
  // the first kTexShare0 / 256 of the F_tex vertices, task 1 the rest (about equal work; every row
  // is computed the same way whatever the thread count). A residual-only evaluation keeps its F_tex
  // values for a full evaluation at the same x.
  if (!want) tex_.invalidate();
  const int n_tex = tex_.num_vertices();
  const int split = int(int64_t(n_tex) * kTexShare0 / 256);
  const int row = term_first_row(Term::kDepth);
  auto task = [&](int c) {
    bool ok = true;
    if (c == 0) ok = other_residuals_(r + row, want ? J + size_t(row) * nf : nullptr);
    ok = ok && tex_.residuals(kin_, c == 0 ? 0 : split, c == 0 ? split : n_tex, r, J);
    chunk_ok_[c] = ok ? 1 : 0;
  };
  if (pool_) pool_->parallel_for(2, task);
  else for (int c = 0; c < 2; ++c) task(c);
  if (!chunk_ok_[0] || !chunk_ok_[1]) return false;
  if (!want) tex_.keep(x, nf);
  return true;
}

bool Tracker::evaluate_last_normal(const double* x, double* r, double* A, double* g) {
  pose_(x, true);
  const int nf = last_num_parameters();
  // NormalEquations::kBlocks fixed tasks, each into its own partial (A, g): task k the k-th block of
  // F_tex vertices, task 0 also the other terms' rows (into the same moments), so its block is
  // smaller by what they cost. The partials are summed in task order.
  constexpr int kBlocks = NormalEquations::kBlocks;
  static_assert(kBlocks == 2, "the split below is for 2 blocks");
  const int n_tex = tex_.num_vertices();
  const int row = term_first_row(Term::kDepth);
  const int other = int(kOtherRowsVertices * (model::kNumBodyJoints + pof_.num_parts() + face_.num_points() +
                                              body2d_.num_points()));
  const int split = std::max(0, std::min(n_tex, (n_tex - other + 1) / 2));
  auto task = [&](int k) {
    MomentSink S = normal_.block(k, nf, kin_.t_column());
    bool ok = tex_.add_normal(kin_, k == 0 ? 0 : split, k == 0 ? split : n_tex, r, S);
    if (ok && k == 0) ok = other_normal_(r + row, S);
    if (ok) finish(kin_, S);
    chunk_ok_[k] = ok ? 1 : 0;
  };
  if (pool_) pool_->parallel_for(kBlocks, task);
  else for (int k = 0; k < kBlocks; ++k) task(k);
  for (int k = 0; k < kBlocks; ++k)
    if (!chunk_ok_[k]) return false;
  normal_.sum(nf, A, g);
  return true;
}

Status Tracker::init(const model::BodyModel* model, const fit::Layout& layout, const PinholeCamera& cam,
                     int max_width, int max_height, const TrackOptions& opt, ThreadPool* pool) {
  if (!model || model->num_vertices() <= 0) return Status::Error("track: init needs a loaded body model");
  if (cam.width <= 0 || cam.height <= 0 || cam.width > max_width || cam.height > max_height)
    return Status::Errorf("track: camera frame %dx%d outside the planned maximum %dx%d", cam.width, cam.height,
                          max_width, max_height);
  if (opt.vertex_stride < 1 || opt.atlas_size < 8 || opt.rounds < 1)
    return Status::Errorf("track: bad options (vertex_stride %d, atlas_size %d, rounds %d)", opt.vertex_stride,
                          opt.atlas_size, opt.rounds);
  if (layout.num_joints != model::kNumJoints || layout.num_keypoints > fit::kMaxKeypoints ||
      layout.num_parts > fit::kMaxParts)
    return Status::Errorf("track: layout has %d joints / %d keypoints / %d parts; expected %d joints", layout.num_joints,
                          layout.num_keypoints, layout.num_parts, model::kNumJoints);
  m_ = model;
  layout_ = layout;
  cam_ = cam;
  opt_ = opt;
  V_ = model->num_vertices();
  MTC_TRY(ev_.init(model));
  MTC_TRY(ev_tex_.init(model));
  // Both planned for the mesh's viewport (render/raster.h): resident memory follows the person's
  // region, not the frame.
  MTC_TRY(raster_.init(max_width, max_height, V_, /*depth_only=*/false, /*mesh_viewport=*/true));
  MTC_TRY(raster_tex_.init(max_width, max_height, V_, /*depth_only=*/true, /*mesh_viewport=*/true));  // T_i: depth alone
  // The model's UVs have v up (OBJ); render/texture.h wants v down.
  const int nuv = model->num_uvs();
  uv_flipped_.resize(2 * size_t(nuv));
  for (int i = 0; i < nuv; ++i) {
    uv_flipped_[2 * i] = model->uvs()[2 * i];
    uv_flipped_[2 * i + 1] = 1.0f - model->uvs()[2 * i + 1];
  }
  render::UvView uv{uv_flipped_.data(), nuv, model->triangle_uvs()};
  MTC_TRY(mapper_.init(opt.atlas_size, opt.atlas_size, 3, model->num_triangles(), model->triangles(), V_, uv, pool));
  mapper_.make_atlas(&atlas_);
  flow::TargetOptions flow_opt = opt.flow;
  flow_opt.vertex_stride = opt.vertex_stride;  // F_tex reads only these: the flow is evaluated for them alone
  MTC_TRY(targets_.init(max_width, max_height, V_, flow_opt, pool));
  synth_.reserve(max_width, max_height, 3);
  if (opt.work_max_roi_px > 0) {  // the working images: at most half the frame a side
    frame_w_.reserve(max_width / 2, max_height / 2, 3);
    prev_w_.reserve(max_width / 2, max_height / 2, 3);
    for (std::vector<uint32_t>& a : area_sums_) a.assign(3 * size_t(max_width / 2 + 1), 0);
  }
  scale_ = 1;
  cam_w_ = cam;

  MTC_TRY(kin_.init(model, layout));
  MTC_TRY(kp_.init(model, layout));
  const int max_tex = (V_ + opt.vertex_stride - 1) / opt.vertex_stride;
  tex_.init(opt, cam, max_tex);
  depth_.init(opt);
  pull_.init(opt);
  unseen_.init(opt);
  pof_.clear();
  face_.init(FaceTerm::Kind::kFace, opt, cam);
  body2d_.init(FaceTerm::Kind::kBody2d, opt, cam);
  prior_.init(opt);
  point_rows_.init();
  normal_.init();

  verts_.assign(3 * size_t(V_), 0.0);
  verts_tex_.assign(3 * size_t(V_), 0.0);
  need_.assign(size_t(opt.atlas_size) * opt.atlas_size, 0);
  shaped_.assign(3 * size_t(V_), 0.0);
  vpx_.assign(2 * size_t(V_), 0.0);
  dest_.assign(2 * size_t(V_), 0.0);
  vis_.assign(V_, 0);
  ok_.assign(V_, 0);
  chunk_ok_.assign(size_t(NormalEquations::kBlocks + 1), 1);
  pool_ = pool;
  // The most rows each term can have (the LM's planned size), in the term list's order.
  int max_face = 0, max_body = 0;  // keypoints of F^F's and the body anchor's groups
  for (int k = 0; k < layout.num_keypoints; ++k) {
    const fit::Group g = layout.kp_group[k];
    max_face += g == fit::Group::kFace;
    max_body += g == fit::Group::kTorso || g == fit::Group::kLimb || g == fit::Group::kFoot;
  }
  const int max_rows[kNumTerms] = {2 * max_tex,
                                   model::kNumBodyJoints,
                                   opt.w_dz_rel > 0 ? model::kNumBodyJoints - 1 : 0,
                                   opt.w_stage2 > 0 ? 3 * model::kNumBodyJoints : 0,
                                   opt.w_dxy_unseen > 0 ? 3 * (model::kNumBodyJoints - 1) : 0,
                                   3 * layout.num_parts,
                                   opt.w_face > 0 ? 2 * max_face : 0,
                                   opt.w_2d_body > 0 ? 2 * max_body : 0,
                                   opt.w_theta_prior > 0 ? 3 * model::kNumJoints : 0};
  int max_m = 0;
  for (int t = 0; t < kNumTerms; ++t) max_m += max_rows[t];
  lm_.set_pool(pool);  // the envelope Cholesky's long trailing rows (the spine, root, t) partly on the pool
  return lm_.init(max_m, kMaxFree, /*dense_jacobian=*/false);  // Problem gives JᵀJ, Jᵀr (no m x n J: 13 MB)
}

void Tracker::release_frame_buffers() {
  raster_ = render::Rasterizer();
  raster_tex_ = render::Rasterizer();
  targets_ = flow::VertexFlowTargets();
  synth_ = ImageU8();
  frame_w_ = ImageU8();
  prev_w_ = ImageU8();
  m_ = nullptr;  // refine() refuses to run ("refine before init")
}

void Tracker::mesh_view(const double* verts, render::MeshView* mv) const {
  mv->vertices = verts;
  mv->num_vertices = V_;
  mv->triangles = m_->triangles();
  mv->num_triangles = m_->num_triangles();
}

// The working resolution: the smallest power of two s for which the region the flow would cover
// at 1/s (the bounding box of M(Ψ_{i+1})'s in-frame vertices, in working px, grown by the flow's
// roi_margin_px and clipped to the working frame, as flow::VertexFlowTargets forms its ROI from
// the visible ones) is under work_max_roi_px; 1 when that is off or nothing is in the frame.
int Tracker::choose_scale_() const {
  if (opt_.work_max_roi_px <= 0) return 1;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (int n = 0; n < V_; ++n) {
    const double* X = &verts_[3 * size_t(n)];
    if (!(X[2] > opt_.raster.near_z)) continue;
    double uv[2];
    cam_.project(X, uv);
    if (!(uv[0] >= 0 && uv[1] >= 0 && uv[0] < cam_.width && uv[1] < cam_.height)) continue;
    x0 = std::min(x0, uv[0]), y0 = std::min(y0, uv[1]);
    x1 = std::max(x1, uv[0]), y1 = std::max(y1, uv[1]);
  }
  if (!(x1 >= x0)) return 1;
  const int g = opt_.flow.roi_margin_px;
  int s = 1;
  for (; 2 * s <= kMaxWorkScale && cam_.width / (2 * s) >= 16 && cam_.height / (2 * s) >= 16; s *= 2) {
    const int w = cam_.width / s, h = cam_.height / s;
    const int rx0 = std::max(int(std::floor(x0 / s)) - g, 0), ry0 = std::max(int(std::floor(y0 / s)) - g, 0);
    const int rx1 = std::min(int(std::ceil(x1 / s)) + g, w), ry1 = std::min(int(std::ceil(y1 / s)) + g, h);
    if (int64_t(rx1 - rx0) * (ry1 - ry0) < opt_.work_max_roi_px) break;
  }
  return s;
}

// I_i and I_{i+1} at the working resolution (prev_use_, frame_use_), and its camera: the intrinsics
// divided by scale_ (a frame position p is p / scale_ in the working images). PREV is I_i at
// 1/PREV_SCALE (<= scale_). Two fixed tasks.
void Tracker::make_working_images_(const ImageU8& prev, int prev_scale, const ImageU8& frame) {
  cam_w_ = cam_;
  prev_use_ = &prev;
  frame_use_ = &frame;
  if (scale_ == 1) return;
  cam_w_.fx /= scale_, cam_w_.fy /= scale_, cam_w_.cx /= scale_, cam_w_.cy /= scale_;
  cam_w_.width = cam_.width / scale_, cam_w_.height = cam_.height / scale_;
  if (prev_scale < scale_) prev_use_ = &prev_w_;
  frame_use_ = &frame_w_;
  auto task = [&](int k) {
    if (k == 0 && prev_scale < scale_) area_average(prev, scale_ / prev_scale, &prev_w_, area_sums_[0].data());
    if (k == 1) area_average(frame, scale_, &frame_w_, area_sums_[1].data());
  };
  if (pool_) pool_->parallel_for(2, task);
  else for (int k = 0; k < 2; ++k) task(k);
}

// Eq. 3.12: T_i from I_i and M(Ψ_i^+): its z-buffer here (the texels themselves once the synthetic
// image says which it reads, in run_round_); beside it, as a second task, the raster of the first
// round's mesh M(Ψ_{i+1}) and the texels its synthetic image reads (need_), both at the working
// resolution (cam_w_): two fixed tasks, each with its own rasterizer. Then the joints of Ψ_i^+
// (F_Δz's and the unseen joints' previous positions), of stage 2's Ψ_{i+1} (the pull's target) and
// the frame's rest pose.
Status Tracker::start_texture_(const model::Params& prev_psi_plus, TrackReport* rep) {
  const Clock::time_point t0 = Clock::now();
  render::MeshView mv, mv_tex;
  mesh_view(verts_.data(), &mv);
  mesh_view(verts_tex_.data(), &mv_tex);
  std::fill(need_.begin(), need_.end(), uint8_t(0));
  std::fill(atlas_.valid.data(), atlas_.valid.data() + atlas_.valid.size(), uint8_t(0));
  atlas_.num_valid = 0;
  Status st[2];
  auto task = [&](int k) {
    if (k == 0) {
      ev_tex_.vertices(prev_psi_plus, verts_tex_.data(), nullptr, 0, nullptr);
      render::RasterOptions zbuf = opt_.raster;
      zbuf.depth_only = true;  // T_i reads the z-buffer alone
      st[0] = raster_tex_.rasterize(cam_w_, mv_tex, zbuf);
    } else {  // M(Ψ_{i+1}) is in verts_ already (refine(): the working resolution follows from it)
      st[1] = raster_.rasterize(cam_w_, mv, opt_.raster);
      if (st[1].ok()) mapper_.mark_needed(raster_, need_.data());
    }
  };
  if (pool_) pool_->parallel_for(2, task);
  else for (int k = 0; k < 2; ++k) task(k);
  for (const Status& e : st) MTC_TRY(e);
  double joints[model::kNumJoints][3];
  ev_.joints(prev_psi_plus, &joints[0][0], nullptr);
  depth_.set_previous(joints);
  unseen_.set_previous(joints);
  rep->ms_texture = ms_between(t0, Clock::now());
  // Rest joints J(φ) and the shaped rest mesh (φ, σ fixed during the LM): the same blend ev_ made
  // for M(Ψ_{i+1}) in the second task above (same operations on the same φ, σ).
  ev_.joints(base_, &joints[0][0], nullptr);
  pull_.set_target(joints);  // stage 2's joints J_m(Ψ_{i+1}), camera frame
  std::memcpy(shaped_.data(), ev_.blended_rest(), sizeof(double) * 3 * size_t(V_));
  kin_.set_rest(ev_.rest_joints(), shaped_.data());
  return Status::Ok();
}

// The frame's observations: parts of F_POF (weights by group), face points of F^F, the body 2D
// anchor's points; which hands have an observed part.
void Tracker::collect_observations_(const fit::FitFrame* obs, bool hand_seen[2], TrackReport* rep) {
  pof_.clear();
  face_.clear();
  body2d_.clear();
  kp_.begin();
  hand_seen[0] = hand_seen[1] = false;
  if (obs) {
    pof_.collect(layout_, *obs, opt_, &kp_, hand_seen);
    face_.collect(layout_, *obs, &kp_);
    body2d_.collect(layout_, *obs, &kp_);
    kp_.end();
  }
  rep->pof_parts = pof_.num_parts();
  rep->face_points = face_.num_points();
  rep->body_points = body2d_.num_points();
}

void Tracker::choose_free_joints_(const bool hand_seen[2], const model::Params& psi_stage2, TrackReport* rep) {
  kin_.choose_free(hand_seen);
  rep->free_params = last_num_parameters();
  prior_.set_target(psi_stage2.theta, kin_.num_free());  // θ prior rows: every free joint
}

// One round: the synthetic image R(M(Ψ_{i+1}), T_i) at the current estimate base_ and its flow to
// I_{i+1} (Eq. 3.13), the F_tex vertices and unseen joints, then the LM of Eq. 3.16 from base_.
// GO_ON false: stop the rounds (too few F_tex vertices, or the LM could not start).
Status Tracker::run_round_(int round, const ImageU8& prev_w, const ImageU8& frame_w, model::Params* psi_plus,
                           TrackReport* rep, bool* go_on) {
  *go_on = false;
  render::MeshView mv, mv_tex;
  mesh_view(verts_.data(), &mv);
  mesh_view(verts_tex_.data(), &mv_tex);
  Clock::time_point t0 = Clock::now();
  int prev_bounds[4];  // round > 0: synth_ is round - 1's image, != frame only inside its raster's bounds
  raster_.covered_bounds(&prev_bounds[0], &prev_bounds[1], &prev_bounds[2], &prev_bounds[3]);
  if (round > 0) {  // round 0's mesh, raster and needed texels were made beside T_i's
    ev_.vertices(base_, verts_.data(), nullptr, 0, nullptr);
    MTC_TRY(raster_.rasterize(cam_w_, mv, opt_.raster, pool_));
    mapper_.mark_needed(raster_, need_.data(), pool_);
  }
  const Clock::time_point te = Clock::now();
  MTC_TRY(mapper_.extract_needed(prev_w, cam_w_, mv_tex, raster_tex_, need_.data(), &atlas_, opt_.raster));
  const Clock::time_point tr = Clock::now();
  rep->ms_texture += ms_between(te, tr);
  if (round == 0)
    MTC_TRY(mapper_.render(raster_, atlas_, &frame_w, &synth_, nullptr));
  else
    MTC_TRY(mapper_.render_again(raster_, atlas_, frame_w, prev_bounds, &synth_));
  Clock::time_point t1 = Clock::now();
  rep->ms_synth += ms_between(t0, te) + ms_between(tr, t1);
  std::memcpy(vpx_.data(), raster_.vertex_pixels(), sizeof(double) * 2 * size_t(V_));
  std::memcpy(vis_.data(), raster_.vertex_visible(), size_t(V_));
  rep->visible = 0;
  for (int n = 0; n < V_; ++n) rep->visible += vis_[n];
  const double fcpu0 = thread_cpu_ms(), fpcpu0 = process_cpu_ms();
  // Round 1 at half resolution only at the frame's resolution: a working resolution already is
  // (at least) half of it.
  Status st = targets_.compute(synth_, frame_w, vpx_.data(), vis_.data(), V_, dest_.data(), ok_.data(), &rep->flow_kept,
                               round == 0 && opt_.rounds > 1 && opt_.round1_half_resolution && scale_ == 1,
                               double(scale_));
  if (!st.ok()) return st.prepend("track: flow of the synthetic image: ");
  if (scale_ > 1)  // F_tex's destinations v' in the frame's pixels (Eq. 3.14 with cam_)
    for (int k = 0; k < 2 * V_; ++k) dest_[size_t(k)] *= scale_;
  rep->cpu_ms_flow += thread_cpu_ms() - fcpu0;
  rep->cpu_ms_flow_all += process_cpu_ms() - fpcpu0;
  t0 = Clock::now();
  rep->ms_flow += ms_between(t1, t0);
  if (scale_ * targets_.last_downscale() >= 2) ++rep->half_res_flows;

  tex_.select(ok_.data(), dest_.data(), V_, opt_.vertex_stride);
  rep->tex_vertices = tex_.num_vertices();
  tex_.prepare(kin_);  // (also when the round stops here: evaluate_last() follows the selection)
  if (tex_.num_vertices() < opt_.min_tex_vertices) return Status::Ok();
  unseen_.choose(kin_, tex_.vertex_ids(), tex_.num_vertices());
  rep->unseen_joints = unseen_.num_joints();
  // Eq. 3.16, initialised from Ψ_{i+1} (first round) or the previous round.
  double x[kMaxFree];
  pack(base_, x);
  Problem problem(this);
  const double cpu0 = thread_cpu_ms();
  fit::LmOptions lm_opt = opt_.lm;  // round 1's own iteration budget
  if (round == 0 && opt_.round1_max_iterations > 0) lm_opt.max_iterations = opt_.round1_max_iterations;
  MTC_TRY(lm_.solve(problem, lm_opt, x, &rep->lm));
  rep->cpu_ms_lm += thread_cpu_ms() - cpu0;
  rep->lm_residual_evaluations += problem.res_evals;
  rep->lm_iterations += rep->lm.iterations;
  rep->ms_lm_eval += problem.ms_eval;
  rep->lm_evaluations += problem.evals;
  rep->ms_lm += ms_between(t0, Clock::now());
  if (rep->lm.termination == fit::LmTermination::kInvalidStart ||
      rep->lm.termination == fit::LmTermination::kNumericalFailure)
    return Status::Ok();
  const int n = kin_.num_free();
  for (int s = 0; s < n; ++s)
    for (int a = 0; a < 3; ++a) psi_plus->theta[kin_.free_joint(s)][a] = x[3 * s + a];
  for (int a = 0; a < 3; ++a) psi_plus->t[a] = x[3 * n + a];
  rep->refined = true;
  *go_on = true;
  return Status::Ok();
}

Status Tracker::refine(const ImageU8& prev_frame, const model::Params& prev_psi_plus, const ImageU8& frame,
                       const model::Params& psi_stage2, const fit::FitFrame* obs, model::Params* psi_plus_out,
                       TrackReport* report) {
  if (!m_) return Status::Error("track: refine before init");
  if (prev_frame.width() != cam_.width || prev_frame.height() != cam_.height || prev_frame.channels() != 3)
    return Status::Errorf("track: previous frame is %dx%dx%d, expected %dx%dx3 (the tracker's camera)",
                          prev_frame.width(), prev_frame.height(), prev_frame.channels(), cam_.width, cam_.height);
  return refine_(prev_frame, 1, prev_psi_plus, frame, psi_stage2, obs, psi_plus_out, report);
}

Status Tracker::refine(const KeptFrame& prev, const model::Params& prev_psi_plus, const ImageU8& frame,
                       const model::Params& psi_stage2, const fit::FitFrame* obs, model::Params* psi_plus_out,
                       TrackReport* report) {
  if (!m_) return Status::Error("track: refine before init");
  const int s = prev.scale;
  if (s > 1 && opt_.work_max_roi_px <= 0)
    return Status::Errorf("track: kept previous frame at scale %d, but the working resolution is off", s);
  if (s < 1 || s > kMaxWorkScale || (s & (s - 1)) != 0 || prev.image.width() != cam_.width / s ||
      prev.image.height() != cam_.height / s || prev.image.channels() != 3)
    return Status::Errorf("track: kept previous frame is %dx%dx%d at scale %d, expected %dx%dx3",
                          prev.image.width(), prev.image.height(), prev.image.channels(), s,
                          s >= 1 ? cam_.width / s : 0, s >= 1 ? cam_.height / s : 0);
  return refine_(prev.image, s, prev_psi_plus, frame, psi_stage2, obs, psi_plus_out, report);
}

Status Tracker::refine_(const ImageU8& prev, int prev_scale, const model::Params& prev_psi_plus, const ImageU8& frame,
                        const model::Params& psi_stage2, const fit::FitFrame* obs, model::Params* psi_plus_out,
                        TrackReport* report) {
  if (!m_) return Status::Error("track: refine before init");
  if (!psi_plus_out) return Status::Error("track: refine needs an output");
  if (frame.width() != cam_.width || frame.height() != cam_.height || frame.channels() != 3)
    return Status::Errorf("track: current frame is %dx%dx%d, expected %dx%dx3 (the tracker's camera)", frame.width(),
                          frame.height(), frame.channels(), cam_.width, cam_.height);
  TrackReport rep;
  base_ = psi_stage2;
  std::memcpy(base_.phi, prev_psi_plus.phi, sizeof(base_.phi));  // φ_{i+1}^+ = φ_i^+
  ev_.vertices(base_, verts_.data(), nullptr, 0, nullptr);  // M(Ψ_{i+1}): the first round's mesh
  scale_ = std::max(choose_scale_(), prev_scale);  // I_i cannot be made finer than it was kept
  rep.work_scale = scale_;
  make_working_images_(prev, prev_scale, frame);
  MTC_TRY(start_texture_(prev_psi_plus, &rep));
  bool hand_seen[2];
  collect_observations_(obs, hand_seen, &rep);
  choose_free_joints_(hand_seen, psi_stage2, &rep);
  *psi_plus_out = base_;
  for (int round = 0; round < opt_.rounds; ++round) {
    if (round > 0) base_ = *psi_plus_out;
    bool go_on = false;
    MTC_TRY(run_round_(round, *prev_use_, *frame_use_, psi_plus_out, &rep, &go_on));
    if (!go_on) break;
  }
  if (report) *report = rep;
  return Status::Ok();
}

Status Tracker::keep(const ImageU8& frame, const model::Params* psi, KeptFrame* out) {
  if (!m_) return Status::Error("track: keep before init");
  if (frame.width() != cam_.width || frame.height() != cam_.height || frame.channels() != 3)
    return Status::Errorf("track: frame to keep is %dx%dx%d, expected %dx%dx3 (the tracker's camera)", frame.width(),
                          frame.height(), frame.channels(), cam_.width, cam_.height);
  if (psi) ev_.vertices(*psi, verts_.data(), nullptr, 0, nullptr);
  const int s = choose_scale_();
  out->scale = s;
  if (s == 1) {
    out->image.reset(frame.width(), frame.height(), 3);
    std::memcpy(out->image.data(), frame.data(), frame.size());
  } else if (!psi && s == scale_) {  // the last refine()'s working copy of this frame
    out->image.reset(frame_w_.width(), frame_w_.height(), 3);
    std::memcpy(out->image.data(), frame_w_.data(), frame_w_.size());
  } else {
    area_average(frame, s, &out->image, area_sums_[1].data());
  }
  return Status::Ok();
}

}  // namespace track
}  // namespace mtc
