// weights_tool build-body — builds models/body.mtcmodel, mtc's open total-body model, from:
//   --mesh human.zae        MakeHuman base mesh (Collada in a ZIP; 13,380 vertices, metres, Y up)
//   --face FILE.data --face-js LOADER.js   MediaPipe canonical face model (468 landmarks)
//   --bvh 01_01.bvh [--bvh ...]           CMU mocap for the body pose prior (the last clip's final
//                                          30% held out)
//   --score-bvh FILE                       mocap only scored by the prior (-v), e.g. a benchmark's
//                                          held-out motion
//   --no-mirror                            train the prior without the mirrored frames
//   --rest-chest SHARE                     share of the source's chest field taken off the rest mesh
//                                          (0.5 sex-neutral, the default; 1 male)
//   -o OUT.mtcmodel
// Everything is deterministic (no randomness, fixed iteration orders): the same inputs give the
// same bytes. The file's tensor table is specified in src/model/body_model.h.
//
// Method (model frame: metres, Y up, facing +Z, the person's left = +X)
//  1. Mesh: quads split into triangles (a,b,c)+(a,c,d); per-corner UVs kept.
//  2. Joints (62, Adam layout) from the geometry of the A-pose mesh. No skeleton ships with the
//     mesh, so each joint is the centroid of a vertex set located geometrically:
//       torso/neck/head: horizontal slabs of the torso at heights set from the crotch height and the
//         stature H (anatomical proportions), centroid pulled half-way toward the back half
//         (the spine is dorsal); hips/collars: half-slabs of one side;
//       limbs: rings of vertices perpendicular to the limb axis (arm axis = principal axis of the
//         arm's vertices; leg axis hip->ankle) at proportional positions, re-centred twice;
//       fingers: geodesic distance (Dijkstra over mesh edges) from the wrist ring; fingertips are
//         the maxima of separate finger components, a finger's web is the geodesic level where
//         its component merges with a neighbour's; joints are centroids of iso-distance bands at
//         phalanx proportions (proximal:middle:distal = 0.45:0.30:0.25 of MCP->tip).
//     The same vertex sets form the joint regressor R_J (uniform weights), so J(φ) = R_J x(φ).
//  3. Skinning: bone heat (weights_tool/skin_heat.h): per bone a heat field diffused over the
//     surface from the vertices whose nearest *visible* bone it is, so weights are smooth across
//     every joint and an arm never pulls the waist it hangs beside; restricted by region (each
//     finger to its own bones, the face faded onto the head above the chin); arm-chain weights that leaked onto the
//     torso flank fade out by the surface/space distance ratio from the wrist; top 4 kept,
//     normalised.
//  4. Shape: the source's breasts measured as a field (the chest ahead of a flat chest wall) and
//     half of it taken off the rest mesh (sex-neutral). Then 12 hand-designed displacement
//     fields, each one standard deviation of adult variation, in priority order: stature
//     (vertical stretch about the floor), leg / arm / torso length, shoulder / hip width, torso /
//     limb girth, head / hand / foot size, neck length. Gram–Schmidt in that order under the
//     mesh-edge (Dirichlet) inner product Σ_edges (d1_a − d1_b)·(d2_a − d2_b), so the first ones
//     keep their meaning; each orthogonal field is rescaled so one unit still changes its named
//     measurement (measure_shape) by the raw 1-SD amount, hence φ ~ N(0, I) spans plausible
//     adults (tests/test_model.cpp checks). Last, the sex axis (−1 male, +1 female): half the
//     chest field, shoulders narrower and hips wider per unit, not orthogonalised.
//  5. Face: the canonical face model is registered onto the head (similarity ICP, closest
//     vertices), each landmark snapped to its closest head triangle (barycentric point).
//     Expressions: 18 displacement fields placed from the registered landmarks.
//  6. Keypoints: BlazePose 33 from joints, face landmarks and foot vertices; hands from joints.
//  7. Priors: CMU BVH retargeted (global bone rotations mapped through rest-pose alignment
//     rotations), each frame also mirrored (left/right swapped, reflected through x = 0),
//     μ and A = Σ^(-1/2) of joints 1..21; the hand prior from anatomical finger
//     frames (flexion axis ⟂ bone and palm normal); joint limits.
//
// Steps, one file each (state: weights_tool/body_builder.h): the mesh (body_mesh.cpp), the
// skeleton (body_skeleton.cpp), the face registration (body_face.cpp; skinning fades the face onto
// the head at its chin landmark, so it runs first), the skinning (body_skinning.cpp), the shape
// (body_shape.cpp), the expressions (body_face.cpp), the keypoints (body_keypoints.cpp), the priors
// (body_priors.cpp) and the file (body_write.cpp).
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <string>
#include <vector>

#include "body_builder.h"
#include "tool.h"

namespace {

using mtc::Status;
using wt::body::BodyBuilder;
namespace M = mtc::model;

int run(int argc, char** argv) {
  std::string mesh, face, face_js, out;
  std::vector<std::string> bvhs, score_bvhs;
  bool mirror = true;
  double rest_chest = 0.5;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    const char* v = nullptr;
    if (a == "-v" || a == "--verbose") { wt::body::g_verbose = true; continue; }
    if (a == "--no-mirror") { mirror = false; continue; }
    if (a == "--mesh" || a == "--face" || a == "--face-js" || a == "--bvh" || a == "--score-bvh" || a == "--rest-chest" || a == "-o") {
      v = next();
      if (!v) { std::fprintf(stderr, "build-body: %s needs a value\n", a.c_str()); return 2; }
    }
    if (a == "--mesh") mesh = v;
    else if (a == "--face") face = v;
    else if (a == "--face-js") face_js = v;
    else if (a == "--bvh") bvhs.push_back(v);
    else if (a == "--score-bvh") score_bvhs.push_back(v);
    else if (a == "--rest-chest") {
      char* end = nullptr;
      rest_chest = std::strtod(v, &end);
      if (end == v || *end || !(rest_chest >= 0 && rest_chest <= 1)) {
        std::fprintf(stderr, "build-body: --rest-chest '%s': expected a share in [0, 1]\n", v);
        return 2;
      }
    }
    else if (a == "-o") out = v;
    else { std::fprintf(stderr, "build-body: unknown option '%s'\n", a.c_str()); return 2; }
  }
  if (mesh.empty() || face.empty() || face_js.empty() || bvhs.empty() || out.empty()) {
    std::fprintf(stderr, "usage: weights_tool build-body --mesh human.zae --face face_mesh_solution_packed_assets.data "
                         "--face-js face_mesh_solution_packed_assets_loader.js --bvh 01_01.bvh [--bvh ...] [--score-bvh 01_03.bvh] [--no-mirror] [--rest-chest 0.5] -o OUT.mtcmodel [-v]\n");
    return 2;
  }
  BodyBuilder b;
  b.rest_chest_share = rest_chest;
  auto fail = [](const Status& s) { std::fprintf(stderr, "build-body: %s\n", s.message().c_str()); return 1; };
  Status st = b.load_mesh(mesh);
  if (!st.ok()) return fail(st);
  if (!(st = b.place_joints()).ok()) return fail(st);
  std::vector<uint8_t> js, data;
  if (!(st = wt::read_file_bytes(face_js, &js)).ok()) return fail(st);
  uint64_t s0 = 0, s1 = 0;
  if (!(st = wt::loader_js_offsets(std::string(js.begin(), js.end()), "geometry_pipeline_metadata_landmarks.binarypb", &s0, &s1)).ok())
    return fail(st);
  if (!(st = wt::read_file_bytes(face, &data)).ok()) return fail(st);
  if (s1 > data.size()) return fail(Status::Error(face + ": shorter than the loader's offsets"));
  wt::FaceModel fm;
  if (!(st = wt::face_model_read(data.data() + s0, size_t(s1 - s0), face + ":geometry_pipeline_metadata_landmarks.binarypb", &fm)).ok())
    return fail(st);
  if (!(st = b.register_face(fm)).ok()) return fail(st);
  if (!(st = b.skin()).ok()) return fail(st);
  b.build_shape();
  b.build_expr();
  b.build_keypoints();
  std::vector<wt::Bvh> clips, score_clips;
  for (int pass = 0; pass < 2; ++pass)
    for (const std::string& p : pass ? score_bvhs : bvhs) {
      std::vector<uint8_t> t;
      if (!(st = wt::read_file_bytes(p, &t)).ok()) return fail(st);
      std::vector<wt::Bvh>& to = pass ? score_clips : clips;
      to.emplace_back();
      if (!(st = wt::bvh_read(std::string(t.begin(), t.end()), p, &to.back())).ok()) return fail(st);
    }
  b.mirror_prior = mirror;
  if (!(st = b.build_body_prior(clips, bvhs, score_clips)).ok()) return fail(st);
  b.build_hand_prior_and_limits();
  auto base = [](const std::string& p) { const size_t k = p.rfind('/'); return k == std::string::npos ? p : p.substr(k + 1); };
  std::string prov = "source_mesh=" + base(mesh) + ":human.dae (MakeHuman base mesh, assimp-testmodels 5.2.5~ds0-1)\n" +
                     "source_face=" + base(face) + ":geometry_pipeline_metadata_landmarks.binarypb (@mediapipe/face_mesh 0.4.1657299874)\n";
  for (auto& p : bvhs) prov += "source_mocap=" + base(p) + " (CMU Graphics Lab, cgspeed BVH)\n";
  if (!(st = b.write(out, prov)).ok()) return fail(st);
  std::printf("build-body: wrote %s (%d vertices, %zu triangles, %d joints, %zu shape, %zu expression bases)\n", out.c_str(),
              b.V, b.m.tri.size(), M::kNumJoints, b.shape.size(), b.expr.size());
  return 0;
}

wt::Registrar reg("build-body", "open assets -> models/body.mtcmodel (the open total-body model)", &run);

}  // namespace
