// mtc nn-run NET IMAGE [--threads N] [--models DIR] [--dump-input FILE] [--repeat K]
//
// Loads NET (models/NET.mtcnet — or $MTC_MODELS/NET.mtcnet, or DIR with --models; a path ending
// in .mtcnet is used as is; in an EMBED=1 build the linked-in net of that name when no file is
// found), preprocesses IMAGE by the rule of nn/preprocess.h, runs the net and prints every
// output: shape, first values, statistics, flags, and the landmark list of landmark outputs.
// --profile prints time per op type. --dump-input writes the input tensor as raw little-endian float32 (for tools/reference/).
// Units: landmark coordinates are in pixels of the N x N network input (crop frame: x right,
// y down, origin at the crop's top-left corner), as the nets output them.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <map>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "app/commands.h"
#include "core/image.h"
#include "core/thread_pool.h"
#include "core/timing.h"
#include "nn/embedded.h"
#include "nn/net.h"
#include "nn/preprocess.h"

namespace {

using namespace mtc;

bool file_exists(const std::string& p) {
  FILE* f = std::fopen(p.c_str(), "rb");
  if (!f) return false;
  std::fclose(f);
  return true;
}

std::string stem(const std::string& path) {
  std::string s = path;
  const size_t slash = s.rfind('/');
  if (slash != std::string::npos) s = s.substr(slash + 1);
  const size_t dot = s.rfind('.');
  if (dot != std::string::npos) s = s.substr(0, dot);
  return s;
}

// Landmark outputs: (output name, values per landmark) of the nets mtc uses.
int landmark_stride(const std::string& net, const std::string& out) {
  if (net.rfind("blazepose-", 0) == 0 && out == "ld_3d") return 5;        // x, y, z, visibility, presence
  if (net.rfind("blazepose-", 0) == 0 && out == "world_3d") return 3;     // metres, hip-centred
  if (net.rfind("handlandmark", 0) == 0 && (out == "Identity" || out == "Identity_3")) return 3;
  if (net.rfind("facemesh", 0) == 0 && out == "output_mesh") return 3;
  return 0;
}

int usage() {
  std::fprintf(stderr,
               "usage: mtc nn-run NET IMAGE [--threads N] [--models DIR] [--dump-input FILE] [--repeat K] [--profile]\n"
               "  NET: a model name (models/NET.mtcnet or an embedded net) or a path to a .mtcnet file\n");
  return 2;
}

int run(int argc, char** argv) {
  std::string net_arg, image, models_dir, dump;
  int threads = 1, repeat = 1;
  bool profile = false;
  if (const char* m = std::getenv("MTC_MODELS")) models_dir = m;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--threads" && i + 1 < argc) {
      threads = std::atoi(argv[++i]);
      if (threads < 1 || threads > 64) {
        std::fprintf(stderr, "mtc nn-run: --threads must be in 1..64, got '%s'\n", argv[i]);
        return 2;
      }
    } else if (a == "--models" && i + 1 < argc) {
      models_dir = argv[++i];
    } else if (a == "--dump-input" && i + 1 < argc) {
      dump = argv[++i];
    } else if (a == "--profile") {
      profile = true;
    } else if (a == "--repeat" && i + 1 < argc) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else if (a[0] == '-') {
      std::fprintf(stderr, "mtc nn-run: unknown option '%s'\n", a.c_str());
      return usage();
    } else if (net_arg.empty()) {
      net_arg = a;
    } else if (image.empty()) {
      image = a;
    } else {
      return usage();
    }
  }
  if (net_arg.empty() || image.empty()) return usage();
  if (models_dir.empty()) models_dir = "models";

  ThreadPool pool(threads);
  nn::Net net;
  Status s;
  const std::string name = stem(net_arg);
  const bool is_path = net_arg.find('/') != std::string::npos ||
                       (net_arg.size() > 7 && net_arg.compare(net_arg.size() - 7, 7, ".mtcnet") == 0);
  const std::string file = is_path ? net_arg : models_dir + "/" + net_arg + ".mtcnet";
  std::string source;
  if (is_path || file_exists(file)) {
    s = nn::Net::load_file(file, &pool, &net);
    source = file;
  } else if (const mtc_embedded_net* e = nn::find_embedded_net(net_arg)) {
    source = "embedded:" + net_arg;
    s = nn::Net::load_memory(e->data, size_t(*e->size), source, &pool, &net);
  } else {
    std::string have;
    for (int i = 0; i < nn::embedded_net_count(); ++i) have += std::string(i ? ", " : "") + nn::embedded_net(i)->name;
    std::fprintf(stderr, "mtc nn-run: no net '%s': %s does not exist and no embedded net has that name%s%s\n",
                 net_arg.c_str(), file.c_str(), have.empty() ? " (this build embeds none)" : " (embedded: ",
                 have.empty() ? "" : (have + ")").c_str());
    return 1;
  }
  if (!s.ok()) {
    std::fprintf(stderr, "mtc nn-run: %s\n", s.message().c_str());
    return 1;
  }
  if (net.input_count() != 1) {
    std::fprintf(stderr, "mtc nn-run: %s has %d inputs, expected 1\n", source.c_str(), net.input_count());
    return 1;
  }
  const std::vector<int>& is = net.input_shape(0);
  if (is.size() != 4 || is[1] != is[2] || is[3] != 3) {
    std::fprintf(stderr, "mtc nn-run: %s: input shape %s is not [1,N,N,3]\n", source.c_str(),
                 nn::dims_to_string(is).c_str());
    return 1;
  }
  ImageU8 img;
  s = nn::load_image_rgb(image, &img);
  if (!s.ok()) {
    std::fprintf(stderr, "mtc nn-run: %s\n", s.message().c_str());
    return 1;
  }
  const nn::InputRange range = nn::input_range_for(name);
  nn::preprocess_square(img, is[1], range, net.input_data(0));
  if (!dump.empty()) {
    FILE* f = std::fopen(dump.c_str(), "wb");
    const size_t n = size_t(is[1]) * size_t(is[2]) * 3;
    if (!f || std::fwrite(net.input_data(0), sizeof(float), n, f) != n) {
      std::fprintf(stderr, "mtc nn-run: cannot write %s\n", dump.c_str());
      if (f) std::fclose(f);
      return 1;
    }
    std::fclose(f);
  }
  std::vector<double> ms;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    s = net.forward();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (!s.ok()) {
      std::fprintf(stderr, "mtc nn-run: %s\n", s.message().c_str());
      return 1;
    }
  }
  std::sort(ms.begin(), ms.end());
  if (profile) {
    // Per op type: calling-thread CPU time (robust on a loaded machine; with --threads > 1 it
    // misses the workers' share), summed over `repeat` passes, reported per pass.
    std::vector<double> op_ms;
    for (int r = 0; r < repeat; ++r) net.forward_profiled(&mtc::thread_cpu_ms, &op_ms);
    std::map<std::string, std::pair<double, int>> by_type;
    double total = 0;
    for (int k = 0; k < net.op_count(); ++k) {
      const nn::OpDesc& o = net.graph().ops[size_t(k)];
      auto& e = by_type[nn::op_type_name(o.type)];
      e.first += op_ms[size_t(k)] / repeat;
      e.second += 1;
      total += op_ms[size_t(k)] / repeat;
    }
    std::printf("profile (calling-thread CPU ms per pass, %d passes): total %.2f\n", repeat, total);
    for (const auto& e : by_type)
      std::printf("  %-16s %4d ops %8.3f ms %5.1f%%\n", e.first.c_str(), e.second.second, e.second.first,
                  100.0 * e.second.first / total);
    std::vector<int> idx(size_t(net.op_count()));
    for (size_t k = 0; k < idx.size(); ++k) idx[k] = int(k);
    std::sort(idx.begin(), idx.end(), [&](int a, int b) { return op_ms[size_t(a)] > op_ms[size_t(b)]; });
    std::printf("  slowest ops:\n");
    for (size_t k = 0; k < std::min<size_t>(8, idx.size()); ++k) {
      const nn::OpDesc& o = net.graph().ops[size_t(idx[k])];
      std::printf("    #%-4d %-16s %s %8.3f ms  %s\n", idx[k], nn::op_type_name(o.type),
                  nn::dims_to_string(net.graph().values[size_t(o.out)]).c_str(), op_ms[size_t(idx[k])] / repeat,
                  o.node.c_str());
    }
  }
  std::printf("net %s (%s): %d ops, weights %.1f MB, activation arena %.2f MB (%.2f MB without reuse)\n", name.c_str(),
              source.c_str(), net.op_count(), net.weight_bytes() / 1e6, net.arena_bytes() / 1e6,
              net.unplanned_bytes() / 1e6);
  std::printf("image %s %dx%d -> input %s, range [%g,%g] (centre square crop, bilinear)\n", image.c_str(), img.width(),
              img.height(), nn::dims_to_string(is).c_str(), range.lo, range.hi);
  std::printf("forward: %.2f ms median of %d, %d thread%s\n", ms[ms.size() / 2], repeat, threads, threads > 1 ? "s" : "");
  for (int o = 0; o < net.output_count(); ++o) {
    const float* d = net.output_data(o);
    const size_t n = net.output_size(o);
    double sum = 0, mn = d[0], mx = d[0];
    for (size_t i = 0; i < n; ++i) {
      sum += d[i];
      mn = std::min(mn, double(d[i]));
      mx = std::max(mx, double(d[i]));
    }
    std::printf("\noutput %s %s: mean %.6g min %.6g max %.6g\n  first:", net.output_name(o).c_str(),
                nn::dims_to_string(net.output_shape(o)).c_str(), sum / double(n), mn, mx);
    for (size_t i = 0; i < std::min<size_t>(n, 8); ++i) std::printf(" %.6g", d[i]);
    std::printf("\n");
    if (n == 1) std::printf("  flag: %.6f\n", d[0]);
    const int st = landmark_stride(name, net.output_name(o));
    if (st > 0 && n % size_t(st) == 0) {
      for (size_t k = 0; k < n / size_t(st); ++k) {
        std::printf("  %3zu:", k);
        for (int c = 0; c < st; ++c) std::printf(" %10.4f", d[k * size_t(st) + size_t(c)]);
        std::printf("\n");
      }
    }
  }
  return 0;
}

mtc::app::Registrar reg{"nn-run", "run one network on an image and print its outputs", &run};

}  // namespace
