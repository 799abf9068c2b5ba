// fuzz/fuzz_model.cpp — libFuzzer target: the .mtcmodel loader model::BodyModel::load_memory
// (kind, model_version, every tensor's name/dtype/shape, index ranges of triangles, skinning,
// regressors and keypoint tables), then Evaluator::init and one joints + keypoints + vertices
// evaluation at a fixed pose, so an index the loader let through is caught by ASan. Seeds in
// fuzz/corpus/model/ (a reduced copy of models/body.mtcmodel, fuzz/make_corpus.sh).
// The container checksum is recomputed over the mutated bytes (as in fuzz_net.cpp).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "core/crc32.h"
#include "model/body_model.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const size_t cap = (size + 63) / 64 * 64;
  uint8_t* buf = static_cast<uint8_t*>(std::aligned_alloc(64, cap ? cap : 64));
  if (!buf) return 0;
  if (size) std::memcpy(buf, data, size);
  if (size >= 64) {
    const uint32_t crc = mtc::crc32(buf + 64, size - 64);
    std::memcpy(buf + 56, &crc, 4);
  }
  {
    mtc::model::BodyModel m;
    if (mtc::model::BodyModel::load_memory(buf, size, "fuzz.mtcmodel", &m).ok()) {
      mtc::model::Evaluator ev;
      if (ev.init(&m).ok()) {
        mtc::model::Params p;
        for (int j = 0; j < mtc::model::kNumJoints; ++j) p.theta[j][j % 3] = 0.1 * (j % 5);
        p.t[2] = 3;
        std::vector<double> out(3 * size_t(m.num_vertices() > mtc::model::kNumKeypoints ? m.num_vertices()
                                                                                         : mtc::model::kNumKeypoints));
        ev.joints(p, out.data(), nullptr);
        std::vector<int> ids(mtc::model::kNumKeypoints);
        for (int k = 0; k < mtc::model::kNumKeypoints; ++k) ids[k] = k;
        ev.keypoints(p, ids.data(), mtc::model::kNumKeypoints, out.data(), nullptr);
        ev.vertices(p, out.data(), nullptr, 0, nullptr);
      }
    }
  }
  std::free(buf);
  return 0;
}
