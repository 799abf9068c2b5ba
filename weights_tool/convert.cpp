// weights_tool convert MODEL.json -o OUT.mtcnet [--dtype f16|f32] [--outputs T1,T2,..]
// TFJS graph model -> .mtcnet; the conversion itself (folding, fusion, what is refused) is
// nn/tfjs_import.h, so the tests can run it too.
#include <cstdio>
#include <string>

#include "nn/tfjs_import.h"
#include "tool.h"

namespace {

int run_convert(int argc, char** argv) {
  std::string in, out, outputs;
  bool f16 = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-o" && i + 1 < argc) {
      out = argv[++i];
    } else if (a == "--outputs" && i + 1 < argc) {
      outputs = argv[++i];
    } else if (a == "--dtype" && i + 1 < argc) {
      const std::string d = argv[++i];
      if (d != "f16" && d != "f32") {
        std::fprintf(stderr, "weights_tool convert: --dtype must be f16 or f32, got '%s'\n", d.c_str());
        return 2;
      }
      f16 = d == "f16";
    } else if (in.empty() && a[0] != '-') {
      in = a;
    } else {
      std::fprintf(stderr, "weights_tool convert: unexpected argument '%s'\n", a.c_str());
      return 2;
    }
  }
  if (in.empty() || out.empty()) {
    std::fprintf(stderr, "usage: weights_tool convert MODEL.json -o OUT.mtcnet [--dtype f16|f32] [--outputs T1,T2,..]\n");
    return 2;
  }
  std::string summary;
  mtc::Status s = mtc::nn::convert_tfjs(in, f16, out, &summary, outputs);
  if (!s.ok()) {
    std::fprintf(stderr, "weights_tool convert: %s\n", s.message().c_str());
    return 1;
  }
  std::printf("%s -> %s: %s\n", in.c_str(), out.c_str(), summary.c_str());
  return 0;
}

wt::Registrar reg{"convert", "TFJS graph model (model.json + .bin) -> .mtcnet [--dtype f16|f32]", &run_convert};

}  // namespace
