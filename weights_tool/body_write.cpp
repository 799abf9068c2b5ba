// weights_tool/body_write.cpp — build-body step 8: the .mtcmodel container, tensor by tensor in
// the order of the table in src/model/body_model.h.
#include <cstdint>

#include "body_builder.h"
#include "core/container.h"

namespace wt {
namespace body {

Status BodyBuilder::write(const std::string& out, const std::string& provenance) {
  mtc::ContainerWriter w("BODY");
  std::vector<float> rest(3 * V);
  for (int i = 0; i < V; ++i)
    for (int a = 0; a < 3; ++a) rest[3 * i + a] = float(m.v[i][a]);
  const int T = int(m.tri.size());
  std::vector<int32_t> tris(3 * T), tuv(3 * T);
  for (int t = 0; t < T; ++t)
    for (int a = 0; a < 3; ++a) { tris[3 * t + a] = m.tri[t][a]; tuv[3 * t + a] = m.tri_uv[t][a]; }
  std::vector<int32_t> sj(4 * V);
  std::vector<float> sw(4 * V);
  for (int i = 0; i < V; ++i)
    for (int k = 0; k < 4; ++k) { sj[4 * i + k] = skin_j[i][k]; sw[4 * i + k] = float(skin_w[i][k]); }
  // Renormalise in float so the stored weights sum to 1 within float rounding.
  for (int i = 0; i < V; ++i) {
    float s = sw[4 * i] + sw[4 * i + 1] + sw[4 * i + 2] + sw[4 * i + 3];
    for (int k = 0; k < 4; ++k) sw[4 * i + k] /= s;
  }
  const int S = int(shape.size()), E = int(expr.size()), F = int(expr_verts.size());
  std::vector<float> sb(size_t(S) * 3 * V), eb(size_t(E) * 3 * F);
  for (int k = 0; k < S; ++k)
    for (int i = 0; i < 3 * V; ++i) sb[size_t(k) * 3 * V + i] = float(shape[k][i]);
  for (int k = 0; k < E; ++k)
    for (int i = 0; i < 3 * F; ++i) eb[size_t(k) * 3 * F + i] = float(expr[k][i]);
  std::vector<int32_t> jptr{0}, jidx;
  std::vector<float> jw;
  for (int j = 0; j < M::kNumJoints; ++j) {
    for (auto& e : jset[j].w) { jidx.push_back(e.first); jw.push_back(float(e.second)); }
    jptr.push_back(int32_t(jidx.size()));
  }
  std::vector<int32_t> kjp{0}, kji, kvp{0}, kvi;
  std::vector<float> kjw, kvw;
  for (const KP& k : kps) {
    for (auto& e : k.joints) { kji.push_back(e.first); kjw.push_back(float(e.second)); }
    for (auto& e : k.verts) { kvi.push_back(e.first); kvw.push_back(float(e.second)); }
    kjp.push_back(int32_t(kji.size()));
    kvp.push_back(int32_t(kvi.size()));
  }
  std::vector<int32_t> parents(M::kJointParents, M::kJointParents + M::kNumJoints);
  // POF parts (Eq. 3.1): body over BlazePose keypoints, hand over hand keypoints.
  const int bp[][2] = {{M::kLeftShoulder, M::kLeftElbow}, {M::kLeftElbow, M::kLeftWrist},
                       {M::kRightShoulder, M::kRightElbow}, {M::kRightElbow, M::kRightWrist},
                       {M::kLeftHip, M::kLeftKnee}, {M::kLeftKnee, M::kLeftAnkle},
                       {M::kRightHip, M::kRightKnee}, {M::kRightKnee, M::kRightAnkle},
                       {M::kLeftAnkle, M::kLeftFootIndex}, {M::kRightAnkle, M::kRightFootIndex},
                       {M::kLeftHeel, M::kLeftFootIndex}, {M::kRightHeel, M::kRightFootIndex},
                       {M::kRightShoulder, M::kLeftShoulder}, {M::kRightHip, M::kLeftHip},
                       {M::kLeftHip, M::kLeftShoulder}, {M::kRightHip, M::kRightShoulder},
                       {M::kRightEar, M::kLeftEar}, {M::kLeftWrist, M::kLeftIndex},
                       {M::kRightWrist, M::kRightIndex}};
  std::vector<int32_t> bparts;
  for (auto& p : bp) { bparts.push_back(p[0]); bparts.push_back(p[1]); }
  std::vector<int32_t> hparts;  // in hand-local numbering 0..20
  for (int f = 0; f < 5; ++f)
    for (int k = 0; k < 4; ++k) { hparts.push_back(k == 0 ? 0 : 1 + 4 * f + k - 1); hparts.push_back(1 + 4 * f + k); }
  std::vector<float> lim(2 * M::kNumDof);
  for (int i = 0; i < M::kNumDof; ++i) { lim[2 * i] = float(lim_lo[i]); lim[2 * i + 1] = float(lim_hi[i]); }
  auto f32 = [](const std::vector<double>& v) { return std::vector<float>(v.begin(), v.end()); };
  const std::vector<float> bmu = f32(body_mu), bA = f32(body_A);
  std::vector<float> hmu, hA;
  for (int s = 0; s < 2; ++s) {
    for (double x : hand_mu[s]) hmu.push_back(float(x));
    for (double x : hand_A[s]) hA.push_back(float(x));
  }
  using mtc::DType;
  auto I = [](const std::vector<int32_t>& v) { return v.size() * 4; };
  auto Fz = [](const std::vector<float>& v) { return v.size() * 4; };
  MTC_TRY(w.add("rest_vertices", DType::F32, {V, 3}, rest.data(), Fz(rest)));
  MTC_TRY(w.add("triangles", DType::I32, {T, 3}, tris.data(), I(tris)));
  MTC_TRY(w.add("uvs", DType::F32, {int64_t(m.uv.size() / 2), 2}, m.uv.data(), Fz(m.uv)));
  MTC_TRY(w.add("triangle_uvs", DType::I32, {T, 3}, tuv.data(), I(tuv)));
  MTC_TRY(w.add("joint_parents", DType::I32, {M::kNumJoints}, parents.data(), I(parents)));
  MTC_TRY(w.add("skin_joints", DType::I32, {V, 4}, sj.data(), I(sj)));
  MTC_TRY(w.add("skin_weights", DType::F32, {V, 4}, sw.data(), Fz(sw)));
  MTC_TRY(w.add("joint_regressor_ptr", DType::I32, {M::kNumJoints + 1}, jptr.data(), I(jptr)));
  MTC_TRY(w.add("joint_regressor_vertex", DType::I32, {int64_t(jidx.size())}, jidx.data(), I(jidx)));
  MTC_TRY(w.add("joint_regressor_weight", DType::F32, {int64_t(jw.size())}, jw.data(), Fz(jw)));
  MTC_TRY(w.add("shape_basis", DType::F32, {S, V, 3}, sb.data(), Fz(sb)));
  MTC_TRY(w.add("expr_vertices", DType::I32, {F}, expr_verts.data(), size_t(F) * 4));
  MTC_TRY(w.add("expr_basis", DType::F32, {E, F, 3}, eb.data(), Fz(eb)));
  MTC_TRY(w.add("keypoint_joint_ptr", DType::I32, {M::kNumKeypoints + 1}, kjp.data(), I(kjp)));
  MTC_TRY(w.add("keypoint_joint_index", DType::I32, {int64_t(kji.size())}, kji.data(), I(kji)));
  MTC_TRY(w.add("keypoint_joint_weight", DType::F32, {int64_t(kjw.size())}, kjw.data(), Fz(kjw)));
  MTC_TRY(w.add("keypoint_vertex_ptr", DType::I32, {M::kNumKeypoints + 1}, kvp.data(), I(kvp)));
  MTC_TRY(w.add("keypoint_vertex_index", DType::I32, {int64_t(kvi.size())}, kvi.data(), I(kvi)));
  MTC_TRY(w.add("keypoint_vertex_weight", DType::F32, {int64_t(kvw.size())}, kvw.data(), Fz(kvw)));
  MTC_TRY(w.add("body_parts", DType::I32, {int64_t(bparts.size() / 2), 2}, bparts.data(), I(bparts)));
  MTC_TRY(w.add("hand_parts", DType::I32, {20, 2}, hparts.data(), I(hparts)));
  MTC_TRY(w.add("body_prior_mean", DType::F32, {63}, bmu.data(), Fz(bmu)));
  MTC_TRY(w.add("body_prior_A", DType::F32, {63, 63}, bA.data(), Fz(bA)));
  MTC_TRY(w.add("hand_prior_mean", DType::F32, {2, 60}, hmu.data(), Fz(hmu)));
  MTC_TRY(w.add("hand_prior_A", DType::F32, {2, 60, 60}, hA.data(), Fz(hA)));
  MTC_TRY(w.add("joint_limits", DType::F32, {M::kNumJoints, 3, 2}, lim.data(), Fz(lim)));
  MTC_TRY(w.add("cmu_holdout_theta", DType::F32, {n_holdout, 63}, holdout.data(), Fz(holdout)));
  std::string meta = "format=mtc-body\nmodel_version=" + std::to_string(M::kModelVersion) + "\n" + provenance;
  meta += "shape_names=";
  for (int k = 0; k < S; ++k) meta += (k ? "," : "") + shape_names[k];
  meta += "\nexpr_names=";
  for (int k = 0; k < E; ++k) meta += (k ? "," : "") + expr_names[k];
  meta += "\n";
  w.set_metadata(meta);
  return w.write_file(out);
}

}  // namespace body
}  // namespace wt
