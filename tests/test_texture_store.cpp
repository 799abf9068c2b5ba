// tests/test_texture_store.cpp — capture::TextureBaker's compact store (the several-people
// --texture path, capture/outputs.h TextureSums): a person's extractions kept as fits and frame
// crops and summed at the end give the same sums and texture bytes as running sums, also when the
// store is folded mid-run; a person too large for the store starts with running sums; adding
// and folding allocate nothing.
#include <cstring>
#include <vector>

#include <doctest/doctest.h>

#include "capture/capture.h"
#include "capture/outputs.h"
#include "core/prng.h"
#include "support.h"

using namespace mtc;

namespace {

// A frame of coloured blocks with noise (deterministic in SEED), so that every extraction reads
// distinct colours.
ImageU8 pattern_frame(int w, int h, uint64_t seed) {
  ImageU8 img(w, h, 3);
  Prng rng(seed);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        img.row(y)[3 * x + c] = uint8_t((((x / 7) * 37 + (y / 5) * 53 + c * 91 + int(seed) * 17) & 255) ^ int(rng.below(32)));
  return img;
}

// The rest body turned by YAW about the vertical, its pelvis at (X, 0.1, Z) in the camera frame.
capture::FrameResult posed_at(double yaw, double x, double z) {
  capture::FrameResult r;
  r.person = true;
  r.theta[0][1] = yaw;
  r.t[0] = x, r.t[1] = 0.1, r.t[2] = z;
  return r;
}

bool same_sums(const capture::TextureSums& a, const capture::TextureSums& b) {
  return a.sum.size() == b.sum.size() && a.n.size() == b.n.size() && a.extractions == b.extractions &&
         std::memcmp(a.sum.data(), b.sum.data(), a.sum.size() * sizeof(float)) == 0 &&
         std::memcmp(a.n.data(), b.n.data(), a.n.size()) == 0;
}

}  // namespace

TEST_SUITE("texture") {

TEST_CASE("TextureBaker compact store: the sums and JPEG of running sums, folded at the end or mid-run; a large person starts with running sums; no allocation") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const int W = 320, H = 240;
  capture::CaptureOptions co;
  co.models_dir = model.substr(0, model.rfind('/'));
  co.body_net = "lite";
  co.hands = co.face = false;
  co.track = false;
  capture::Capture cap;
  REQUIRE(cap.init(co, W, H, nullptr).ok());
  REQUIRE(cap.has_body_model());
  capture::ExportMesh em;
  REQUIRE(em.init(cap).ok());
  io::SkeletonDesc skel;
  io::SkinnedMeshDesc mesh;
  REQUIRE(em.export_rest(nullptr, &skel, &mesh).ok());
  const PinholeCamera& cam = cap.camera();
  capture::TextureBaker baker;
  REQUIRE(baker.init(mesh, cam, true).ok());
  std::vector<double> posed(size_t(em.vertex_count()) * 3);
  using TB = capture::TextureBaker;

  // 40 frames (8 extractions): the person walks from the left edge (partly outside the frame) to
  // the right while turning, at 4 m (about 130 px tall)
  std::vector<ImageU8> frames;
  std::vector<capture::FrameResult> fits;
  for (int f = 0; f < 40; ++f) {
    frames.push_back(pattern_frame(W, H, uint64_t(f)));
    fits.push_back(posed_at(0.15 * f, -1.9 + 0.09 * f, 4.0));
  }
  capture::TextureSums running, compact, small;
  REQUIRE(TB::start(&running).ok());
  REQUIRE(TB::start(&compact, true).ok());
  REQUIRE(TB::start(&small, true).ok());
  REQUIRE(small.crops.allocate(150000));  // room for a few crops: folded mid-run
  uint64_t allocs = 0;
  bool small_folded_mid_run = false;
  for (int f = 0; f < 40; ++f) {
    REQUIRE(baker.add(&em, cam, fits[size_t(f)], frames[size_t(f)], posed.data(), &running).ok());
    mtc_test::AllocCounter count;
    const Status a = baker.add(&em, cam, fits[size_t(f)], frames[size_t(f)], posed.data(), &compact);
    const Status b = baker.add(&em, cam, fits[size_t(f)], frames[size_t(f)], posed.data(), &small);
    allocs += count.count();
    REQUIRE(a.ok());
    REQUIRE(b.ok());
    small_folded_mid_run = small_folded_mid_run || !small.compact;
  }
  CHECK(running.extractions == 8);
  CHECK(compact.compact);
  CHECK(compact.stored == 8);
  CHECK(compact.crop_bytes < size_t(8) * W * H * 3 / 4);  // each crop under a quarter of the frame
  CHECK(compact.store[0].rect[0] == 0);                    // the first one clipped at the left edge
  size_t seen = 0;
  for (size_t i = 0; i < running.n.size(); ++i) seen += running.n[i] != 0;
  MESSAGE("texels seen " << seen << ", crops " << compact.crop_bytes << " B for 8 extractions");
  CHECK(seen > 50000);
  CHECK(small_folded_mid_run);
  CHECK_FALSE(same_sums(running, compact));  // not yet summed
  {
    mtc_test::AllocCounter count;
    REQUIRE(baker.fold(&em, cam, posed.data(), &compact).ok());
    REQUIRE(baker.fold(&em, cam, posed.data(), &small).ok());
    allocs += count.count();
  }
  CHECK(allocs == 0);
  CHECK_FALSE(compact.compact);
  CHECK(compact.crops.empty());
  CHECK(same_sums(running, compact));
  CHECK(same_sums(running, small));
  std::vector<uint8_t> j1, j2;
  TB::bake(running, &j1);
  TB::bake(compact, &j2);
  REQUIRE(!j1.empty());
  CHECK(j1 == j2);

  // at 0.9 m the body fills the frame: 40 crops would outgrow the store, so the first extraction
  // goes into running sums and the store is unmapped
  capture::TextureSums near_running, near_compact;
  REQUIRE(TB::start(&near_running).ok());
  REQUIRE(TB::start(&near_compact, true).ok());
  for (int f = 0; f < 10; ++f) {
    const capture::FrameResult r = posed_at(0.1 * f, 0.0, 0.9);
    REQUIRE(baker.add(&em, cam, r, frames[size_t(f)], posed.data(), &near_running).ok());
    REQUIRE(baker.add(&em, cam, r, frames[size_t(f)], posed.data(), &near_compact).ok());
    if (f == 0) {
      CHECK_FALSE(near_compact.compact);
      CHECK(near_compact.crops.empty());
    }
  }
  CHECK(same_sums(near_running, near_compact));
}

}  // TEST_SUITE
