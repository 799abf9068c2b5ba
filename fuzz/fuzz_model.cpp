// fuzz/fuzz_model.cpp — libFuzzer target: the .mtcmodel loader model::BodyModel::load_memory
// (kind, model_version, every tensor's name/dtype/shape, index ranges of triangles, skinning,
// regressors and keypoint tables), then Evaluator::init and one joints + keypoints + vertices
// evaluation at a fixed pose, so an index the loader let through is caught by ASan. Seeds in
// fuzz/corpus/model/ (a reduced copy of models/body.mtcmodel, fuzz/make_corpus.sh).
// The container checksum is recomputed over the mutated bytes (fuzz_support.h).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "fuzz_support.h"
#include "model/body_model.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mtc_fuzz::AlignedInput in(data, size);
  if (!in.ok()) return 0;
  in.fix_container_crc();
  uint8_t* buf = in.data();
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
  return 0;
}
