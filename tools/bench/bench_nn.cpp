// tools/bench/bench_nn.cpp — `make bench` table for the network engine (mk/bench_nn.mk).
//
// usage: bench_nn [--models DIR] [--tfjs FILE] [--iters N] [--profile] NET...
//   For every NET (models/NET.mtcnet): median wall time of Net::forward() over N runs (default
//   20, after 3 warm-ups) single-threaded and with a 2-thread pool; the tfjs-wasm median read
//   from FILE (lines "tfjs net=<name> ... median_ms=<ms>" written by tools/bench/tfjs_bench.js
//   in the same `make bench` run); their ratio; the same for CPU time (this thread's CPU time
//   for ours at 1 thread, the node process's CPU time for tfjs), which is less disturbed by
//   other processes on a shared machine; achieved GFLOP/s (FLOPs / our 1-thread CPU time)
//   against the measured peak.
//   --profile: also time every conv/depthwise/matmul op of the net alone through nn/kernels.h
//   (same shapes, random weights) and print the heaviest, to see where the time goes.
//
// FLOPs count only the multiply-adds of Conv2D / DepthwiseConv2D / Conv2DTranspose / MatMul
// (2 per multiply-add, real channels, no padding lanes); elementwise ops are not counted.
// Peak: one core's FP32 FMA throughput measured with a register-only FMA loop at the widest
// ISA this CPU has (tools/bench/peak_*.cpp), so "% of peak" is against what the core really
// delivers now (clock and sharing included), not a datasheet number.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "core/cpu.h"
#include "core/prng.h"
#include "core/thread_pool.h"
#include "nn/kernels.h"
#include "nn/net.h"

namespace mtc_bench {
float fma_loop_avx512(long iters);
float fma_loop_avx2(long iters);
}  // namespace mtc_bench

using namespace mtc;
using Clock = std::chrono::steady_clock;

namespace {

double now_ms() {
  return std::chrono::duration<double, std::milli>(Clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// GFLOP/s of one core, measured.
double measure_peak_gflops(const char** isa) {
  float (*loop)(long) = nullptr;
  double flops_per_iter = 0;
  const SimdLevel lv = nn::clamp_simd_level(SimdLevel::Avx512);
  if (lv == SimdLevel::Avx512) {
    loop = mtc_bench::fma_loop_avx512;
    flops_per_iter = 16 * 16 * 2;
    *isa = "avx512";
  } else if (lv == SimdLevel::Avx2) {
    loop = mtc_bench::fma_loop_avx2;
    flops_per_iter = 12 * 8 * 2;
    *isa = "avx2";
  } else {
    *isa = "none";
    return 0;
  }
  volatile float sink = 0;
  sink = sink + loop(1000000);  // warm up the clock
  double best = 0;
  for (int rep = 0; rep < 200; ++rep) {  // short reps, best one: least disturbed by sharing
    const long iters = 200000;
    const double t0 = now_ms();
    sink = sink + loop(iters);
    const double ms = now_ms() - t0;
    best = std::max(best, flops_per_iter * iters / (ms * 1e6));
  }
  return best;
}

double op_flops(const nn::GraphDesc& g, const nn::OpDesc& op) {
  const std::vector<int>& out = g.values[size_t(op.out)];
  const std::vector<int>& in = g.values[size_t(op.in[0])];
  auto prod = [](const std::vector<int>& d) {
    double p = 1;
    for (int x : d) p *= x;
    return p;
  };
  const double taps = double(op.k[0]) * op.k[1];
  switch (op.type) {
    case nn::OpType::Conv2D: return 2.0 * prod(out) * taps * in.back();
    case nn::OpType::DepthwiseConv2D: return 2.0 * prod(out) * taps;
    case nn::OpType::Conv2DTranspose: return 2.0 * prod(in) * taps * out.back();
    case nn::OpType::MatMul: return 2.0 * prod(out) * in.back();
    default: return 0;
  }
}

double net_flops(const nn::GraphDesc& g) {
  double f = 0;
  for (const nn::OpDesc& op : g.ops) f += op_flops(g, op);
  return f;
}

// CPU time of the calling thread (ms): with 1 thread all the work runs there, so this is
// less sensitive than wall time to other processes sharing the cores.
double thread_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double time_forward(nn::Net& net, int iters, double* cpu_median = nullptr) {
  for (int i = 0; i < 3; ++i) net.forward();
  std::vector<double> t, c;
  for (int i = 0; i < iters; ++i) {
    const double t0 = now_ms(), c0 = thread_cpu_ms();
    const Status st = net.forward();
    c.push_back(thread_cpu_ms() - c0);
    t.push_back(now_ms() - t0);
    if (!st.ok()) {
      std::fprintf(stderr, "bench_nn: forward failed: %s\n", st.message().c_str());
      std::exit(1);
    }
  }
  if (cpu_median) *cpu_median = median(c);
  return median(t);
}

void fill_input(nn::Net& net) {
  for (int i = 0; i < net.input_count(); ++i) {
    size_t n = 1;
    for (int d : net.input_shape(i)) n *= size_t(d);
    Prng rng(uint64_t(1234 + i));
    float* x = net.input_data(i);
    for (size_t j = 0; j < n; ++j) x[j] = float(rng.uniform());
  }
}

// Times each heavy op alone through the kernel interface (random weights, same shapes).
void profile(const nn::GraphDesc& g, int iters) {
  struct Row { double ms, flops; std::string what; };
  std::vector<Row> rows;
  std::map<std::string, double> by_kind;
  Prng rng(99);
  double total = 0;
  for (const nn::OpDesc& op : g.ops) {
    const double fl = op_flops(g, op);
    if (fl == 0) continue;
    const std::vector<int>& in = g.values[size_t(op.in[0])];
    const std::vector<int>& out = g.values[size_t(op.out)];
    if (in.size() != 4 || out.size() != 4) continue;  // matmul etc.: skip (tiny)
    std::vector<float> x(size_t(in[1]) * in[2] * in[3]), y(size_t(out[1]) * out[2] * out[3]);
    for (float& v : x) v = float(rng.uniform(-1, 1));
    std::vector<float> bias(size_t(std::max(in[3], out[3])), 0.1f);
    std::vector<double> t;
    std::string kind;
    if (op.type == nn::OpType::Conv2D) {
      nn::Conv2DParams p;
      p.in_h = in[1]; p.in_w = in[2]; p.in_c = in[3];
      p.out_h = out[1]; p.out_w = out[2]; p.out_c = out[3];
      p.kernel_h = op.k[0]; p.kernel_w = op.k[1]; p.stride_h = op.s[0]; p.stride_w = op.s[1];
      p.dilation_h = op.d[0]; p.dilation_w = op.d[1]; p.pad_top = op.pad[0]; p.pad_left = op.pad[1];
      p.act = op.act == nn::Activation::Prelu ? nn::Activation::Relu : op.act;
      std::vector<float> w(nn::conv2d_packed_floats(p));
      for (float& v : w) v = float(rng.uniform(-0.1, 0.1));
      kind = "conv" + std::to_string(op.k[0]) + "x" + std::to_string(op.k[1]) + "s" + std::to_string(op.s[0]);
      for (int i = 0; i < iters + 2; ++i) {
        const double t0 = now_ms();
        nn::conv2d(p, x.data(), w.data(), bias.data(), y.data(), nullptr);
        if (i >= 2) t.push_back(now_ms() - t0);
      }
    } else if (op.type == nn::OpType::DepthwiseConv2D) {
      nn::DepthwiseParams p;
      p.in_h = in[1]; p.in_w = in[2]; p.in_c = in[3]; p.multiplier = out[3] / in[3];
      p.out_h = out[1]; p.out_w = out[2];
      p.kernel_h = op.k[0]; p.kernel_w = op.k[1]; p.stride_h = op.s[0]; p.stride_w = op.s[1];
      p.dilation_h = op.d[0]; p.dilation_w = op.d[1]; p.pad_top = op.pad[0]; p.pad_left = op.pad[1];
      p.act = op.act == nn::Activation::Prelu ? nn::Activation::Relu : op.act;
      std::vector<float> w(nn::depthwise_packed_floats(p));
      for (float& v : w) v = float(rng.uniform(-0.1, 0.1));
      kind = "dw" + std::to_string(op.k[0]) + "x" + std::to_string(op.k[1]) + "s" + std::to_string(op.s[0]);
      for (int i = 0; i < iters + 2; ++i) {
        const double t0 = now_ms();
        nn::depthwise_conv2d(p, x.data(), w.data(), bias.data(), y.data(), nullptr);
        if (i >= 2) t.push_back(now_ms() - t0);
      }
    } else {
      continue;
    }
    const double ms = median(t);
    total += ms;
    by_kind[kind] += ms;
    char buf[200];
    std::snprintf(buf, sizeof buf, "%-9s %3dx%3dx%4d -> %3dx%3dx%4d d%d pad%d,%d act %s", kind.c_str(),
                  in[1], in[2], in[3], out[1], out[2], out[3], op.d[0], op.pad[0], op.pad[1],
                  nn::activation_name(op.act));
    rows.push_back({ms, fl, buf});
  }
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.ms > b.ms; });
  std::printf("  kernel-only time of the conv/depthwise ops, 1 thread: %.2f ms\n", total);
  for (const auto& kv : by_kind) std::printf("    %-9s %7.3f ms\n", kv.first.c_str(), kv.second);
  for (size_t i = 0; i < rows.size() && i < 12; ++i)
    std::printf("    %7.3f ms %6.1f GFLOP/s  %s\n", rows[i].ms, rows[i].flops / (rows[i].ms * 1e6),
                rows[i].what.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  std::string models = "models", tfjs_file;
  int iters = 20;
  bool prof = false;
  std::vector<std::string> nets;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--models" && i + 1 < argc) models = argv[++i];
    else if (a == "--tfjs" && i + 1 < argc) tfjs_file = argv[++i];
    else if (a == "--iters" && i + 1 < argc) iters = std::atoi(argv[++i]);
    else if (a == "--profile") prof = true;
    else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "usage: bench_nn [--models DIR] [--tfjs FILE] [--iters N] [--profile] NET...\n");
      return 2;
    } else nets.push_back(a);
  }
  if (nets.empty() || iters < 1) {
    std::fprintf(stderr, "bench_nn: no nets given\n");
    return 2;
  }
  std::map<std::string, double> tfjs, tfjs_cpu;
  if (!tfjs_file.empty()) {
    std::ifstream f(tfjs_file);
    if (!f) {
      std::fprintf(stderr, "bench_nn: cannot read %s\n", tfjs_file.c_str());
      return 1;
    }
    std::string line;
    while (std::getline(f, line)) {
      if (line.rfind("tfjs ", 0) != 0) continue;
      const size_t n = line.find("net="), m = line.find("median_ms=");
      if (n == std::string::npos || m == std::string::npos) continue;
      const std::string name = line.substr(n + 4, line.find(' ', n) - (n + 4));
      tfjs[name] = std::atof(line.c_str() + m + 10);
      const size_t c = line.find("cpu_median_ms=");
      if (c != std::string::npos) tfjs_cpu[name] = std::atof(line.c_str() + c + 14);
    }
  }
  const char* isa = "";
  const double peak = measure_peak_gflops(&isa);
  double load1 = 0;
  if (FILE* la = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(la, "%lf", &load1) != 1) load1 = 0;
    std::fclose(la);
  }
  std::printf("nn engine: kernels at simd=%s; 1-core FMA peak measured %.1f GFLOP/s (%s loop); "
              "load average %.2f at start (shared machine: timings are noisy)\n",
              simd_level_name(simd_level()), peak, isa, load1);
  std::printf("| net | MFLOP | ours 1t ms | ours 2t ms | 1t/2t | tfjs-wasm 1t ms | ours/tfjs (wall) | "
              "ours 1t cpu-ms | tfjs cpu-ms | ours/tfjs (cpu) | GFLOP/s 1t (cpu) | %% of peak |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  ThreadPool pool2(2);
  std::vector<std::string> profiles;
  for (const std::string& name : nets) {
    const std::string path = models + "/" + name + ".mtcnet";
    nn::Net n1, n2;
    Status st = nn::Net::load_file(path, nullptr, &n1);
    if (st.ok()) st = nn::Net::load_file(path, &pool2, &n2);
    if (!st.ok()) {
      std::fprintf(stderr, "bench_nn: %s\n", st.message().c_str());
      return 1;
    }
    fill_input(n1);
    fill_input(n2);
    const double fl = net_flops(n1.graph());
    double c1 = 0;
    const double t1 = time_forward(n1, iters, &c1);
    const double t2 = time_forward(n2, iters);
    char tf_ms[32] = "-", ratio[32] = "-", tf_cpu[32] = "-", ratio_cpu[32] = "-";
    const auto it = tfjs.find(name);
    if (it != tfjs.end() && it->second > 0) {
      std::snprintf(tf_ms, sizeof tf_ms, "%.2f", it->second);
      std::snprintf(ratio, sizeof ratio, "%.2f", t1 / it->second);
    }
    const auto ic = tfjs_cpu.find(name);
    if (ic != tfjs_cpu.end() && ic->second > 0) {
      std::snprintf(tf_cpu, sizeof tf_cpu, "%.2f", ic->second);
      std::snprintf(ratio_cpu, sizeof ratio_cpu, "%.2f", c1 / ic->second);
    }
    const double gf = fl / (c1 * 1e6);
    std::printf("| %s | %.0f | %.2f | %.2f | %.2f | %s | %s | %.2f | %s | %s | %.1f | %.0f%% |\n",
                name.c_str(), fl / 1e6, t1, t2, t1 / t2, tf_ms, ratio, c1, tf_cpu, ratio_cpu, gf,
                peak > 0 ? 100.0 * gf / peak : 0.0);
    std::fflush(stdout);
  }
  if (prof) {
    for (const std::string& name : nets) {
      nn::Net n1;
      if (!nn::Net::load_file(models + "/" + name + ".mtcnet", nullptr, &n1).ok()) continue;
      std::printf("profile %s:\n", name.c_str());
      profile(n1.graph(), iters);
    }
  }
  return 0;
}
