// Graph-level tests of src/nn (the kernels are tested in test_nn_kernels.cpp): JSON reader,
// graph text, TFJS import, loader refusals on broken files, memory plan, no allocation in
// forward(), bit-identical outputs for 1/2/3 threads, and every converted net against the
// TensorFlow.js goldens of fixtures/golden/ (tools/reference/make_goldens.sh).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/container.h"
#include "core/crc32.h"
#include "core/fp16.h"
#include "core/json.h"
#include "core/prng.h"
#include "core/thread_pool.h"
#include "measure/movenet.h"
#include "nn/graph.h"
#include "nn/net.h"
#include "nn/preprocess.h"
#include "nn/tfjs_import.h"
#include "nn/tfjs_ops.h"
#include "support.h"

using namespace mtc;

namespace {

// Tolerances of issue 2: landmark coordinates (crop pixels) and every other output value.
constexpr double kLandmarkTolPx = 0.05;
constexpr double kAbsTol = 1e-3;
constexpr double kRelTol = 1e-3;

const char* kNets[] = {"blazepose-detector", "blazepose-lite",    "blazepose-full", "blazepose-heavy",
                       "handlandmark-lite",  "handlandmark-full", "handdetect",     "facemesh",
                       "movenet-multipose"};
const char* kImages[] = {"astronaut.png", "grace_hopper.jpg", "messi5.jpg", "handSrc.jpg", "sky.png"};

bool is_landmark_output(const std::string& net, const std::string& out) {
  if (net.rfind("blazepose-", 0) == 0 && net != "blazepose-detector") return out == "ld_3d";
  if (net.rfind("handlandmark", 0) == 0) return out == "Identity";
  if (net == "facemesh") return out == "output_mesh";
  return false;
}

std::string image_path(const std::string& img) {
  if (img == "messi5.jpg" || img == "handSrc.jpg") return mtc_test::asset_path(img);
  return mtc_test::repo_path("fixtures/images/" + img);
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& b) {
  FILE* f = std::fopen(path.c_str(), "wb");
  REQUIRE(f);
  REQUIRE(std::fwrite(b.data(), 1, b.size(), f) == b.size());
  std::fclose(f);
}
std::vector<uint8_t> read_bytes(const std::string& path) {
  std::vector<uint8_t> b;
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return b;
  uint8_t buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) b.insert(b.end(), buf, buf + n);
  std::fclose(f);
  return b;
}

// ---- golden files (format: tools/reference/run_tfjs.js) -------------------------------------
struct GoldenOutput {
  std::string name;
  std::vector<int> shape;
  size_t count = 0;
  double sum = 0, min = 0, max = 0;
  bool full = false;
  std::vector<double> values;                       // full
  std::vector<std::pair<size_t, double>> samples;   // sampled
  std::vector<std::pair<size_t, std::vector<double>>> toprows;
};
struct Golden {
  double input_sum = 0, input_sumsq = 0;
  size_t input_count = 0;
  std::vector<GoldenOutput> outputs;
};

std::map<std::string, std::string> fields(const std::string& line) {
  std::map<std::string, std::string> f;
  std::istringstream is(line);
  std::string tok;
  while (is >> tok) {
    const size_t eq = tok.find('=');
    if (eq != std::string::npos) f[tok.substr(0, eq)] = tok.substr(eq + 1);
  }
  return f;
}

bool parse_golden(const std::string& path, Golden* g) {
  std::ifstream f(path);
  if (!f) return false;
  std::string line;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream is(line);
    std::string kind;
    is >> kind;
    if (kind == "input") {
      auto m = fields(line);
      g->input_sum = std::atof(m["sum"].c_str());
      g->input_sumsq = std::atof(m["sumsq"].c_str());
      g->input_count = size_t(std::atoll(m["count"].c_str()));
    } else if (kind == "output") {
      auto m = fields(line);
      GoldenOutput o;
      o.name = m["name"];
      std::istringstream ss(m["shape"]);
      std::string d;
      while (std::getline(ss, d, ',')) o.shape.push_back(std::atoi(d.c_str()));
      o.count = size_t(std::atoll(m["count"].c_str()));
      o.sum = std::atof(m["sum"].c_str());
      o.min = std::atof(m["min"].c_str());
      o.max = std::atof(m["max"].c_str());
      o.full = m["mode"] == "full";
      g->outputs.push_back(o);
    } else if (kind == "values" && !g->outputs.empty()) {
      double v;
      while (is >> v) g->outputs.back().values.push_back(v);
    } else if (kind == "samples" && !g->outputs.empty()) {
      int k;
      is >> k;
      std::string tok;
      while (is >> tok) {
        const size_t c = tok.find(':');
        g->outputs.back().samples.emplace_back(size_t(std::atoll(tok.substr(0, c).c_str())),
                                               std::atof(tok.substr(c + 1).c_str()));
      }
    } else if (kind == "toprows" && !g->outputs.empty()) {
      int r, nf;
      is >> r >> nf;
      std::string tok;
      while (is >> tok) {
        const size_t c = tok.find(':');
        std::vector<double> row;
        std::istringstream rs(tok.substr(c + 1));
        std::string v;
        while (std::getline(rs, v, ',')) row.push_back(std::atof(v.c_str()));
        g->outputs.back().toprows.emplace_back(size_t(std::atoll(tok.substr(0, c).c_str())), row);
      }
    }
  }
  return !g->outputs.empty();
}

// Largest violation ratio |ours - ref| / tolerance over one output (<= 1 passes) and the
// largest absolute error, for the report.
struct Err {
  double ratio = 0, abs = 0;
  size_t at = 0;
  double ours = 0, ref = 0;
  void add(size_t i, double o, double r, bool landmark) {
    const double e = std::fabs(o - r);
    const double tol = landmark ? kLandmarkTolPx : kAbsTol + kRelTol * std::fabs(r);
    const double q = std::isfinite(e) ? e / tol : 1e30;
    if (e > abs) abs = e;
    if (q > ratio) {
      ratio = q;
      at = i;
      ours = o;
      ref = r;
    }
  }
};

// Loads a net once per test run (the heavy one takes a while with naive kernels).
nn::Net* cached_net(const std::string& name, ThreadPool* pool) {
  static std::map<std::string, nn::Net> nets;
  auto it = nets.find(name);
  if (it == nets.end()) {
    const std::string p = mtc_test::model_path(name + ".mtcnet");
    if (p.empty()) return nullptr;
    nn::Net n;
    Status s = nn::Net::load_file(p, pool, &n);
    if (!s.ok()) {
      FAIL_CHECK(s.message());
      return nullptr;
    }
    it = nets.emplace(name, std::move(n)).first;
  }
  it->second.set_pool(pool);
  return &it->second;
}

Status prepare_input(nn::Net* net, const std::string& name, const std::string& img_path) {
  ImageU8 img;
  MTC_TRY(nn::load_image_rgb(img_path, &img));
  nn::preprocess_square(img, net->input_shape(0)[1], nn::input_range_for(name), net->input_data(0));
  return Status::Ok();
}

// ---- tiny synthetic TFJS model ----------------------------------------------------------------
// A model.json + .bin in DIR with an input [1,6,6,2] -> Pad -> _FusedConv2D(3x3, bias, Relu) ->
// AddV2(const) -> Identity, weights float16 as in the real nets. OP2 replaces the AddV2 op name
// (to make an unsupported-op fixture).
void write_tiny_model(const std::string& dir, const std::string& op2, std::vector<float>* w_out,
                      std::vector<float>* b_out, std::vector<float>* c_out) {
  Prng r(7);
  std::vector<float> w(3 * 3 * 2 * 4), b(4), c(4);
  for (float& v : w) v = half_to_float(float_to_half(float(r.uniform(-1, 1))));
  for (float& v : b) v = half_to_float(float_to_half(float(r.uniform(-0.5, 0.5))));
  for (float& v : c) v = half_to_float(float_to_half(float(r.uniform(-0.5, 0.5))));
  std::vector<uint8_t> bin;
  auto put16 = [&](const std::vector<float>& v) {
    for (float x : v) {
      const uint16_t h = float_to_half(x);
      bin.push_back(uint8_t(h & 0xFF));
      bin.push_back(uint8_t(h >> 8));
    }
  };
  put16(w);
  put16(b);
  put16(c);
  const int32_t pads[8] = {0, 0, 1, 1, 1, 1, 0, 0};
  for (int32_t p : pads)
    for (int k = 0; k < 4; ++k) bin.push_back(uint8_t(uint32_t(p) >> (8 * k)));
  write_bytes(dir + "/tiny.bin", bin);
  const std::string q = "\"quantization\":{\"dtype\":\"float16\",\"original_dtype\":\"float32\"}";
  std::string j = R"({"format":"graph-model","generatedBy":"test","convertedBy":"test",
 "signature":{"inputs":{"x":{"name":"x:0"}},"outputs":{"out":{"name":"Identity:0"}}},
 "modelTopology":{"node":[
  {"name":"x","op":"Placeholder","attr":{"dtype":{"type":"DT_FLOAT"},"shape":{"shape":{"dim":[{"size":"-1"},{"size":"6"},{"size":"6"},{"size":"2"}]}}}},
  {"name":"w","op":"Const"},{"name":"b","op":"Const"},{"name":"c","op":"Const"},{"name":"p","op":"Const"},
  {"name":"pad","op":"Pad","input":["x","p"]},
  {"name":"conv","op":"_FusedConv2D","input":["pad","w","b"],"attr":{"strides":{"list":{"i":["1","2","2","1"]}},
   "padding":{"s":"VkFMSUQ="},"fused_ops":{"list":{"s":["Qmlhc0FkZA==","UmVsdQ=="]}},"num_args":{"i":"1"}}},
  {"name":"add","op":"OP2","input":["conv","c"]},
  {"name":"Identity","op":"Identity","input":["add"]}]},
 "weightsManifest":[{"paths":["tiny.bin"],"weights":[
  {"name":"w","shape":[3,3,2,4],"dtype":"float32",Q},
  {"name":"b","shape":[4],"dtype":"float32",Q},
  {"name":"c","shape":[4],"dtype":"float32",Q},
  {"name":"p","shape":[4,2],"dtype":"int32"}]}]})";
  j.replace(j.find("OP2"), 3, op2);
  for (size_t at; (at = j.find("Q}")) != std::string::npos;) j.replace(at, 1, q);
  std::ofstream(dir + "/tiny.json") << j;
  if (w_out) *w_out = w;
  if (b_out) *b_out = b;
  if (c_out) *c_out = c;
}

std::string tmp_dir() {
  static std::string d;
  if (d.empty()) {
    char tmpl[] = "/tmp/mtc_test_nn.XXXXXX";
    const char* p = mkdtemp(tmpl);
    REQUIRE(p);
    d = p;
  }
  return d;
}

}  // namespace

TEST_SUITE("nn") {

TEST_CASE("json: strict parsing with line:column errors") {
  Json j;
  REQUIRE(Json::parse(R"({"a":[1,2.5e3,-0,"x\u00e9\ud83d\ude00"],"b":{"c":null,"d":true},"n":"-12"})", "t", &j).ok());
  CHECK(j.find("a")->size() == 4);
  CHECK(j.find("a")->items()[1].as_double() == doctest::Approx(2500).epsilon(1e-12));
  CHECK(j.find("a")->items()[3].as_string() == "x\xc3\xa9\xf0\x9f\x98\x80");
  int64_t v = 0;
  CHECK(j.find("n")->as_int64(&v));
  CHECK(v == -12);
  CHECK(j.find("b")->find("d")->as_bool());
  const char* bad[] = {"{\"a\":1,}", "[1,]", "01", "{\"a\":1 \"b\":2}", "nan", "\"\\x\"", "[1] 2", "{\"a\":1,\"a\":2}",
                       "\"a\nb\"", "\"\\ud800\"", "", "[", "1.", "-", "{'a':1}", "/*c*/1"};
  for (const char* b : bad) {
    Status s = Json::parse(b, "bad.json", &j);
    CHECK_MESSAGE(!s.ok(), b);
    CHECK(s.message().find("bad.json:") == 0);
  }
  Status s = Json::parse("{\n  \"a\": [1,\n  2,,3]}", "f.json", &j);
  CHECK(s.message().find("f.json:3:5") == 0);
  JsonLimits lim;
  lim.max_depth = 3;
  CHECK(!Json::parse("[[[[1]]]]", "deep", &j, lim).ok());
  CHECK(Json::parse("[[[1]]]", "deep", &j, lim).ok());
}

TEST_CASE("graph: text round trip and refusals") {
  nn::GraphDesc g;
  g.source = "test";
  g.values = {{1, 4, 4, 2}, {1, 2, 2, 2}};
  g.inputs = {{0, "x", ""}};
  g.outputs = {{1, "y", "pool"}};
  nn::OpDesc op;
  op.type = nn::OpType::MaxPool;
  op.in = {0};
  op.out = 1;
  op.k[0] = op.k[1] = op.s[0] = op.s[1] = 2;
  op.node = "pool";
  g.ops = {op};
  const std::string t = nn::format_graph(g);
  nn::GraphDesc h;
  REQUIRE(nn::parse_graph(t, "g", &h).ok());
  CHECK(nn::format_graph(h) == t);
  Status s = nn::parse_graph("mtcnet_graph=2\n", "g", &h);
  CHECK(s.message().find("graph version 2 is not supported") != std::string::npos);
  s = nn::parse_graph(t + "op=Softmax out=1 in=0 node=sm\n", "g", &h);
  CHECK(s.message().find("unknown op type 'Softmax'") != std::string::npos);
}

TEST_CASE("tfjs import: tiny seeded model converts, fuses Pad/bias/activation and matches the reference kernels") {
  const std::string dir = tmp_dir();
  std::vector<float> w, b, c;
  write_tiny_model(dir, "AddV2", &w, &b, &c);
  const std::string out = dir + "/tiny.mtcnet";
  std::string summary;
  Status s = nn::convert_tfjs(dir + "/tiny.json", true, out, &summary);
  REQUIRE_MESSAGE(s.ok(), s.message());
  nn::Net net;
  s = nn::Net::load_file(out, nullptr, &net);
  REQUIRE_MESSAGE(s.ok(), s.message());
  // Pad fused into the conv and Relu into it; the AddV2 comes after the Relu, so it must stay a
  // separate op (folding it into the bias would change the result): 2 ops.
  REQUIRE(net.op_count() == 2);
  CHECK(net.graph().ops[1].type == nn::OpType::Add);
  CHECK(net.graph().ops[0].pad[0] == 1);
  CHECK(net.graph().ops[0].act == nn::Activation::Relu);
  REQUIRE(net.output_index("out") == 0);
  CHECK(net.output_shape(0) == std::vector<int>{1, 3, 3, 4});
  Prng r(3);
  std::vector<float> x(6 * 6 * 2);
  for (float& v : x) v = float(r.uniform(-1, 1));
  std::memcpy(net.input_data(0), x.data(), x.size() * 4);
  REQUIRE(net.forward().ok());
  // Independent expectation: TF semantics written out directly (pad 1, VALID 3x3 stride 2,
  // + bias, relu, + c).
  for (int oy = 0; oy < 3; ++oy)
    for (int ox = 0; ox < 3; ++ox)
      for (int oc = 0; oc < 4; ++oc) {
        double acc = b[oc];
        for (int ky = 0; ky < 3; ++ky)
          for (int kx = 0; kx < 3; ++kx) {
            const int iy = oy * 2 + ky - 1, ix = ox * 2 + kx - 1;
            if (iy < 0 || ix < 0 || iy >= 6 || ix >= 6) continue;
            for (int ic = 0; ic < 2; ++ic) acc += double(x[(iy * 6 + ix) * 2 + ic]) * w[((ky * 3 + kx) * 2 + ic) * 4 + oc];
          }
        // Relu is applied before the add in the source graph; the converter must not have moved it.
        const double want = std::max(acc, 0.0) + c[oc];
        CHECK(net.output_data(0)[(oy * 3 + ox) * 4 + oc] == doctest::Approx(want).epsilon(1e-5));
      }
  // --dtype f32 stores the same (fp16-exact) values in float32: outputs are bit-identical.
  REQUIRE(nn::convert_tfjs(dir + "/tiny.json", false, dir + "/tiny32.mtcnet", nullptr).ok());
  nn::Net net32;
  REQUIRE(nn::Net::load_file(dir + "/tiny32.mtcnet", nullptr, &net32).ok());
  Container c32;
  REQUIRE(Container::open_file(dir + "/tiny32.mtcnet", &c32).ok());
  for (const TensorView& t : c32.tensors()) CHECK(t.dtype == DType::F32);
  std::memcpy(net32.input_data(0), x.data(), x.size() * 4);
  REQUIRE(net32.forward().ok());
  CHECK(std::memcmp(net32.output_data(0), net.output_data(0), net.output_size(0) * 4) == 0);
}

TEST_CASE("tfjs import: Sub of a constant is Add of its negation; --outputs converts up to a named tensor") {
  const std::string dir = tmp_dir();
  std::vector<float> w, b, c;
  write_tiny_model(dir, "AddV2", &w, &b, &c);
  REQUIRE(nn::convert_tfjs(dir + "/tiny.json", true, dir + "/add.mtcnet", nullptr).ok());
  REQUIRE(nn::convert_tfjs(dir + "/tiny.json", true, dir + "/conv.mtcnet", nullptr, "conv").ok());
  write_tiny_model(dir, "Sub", nullptr, nullptr, nullptr);
  REQUIRE(nn::convert_tfjs(dir + "/tiny.json", true, dir + "/sub.mtcnet", nullptr).ok());
  nn::Net add, conv, sub;
  REQUIRE(nn::Net::load_file(dir + "/add.mtcnet", nullptr, &add).ok());
  REQUIRE(nn::Net::load_file(dir + "/conv.mtcnet", nullptr, &conv).ok());
  REQUIRE(nn::Net::load_file(dir + "/sub.mtcnet", nullptr, &sub).ok());
  CHECK(conv.op_count() == 1);              // the graph stops at the conv
  REQUIRE(conv.output_index("conv") == 0);  // named by its tensor
  for (nn::Net* n : {&add, &conv, &sub})
    for (int i = 0; i < 6 * 6 * 2; ++i) n->input_data(0)[i] = float(Prng(5 + i).uniform(-1, 1));
  REQUIRE(add.forward().ok());
  REQUIRE(conv.forward().ok());
  REQUIRE(sub.forward().ok());
  for (int i = 0; i < 3 * 3 * 4; ++i) {
    const float y = conv.output_data(0)[i], k = c[size_t(i % 4)];
    CHECK(add.output_data(0)[i] == doctest::Approx(y + k).epsilon(1e-6));
    CHECK(sub.output_data(0)[i] == doctest::Approx(y - k).epsilon(1e-6));
  }
  const Status bad = nn::convert_tfjs(dir + "/tiny.json", true, dir + "/x.mtcnet", nullptr, "conv,nope");
  CHECK(bad.message().find("no node 'nope'") != std::string::npos);
}

TEST_CASE("tfjs import: an unsupported op is refused naming the op and node") {
  const std::string dir = tmp_dir();
  write_tiny_model(dir, "Softplus", nullptr, nullptr, nullptr);
  Status s = nn::convert_tfjs(dir + "/tiny.json", true, dir + "/bad.mtcnet", nullptr);
  REQUIRE(!s.ok());
  CHECK(s.message().find("unsupported op 'Softplus'") != std::string::npos);
  CHECK(s.message().find("node 'add'") != std::string::npos);
  CHECK(s.message().find("tiny.json") != std::string::npos);
  // A shard shorter than the manifest says.
  write_tiny_model(dir, "AddV2", nullptr, nullptr, nullptr);
  std::vector<uint8_t> bin = read_bytes(dir + "/tiny.bin");
  bin.resize(bin.size() - 10);
  write_bytes(dir + "/tiny.bin", bin);
  s = nn::convert_tfjs(dir + "/tiny.json", true, dir + "/bad.mtcnet", nullptr);
  CHECK(s.message().find("weight 'p' needs bytes") != std::string::npos);
}

TEST_CASE("tfjs import: the op table finds each of its ops by exact name, and the refusal lists them") {
  const std::string& list = nn::tfjs::supported_ops();
  std::vector<std::string> names;
  for (size_t p = 0; p < list.size();) {
    const size_t e = std::min(list.find(", ", p), list.size());
    names.push_back(list.substr(p, e - p));
    p = e + 2;
  }
  CHECK(names.size() == 31);
  for (const std::string& n : names) CHECK_MESSAGE(bool(nn::tfjs::find_op(n)), n);
  for (const char* n : {"Softplus", "", "conv2d", "Conv2D ", "Relu7"}) CHECK_MESSAGE(!nn::tfjs::find_op(n), n);
  CHECK((nn::tfjs::find_op("Conv2D") == nn::tfjs::find_op("_FusedConv2D")));  // one conversion, fused or not
  CHECK((nn::tfjs::find_op("Conv2D") != nn::tfjs::find_op("MatMul")));
  const std::string dir = tmp_dir();
  write_tiny_model(dir, "Softplus", nullptr, nullptr, nullptr);
  const Status s = nn::convert_tfjs(dir + "/tiny.json", true, dir + "/bad.mtcnet", nullptr);
  REQUIRE(!s.ok());
  CHECK(s.message().find("mtc supports " + list) != std::string::npos);
}

TEST_CASE("loader: broken .mtcnet files fail with a clear message, never crash") {
  const std::string dir = tmp_dir();
  write_tiny_model(dir, "AddV2", nullptr, nullptr, nullptr);
  const std::string good = dir + "/tiny_ok.mtcnet";
  REQUIRE(nn::convert_tfjs(dir + "/tiny.json", false, good, nullptr).ok());
  const std::vector<uint8_t> bytes = read_bytes(good);
  REQUIRE(bytes.size() > 200);
  nn::Net net;
  auto restamp = [](std::vector<uint8_t>& f) {
    const uint32_t c = crc32(f.data() + 64, f.size() - 64);
    std::memcpy(f.data() + 56, &c, 4);
  };
  SUBCASE("truncated") {
    std::vector<uint8_t> b(bytes.begin(), bytes.begin() + long(bytes.size() / 2));
    write_bytes(dir + "/truncated.mtcnet", b);
    Status s = nn::Net::load_file(dir + "/truncated.mtcnet", nullptr, &net);
    REQUIRE(!s.ok());
    CHECK(s.message().find("truncated.mtcnet") != std::string::npos);
    MESSAGE(s.message());
  }
  SUBCASE("corrupt checksum") {
    std::vector<uint8_t> b = bytes;
    b[b.size() - 3] ^= 0x5A;
    write_bytes(dir + "/corrupt.mtcnet", b);
    Status s = nn::Net::load_file(dir + "/corrupt.mtcnet", nullptr, &net);
    REQUIRE(!s.ok());
    CHECK(s.message().find("corrupt.mtcnet") != std::string::npos);
    CHECK(s.message().find("checksum") != std::string::npos);
  }
  SUBCASE("wrong version") {
    std::vector<uint8_t> b = bytes;
    const uint32_t v = 7;
    std::memcpy(b.data() + 4, &v, 4);
    write_bytes(dir + "/version.mtcnet", b);
    Status s = nn::Net::load_file(dir + "/version.mtcnet", nullptr, &net);
    REQUIRE(!s.ok());
    CHECK(s.message().find("version.mtcnet") != std::string::npos);
    CHECK(s.message().find("version") != std::string::npos);
    MESSAGE(s.message());
  }
  SUBCASE("wrong tensor shape") {
    // Rebuild the container with the conv filter stored as [3,3,3,4] (48 floats -> 72).
    Container c;
    REQUIRE(Container::open_file(good, &c).ok());
    ContainerWriter wr("NET");
    std::string filter;
    for (const TensorView& t : c.tensors()) {
      if (t.shape.size() == 4) {
        filter = t.name;
        std::vector<float> f(3 * 3 * 3 * 4, 0.5f);
        REQUIRE(wr.add(t.name, t.dtype, {3, 3, 3, 4}, f.data(), f.size() * 4).ok());
      } else {
        REQUIRE(wr.add(t.name, t.dtype, t.shape, t.data, t.byte_size).ok());
      }
    }
    wr.set_metadata(c.metadata());
    REQUIRE(wr.write_file(dir + "/shape.mtcnet").ok());
    Status s = nn::Net::load_file(dir + "/shape.mtcnet", nullptr, &net);
    REQUIRE(!s.ok());
    CHECK(s.message().find("shape.mtcnet") != std::string::npos);
    CHECK(s.message().find("tensor '" + filter + "' has shape [3,3,3,4], expected [3,3,2,4]") != std::string::npos);
    MESSAGE(s.message());
  }
  SUBCASE("missing tensor and bad graph text") {
    Container c;
    REQUIRE(Container::open_file(good, &c).ok());
    ContainerWriter wr("NET");
    wr.set_metadata(c.metadata());
    REQUIRE(wr.write_file(dir + "/empty.mtcnet").ok());
    Status s = nn::Net::load_file(dir + "/empty.mtcnet", nullptr, &net);
    CHECK(s.message().find("is missing") != std::string::npos);
    ContainerWriter w2("NET");
    w2.set_metadata("mtcnet_graph=1\nvalue=0 shape=1,2\nop=Relu out=5 in=0 node=r\ninput=0 name=x\noutput=5 name=y\n");
    REQUIRE(w2.write_file(dir + "/graph.mtcnet").ok());
    s = nn::Net::load_file(dir + "/graph.mtcnet", nullptr, &net);
    CHECK(s.message().find("out of range") != std::string::npos);
    ContainerWriter w3("BODY");
    REQUIRE(w3.write_file(dir + "/kind.mtcnet").ok());
    s = nn::Net::load_file(dir + "/kind.mtcnet", nullptr, &net);
    CHECK(!s.ok());
  }
  SUBCASE("random byte flips with a valid checksum") {
    // Seeded fuzz of the header/table/metadata: every result must be ok or a message.
    Prng r(11);
    for (int it = 0; it < 200; ++it) {
      std::vector<uint8_t> b = bytes;
      const size_t limit = std::min<size_t>(b.size(), 64 + 600);
      for (int k = 0; k < 3; ++k) b[size_t(r.below(limit))] ^= uint8_t(1u << r.below(8));
      restamp(b);
      // 64-byte aligned copy for open_memory.
      std::vector<uint8_t> store(b.size() + 64);
      uint8_t* p = store.data() + (64 - reinterpret_cast<uintptr_t>(store.data()) % 64) % 64;
      std::memcpy(p, b.data(), b.size());
      Status s = nn::Net::load_memory(p, b.size(), "fuzz", nullptr, &net);
      if (!s.ok()) CHECK(!s.message().empty());
    }
  }
}

TEST_CASE("preprocess: unreadable and oversized images are refused by name") {
  const std::string dir = tmp_dir();
  std::vector<uint8_t> junk(300);
  Prng r(5);
  for (uint8_t& c : junk) c = uint8_t(r.below(256));
  junk[0] = 0x89, junk[1] = 'P', junk[2] = 'N', junk[3] = 'G';
  write_bytes(dir + "/broken.png", junk);
  ImageU8 img;
  Status s = nn::load_image_rgb(dir + "/broken.png", &img);
  REQUIRE(!s.ok());
  CHECK(s.message().find("broken.png") != std::string::npos);
  s = nn::load_image_rgb(dir + "/does_not_exist.jpg", &img);
  CHECK(s.message().find("does_not_exist.jpg") != std::string::npos);
}

TEST_CASE("preprocess: centre crop + half-pixel bilinear on a synthetic ramp") {
  // 8x4 image, R = 10*x, G = 20*y: the crop is x in [2,6); resizing 4 -> 2 samples x = 0.5 and
  // 2.5 of the crop (between pixel centres), so R = 10*(2+0.5) and 10*(2+2.5).
  ImageU8 img(8, 4, 3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) {
      img.at(x, y, 0) = uint8_t(10 * x);
      img.at(x, y, 1) = uint8_t(20 * y);
      img.at(x, y, 2) = 255;
    }
  float out[2 * 2 * 3];
  nn::preprocess_square(img, 2, nn::InputRange{0.f, 1.f}, out);
  CHECK(out[0] == doctest::Approx(25.0 / 255).epsilon(1e-6));
  CHECK(out[3] == doctest::Approx(45.0 / 255).epsilon(1e-6));
  CHECK(out[1] == doctest::Approx(10.0 / 255).epsilon(1e-6));
  CHECK(out[7] == doctest::Approx(50.0 / 255).epsilon(1e-6));
  CHECK(out[2] == doctest::Approx(1.0).epsilon(1e-6));
  nn::preprocess_square(img, 2, nn::InputRange{-1.f, 1.f}, out);
  CHECK(out[2] == doctest::Approx(1.0).epsilon(1e-6));
  CHECK(out[0] == doctest::Approx(-1 + 2 * 25.0 / 255).epsilon(1e-6));
}

// MTC_TEST_NETS=a,b limits the golden comparison to those nets (the emulated ARM CI subset,
// docs/arm.md); unset: every net. The tolerances are the same either way.
bool net_selected(const std::string& name) {
  const char* sel = std::getenv("MTC_TEST_NETS");
  if (!sel || !*sel) return true;
  return ("," + std::string(sel) + ",").find("," + name + ",") != std::string::npos;
}

TEST_CASE("net: every converted net matches TensorFlow.js on every image") {
  ThreadPool pool(2);
  int compared = 0;
  for (const char* net_name : kNets) {
    if (!net_selected(net_name)) continue;
    ++compared;
    nn::Net* net = cached_net(net_name, &pool);
    if (!net) continue;
    double worst_lm = 0, worst_other = 0, worst_ratio = 0;
    for (const char* img : kImages) {
      std::string stem = img;
      stem = stem.substr(0, stem.rfind('.'));
      const std::string gpath = mtc_test::repo_path("fixtures/golden/" + std::string(net_name) + "__" + stem + ".txt");
      Golden g;
      if (!parse_golden(gpath, &g)) {
        FAIL_CHECK("golden " << gpath << " is missing or empty (tools/reference/make_goldens.sh)");
        continue;
      }
      const std::string ip = image_path(img);
      if (ip.empty()) continue;
      Status s = prepare_input(net, net_name, ip);
      REQUIRE_MESSAGE(s.ok(), s.message());
      // The input tensor must be the one TFJS saw (same preprocessing rule, same bytes).
      const size_t n_in = size_t(net->input_shape(0)[1]) * size_t(net->input_shape(0)[2]) * 3;
      REQUIRE(n_in == g.input_count);
      double sum = 0, sumsq = 0;
      for (size_t i = 0; i < n_in; ++i) {
        sum += net->input_data(0)[i];
        sumsq += double(net->input_data(0)[i]) * net->input_data(0)[i];
      }
      CHECK_MESSAGE(sum == doctest::Approx(g.input_sum).epsilon(1e-9), net_name << " " << img << " input differs");
      CHECK(sumsq == doctest::Approx(g.input_sumsq).epsilon(1e-9));
      REQUIRE(net->forward().ok());
      for (const GoldenOutput& go : g.outputs) {
        const int oi = net->output_index(go.name);
        REQUIRE_MESSAGE(oi >= 0, net_name << ": no output '" << go.name << "'");
        REQUIRE(net->output_size(oi) == go.count);
        CHECK(net->output_shape(oi) == go.shape);
        const float* d = net->output_data(oi);
        const bool lm = is_landmark_output(net_name, go.name);
        Err e;
        if (go.full) {
          REQUIRE(go.values.size() == go.count);
          for (size_t i = 0; i < go.count; ++i) e.add(i, d[i], go.values[i], lm);
        } else {
          for (const auto& sm : go.samples) e.add(sm.first, d[sm.first], sm.second, lm);
          for (const auto& row : go.toprows) {
            const size_t nf = row.second.size();
            for (size_t f = 0; f < nf; ++f) e.add(row.first * nf + f, d[row.first * nf + f], row.second[f], lm);
          }
          double s2 = 0, mn = d[0], mx = d[0];
          for (size_t i = 0; i < go.count; ++i) {
            s2 += d[i];
            mn = std::min(mn, double(d[i]));
            mx = std::max(mx, double(d[i]));
          }
          e.add(SIZE_MAX, s2 / double(go.count), go.sum / double(go.count), false);  // mean
          e.add(SIZE_MAX, mn, go.min, false);
          e.add(SIZE_MAX, mx, go.max, false);
        }
        CHECK_MESSAGE(e.ratio <= 1.0, std::string(net_name) << " on " << img << ", output " << go.name << ": element " << e.at
                                               << " is " << e.ours << ", TFJS " << e.ref << " (max abs error " << e.abs
                                               << (lm ? " px" : "") << ")");
        (lm ? worst_lm : worst_other) = std::max(lm ? worst_lm : worst_other, e.abs);
        worst_ratio = std::max(worst_ratio, e.ratio);
      }
    }
    MESSAGE(std::string(net_name) << ": max |ours - TFJS| landmarks " << worst_lm << " px, other outputs " << worst_other
                     << "; worst error / tolerance " << worst_ratio);
  }
  CHECK_MESSAGE(compared > 0, "MTC_TEST_NETS=" << std::getenv("MTC_TEST_NETS") << " names none of the nets");
}

// MoveNet MultiPose: mtc runs the net up to its heads and decodes them in C++
// (measure::movenet_decode); TFJS runs the whole graph, decoding included. On the same input the
// six candidates must agree: person score, box, every keypoint score, and the position of each
// keypoint whose score passes the net's threshold (0.127). Tolerances: 0.01 for scores, 0.004 of
// the input side (1 px at 256) for boxes and keypoints; the heads differ from TFJS's by float
// rounding only (the golden loop above).
TEST_CASE("movenet: the C++ decoding of the heads gives TFJS's whole-graph output") {
  const std::string mp = mtc_test::model_path("movenet-multipose.mtcnet");
  REQUIRE_MESSAGE(!mp.empty(), "models/movenet-multipose.mtcnet (make models)");
  measure::MoveNet mn;
  REQUIRE(mn.init(mp.substr(0, mp.rfind('/')), nullptr).ok());
  int compared = 0;
  double worst_score = 0, worst_box = 0, worst_kp = 0;
  for (const char* img : kImages) {
    std::string stem = img;
    stem = stem.substr(0, stem.rfind('.'));
    Golden g;
    const std::string gpath = mtc_test::repo_path("fixtures/golden/movenet-multipose-output__" + stem + ".txt");
    REQUIRE_MESSAGE(parse_golden(gpath, &g), gpath << " (tools/reference/make_goldens.sh)");
    REQUIRE(g.outputs.size() == 1);
    REQUIRE(g.outputs[0].values.size() == size_t(measure::kMoveNetPeople * 56));
    const std::string ip = image_path(img);
    if (ip.empty()) continue;
    REQUIRE(prepare_input(&mn.net(), "movenet-multipose", ip).ok());
    REQUIRE(mn.net().forward().ok());
    measure::MoveNetPerson p[measure::kMoveNetPeople];
    REQUIRE(mn.decode(p).ok());
    const std::vector<double>& v = g.outputs[0].values;
    for (int i = 0; i < measure::kMoveNetPeople; ++i) {
      const double* r = &v[size_t(i) * 56];
      INFO(img << " candidate " << i);
      const double ds = std::fabs(p[i].score - r[55]);
      CHECK(ds <= 0.01);
      worst_score = std::max(worst_score, ds);
      if (r[55] < 0.05f) continue;  // an empty candidate: its box and keypoints mean nothing
      const float box[4] = {p[i].ymin, p[i].xmin, p[i].ymax, p[i].xmax};
      for (int c = 0; c < 4; ++c) {
        CHECK(std::fabs(box[c] - r[51 + c]) <= 0.004);
        worst_box = std::max(worst_box, double(std::fabs(box[c] - r[51 + c])));
      }
      for (int k = 0; k < measure::kMoveNetKeypoints; ++k) {
        const double ry = r[3 * k], rx = r[3 * k + 1], rs = r[3 * k + 2];
        INFO("keypoint " << k << " ours (" << p[i].kp[k].x << ", " << p[i].kp[k].y << ") score " << p[i].kp_score[k]
                         << ", TFJS (" << rx << ", " << ry << ") score " << rs);
        CHECK(std::fabs(p[i].kp_score[k] - rs) <= 0.01);
        if (rs <= 0.127) continue;  // under the net's keypoint threshold
        const double d = std::max(std::fabs(p[i].kp[k].x - rx), std::fabs(p[i].kp[k].y - ry));
        CHECK(d <= 0.004);
        worst_kp = std::max(worst_kp, d);
      }
      ++compared;
    }
  }
  MESSAGE("movenet decode vs TFJS: " << compared << " candidates; max |score| " << worst_score << ", box " << worst_box
                                     << ", keypoint " << worst_kp << " (input-normalised)");
  CHECK(compared >= 3);
}

TEST_CASE("net: no person on a sky image -> low pose and hand flags") {
  const std::string sky = mtc_test::repo_path("fixtures/images/sky.png");
  struct Case {
    const char* net;
    const char* out;
  } cases[] = {{"blazepose-lite", "output_poseflag"},
               {"blazepose-full", "output_poseflag"},
               {"blazepose-heavy", "output_poseflag"},
               {"handlandmark-lite", "Identity_1"},
               {"handlandmark-full", "Identity_1"}};
  for (const Case& c : cases) {
    nn::Net* net = cached_net(c.net, nullptr);
    if (!net) continue;
    REQUIRE(prepare_input(net, c.net, sky).ok());
    REQUIRE(net->forward().ok());
    const int oi = net->output_index(c.out);
    REQUIRE(oi >= 0);
    CHECK_MESSAGE(net->output_data(oi)[0] < 0.1f, c.net << " flag on sky " << net->output_data(oi)[0]);
  }
  // ...and high on the person images.
  nn::Net* net = cached_net("blazepose-full", nullptr);
  if (net) {
    const std::string messi = mtc_test::asset_path("messi5.jpg");
    if (!messi.empty()) {
      REQUIRE(prepare_input(net, "blazepose-full", messi).ok());
      REQUIRE(net->forward().ok());
      CHECK(net->output_data(net->output_index("output_poseflag"))[0] > 0.5f);
    }
  }
}

TEST_CASE("net: forward() allocates nothing and outputs are bit-identical for 1, 2, 3 threads") {
  for (const char* name : {"blazepose-full", "handdetect", "facemesh", "handlandmark-lite", "blazepose-detector"}) {
    std::vector<std::vector<float>> first;
    for (int threads = 1; threads <= 3; ++threads) {
      ThreadPool pool(threads);
      nn::Net* net = cached_net(name, &pool);
      if (!net) break;
      REQUIRE(prepare_input(net, name, mtc_test::repo_path("fixtures/images/astronaut.png")).ok());
      uint64_t allocs;
      {
        mtc_test::AllocCounter counter;
        REQUIRE(net->forward().ok());
        allocs = counter.count();
      }
      CHECK_MESSAGE(allocs == 0, name << " forward() with " << threads << " threads allocated " << allocs << " times");
      for (int o = 0; o < net->output_count(); ++o) {
        std::vector<float> v(net->output_data(o), net->output_data(o) + net->output_size(o));
        if (threads == 1) {
          first.push_back(v);
        } else {
          CHECK_MESSAGE(std::memcmp(v.data(), first[o].data(), v.size() * 4) == 0,
                        name << " output " << net->output_name(o) << " differs with " << threads << " threads");
        }
      }
      net->set_pool(nullptr);
    }
  }
}

TEST_CASE("net: the memory plan reuses buffers and the API finds outputs by name") {
  nn::Net* net = cached_net("blazepose-full", nullptr);
  if (!net) return;
  MESSAGE("blazepose-full: arena " << net->arena_bytes() << " bytes planned vs " << net->unplanned_bytes()
                                   << " without reuse; weights " << net->weight_bytes() << " bytes");
  CHECK(net->arena_bytes() * 3 < net->unplanned_bytes());
  CHECK(net->input_count() == 1);
  CHECK(net->input_shape(0) == std::vector<int>{1, 256, 256, 3});
  CHECK(net->output_index("ld_3d") >= 0);
  CHECK(net->output_index("Identity_2:0") == net->output_index("ld_3d"));
  CHECK(net->output_index("nope") == -1);
  CHECK(net->output_shape(net->output_index("activation_heatmap")) == std::vector<int>{1, 64, 64, 39});
  nn::Net* hl = cached_net("handlandmark-full", nullptr);
  if (hl) CHECK(hl->output_index("Identity_1") >= 0);
}

TEST_CASE("drop_output: the segmentation head of blazepose-full is skipped, the other outputs keep their bytes") {
  const std::string p = mtc_test::model_path("blazepose-full.mtcnet");
  REQUIRE(!p.empty());
  nn::Net full, pruned;
  REQUIRE(nn::Net::load_file(p, nullptr, &full).ok());
  REQUIRE(nn::Net::load_file(p, nullptr, &pruned).ok());
  CHECK(!pruned.drop_output("no_such_output").ok());
  REQUIRE(pruned.drop_output("activation_segmentation").ok());
  CHECK(pruned.live_op_count() < full.live_op_count());
  CHECK(full.live_op_count() == full.op_count());
  const size_t n = full.input_shape(0)[1] * size_t(full.input_shape(0)[2]) * 3;
  Prng rng(5);
  for (size_t i = 0; i < n; ++i) full.input_data(0)[i] = pruned.input_data(0)[i] = float(rng.uniform());
  REQUIRE(full.forward().ok());
  uint64_t allocs = 0;
  {
    mtc_test::AllocCounter count;
    REQUIRE(pruned.forward().ok());
    allocs = count.count();
  }
  CHECK(allocs == 0);
  CHECK(pruned.arena_bytes() < full.arena_bytes());  // planned again without the head's values
  for (const char* name : {"ld_3d", "world_3d", "output_poseflag", "activation_heatmap"}) {
    const int a = full.output_index(name), b = pruned.output_index(name);
    REQUIRE(a >= 0);
    REQUIRE(a == b);
    CHECK_MESSAGE(std::memcmp(full.output_data(a), pruned.output_data(b), full.output_size(a) * sizeof(float)) == 0,
                  name);
  }
}

// Banded blocks (nn/net.h): the shipped nets' largest inverted-residual blocks run in row bands
// (MoveNet: stride-2 depthwise after a 1x1 expand, its first 3x3 stride-2 conv as an expand;
// BlazePose: 5x5 stride 2; hand: 3x3 stride 1 and 2), on 1 and 2 threads (the SIMD levels by
// MTC_SIMD=scalar|avx2|avx512 or on ARM); the outputs are the bytes of the same net run
// op by op on whole tensors, and the banded plan is smaller.
TEST_CASE("banded blocks: the same output bytes as op by op, in a smaller arena") {
  for (const char* name : {"movenet-multipose", "blazepose-full", "handlandmark-full"}) {
    const std::string p = mtc_test::model_path(std::string(name) + ".mtcnet");
    REQUIRE_MESSAGE(!p.empty(), name);
    nn::Net banded, whole;
    REQUIRE(nn::Net::load_file(p, nullptr, &banded).ok());
    REQUIRE(nn::Net::load_file(p, nullptr, &whole).ok());
    REQUIRE(whole.run_unbanded().ok());
    // a replica shares BANDED's ops (Net::replicate): switching it to op by op leaves BANDED's blocks
    nn::Net replica;
    REQUIRE(banded.replicate(nullptr, &replica).ok());
    REQUIRE(replica.run_unbanded().ok());
    CHECK(replica.banded_block_count() == 0);
    CHECK(replica.arena_bytes() == whole.arena_bytes());
    CHECK(banded.banded_block_count() >= 2);
    CHECK(whole.banded_block_count() == 0);
    MESSAGE(std::string(name) << ": arena " << banded.arena_bytes() << " bytes banded (" << banded.banded_block_count()
                 << " blocks), " << whole.arena_bytes() << " op by op");
    CHECK(banded.arena_bytes() < whole.arena_bytes());
    const std::vector<int>& is = banded.input_shape(0);
    const size_t n = size_t(is[1]) * is[2] * is[3];
    Prng rng(21);
    for (size_t i = 0; i < n; ++i) banded.input_data(0)[i] = whole.input_data(0)[i] = float(rng.uniform());
    REQUIRE(whole.forward().ok());
    std::copy(whole.input_data(0), whole.input_data(0) + n, replica.input_data(0));
    REQUIRE(replica.forward().ok());
    for (int o = 0; o < replica.output_count(); ++o)
      CHECK(std::memcmp(replica.output_data(o), whole.output_data(o), replica.output_size(o) * sizeof(float)) == 0);
    for (int threads : {1, 2}) {
      ThreadPool pool(threads);
      banded.set_pool(threads > 1 ? &pool : nullptr);
      uint64_t allocs = 0;
      {
        mtc_test::AllocCounter count;
        REQUIRE(banded.forward().ok());
        allocs = count.count();
      }
      CHECK(allocs == 0);
      for (int o = 0; o < banded.output_count(); ++o)
        CHECK_MESSAGE(std::memcmp(banded.output_data(o), whole.output_data(o), banded.output_size(o) * sizeof(float)) == 0,
                      std::string(name) << " output " << banded.output_name(o) << " on " << threads << " threads");
      banded.set_pool(nullptr);
    }
  }
}

TEST_CASE("replicate: a second instance shares the weights, has its own arena, and gives the same bytes concurrently") {
  const std::string p = mtc_test::model_path("handlandmark-full.mtcnet");
  REQUIRE(!p.empty());
  nn::Net a, b, unloaded, none;
  REQUIRE(nn::Net::load_file(p, nullptr, &a).ok());
  CHECK(!unloaded.replicate(nullptr, &none).ok());
  REQUIRE(a.replicate(nullptr, &b).ok());
  CHECK(b.weight_bytes() == a.weight_bytes());
  CHECK(b.arena_bytes() == a.arena_bytes());
  CHECK(b.input_data(0) != a.input_data(0));
  const size_t n = a.input_shape(0)[1] * size_t(a.input_shape(0)[2]) * 3;
  // Reference: A alone on input X; then A on Y and B on X at the same time.
  Prng rng(11);
  std::vector<float> x(n), y(n);
  for (size_t i = 0; i < n; ++i) { x[i] = float(rng.uniform()); y[i] = float(rng.uniform()); }
  std::copy(x.begin(), x.end(), a.input_data(0));
  REQUIRE(a.forward().ok());
  std::vector<std::vector<float>> ref;
  for (int o = 0; o < a.output_count(); ++o) ref.emplace_back(a.output_data(o), a.output_data(o) + a.output_size(o));
  std::copy(y.begin(), y.end(), a.input_data(0));
  std::copy(x.begin(), x.end(), b.input_data(0));
  uint64_t allocs = 0;
  Status sa, sb;
  {
    mtc_test::AllocCounter count;
    std::thread t([&] { sa = a.forward(); });
    sb = b.forward();
    t.join();
    allocs = count.count();
  }
  REQUIRE(sa.ok());
  REQUIRE(sb.ok());
  CHECK(allocs <= 1);  // std::thread's own state; forward() itself allocates nothing
  for (int o = 0; o < b.output_count(); ++o)
    CHECK_MESSAGE(std::memcmp(b.output_data(o), ref[size_t(o)].data(), ref[size_t(o)].size() * sizeof(float)) == 0,
                  b.output_name(o));
  bool a_differs = false;  // and A really computed Y (not X): the arenas are separate
  for (int o = 0; o < a.output_count(); ++o)
    a_differs |= std::memcmp(a.output_data(o), ref[size_t(o)].data(), ref[size_t(o)].size() * sizeof(float)) != 0;
  CHECK(a_differs);
}

}  // TEST_SUITE
