// fuzz/fuzz_tfjs.cpp — libFuzzer target: the TFJS model.json reader of `weights_tool convert`
// (nn::convert_tfjs: JSON, weightsManifest, shard reading and float16 dequantisation, the node
// walk with constant folding, SAME padding, fusion, the .mtcnet writer), and the written net is
// loaded back with nn::Net::load_file. Seeds in fuzz/corpus/tfjs/: real model.json files of the
// pinned TFJS package. The input is written as DIR/model.json; DIR holds symlinks to the
// package's .bin shards of at most 2 MB (found with `bash tools/assets.sh models-dir`, run from the repository
// root as `make fuzz` does) so a real manifest finds its real weights.
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "nn/net.h"
#include "nn/tfjs_import.h"

namespace {
std::string g_dir;
void remove_dir() { std::system(("rm -rf '" + g_dir + "'").c_str()); }
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // tmpfs when there is one: every run writes the json and (when it converts) the .mtcnet
  struct stat sb;
  char tmpl[64];
  std::snprintf(tmpl, sizeof tmpl, "%s/mtc_fuzz_tfjs_XXXXXX", ::stat("/dev/shm", &sb) == 0 ? "/dev/shm" : "/tmp");
  if (!mkdtemp(tmpl)) std::abort();
  g_dir = tmpl;
  std::atexit(remove_dir);
  std::string models;
  if (FILE* p = popen("bash tools/assets.sh models-dir 2>/dev/null", "r")) {
    char line[4096];
    if (std::fgets(line, sizeof line, p)) models = line;
    pclose(p);
  }
  while (!models.empty() && (models.back() == '\n' || models.back() == '\r')) models.pop_back();
  int linked = 0;
  if (DIR* d = models.empty() ? nullptr : opendir(models.c_str())) {
    while (dirent* e = readdir(d)) {
      const std::string n = e->d_name;
      // shards up to 2 MB only (antispoof's is 0.85 MB): a mutated manifest naming a 27 MB
      // shard would spend each run copying weights instead of exploring the parser
      const std::string full = models + "/" + n;
      if (n.size() > 4 && n.compare(n.size() - 4, 4, ".bin") == 0 && ::stat(full.c_str(), &sb) == 0 &&
          sb.st_size <= (2 << 20))
        linked += symlink(full.c_str(), (g_dir + "/" + n).c_str()) == 0;
    }
    closedir(d);
  }
  std::fprintf(stderr, "fuzz_tfjs: work dir %s, %d shards linked from '%s'\n", g_dir.c_str(), linked, models.c_str());
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string json = g_dir + "/model.json", out = g_dir + "/out.mtcnet";
  FILE* f = std::fopen(json.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  std::remove(out.c_str());
  if (mtc::nn::convert_tfjs(json, true, out, nullptr).ok()) {
    mtc::nn::Net net;
    // what the converter wrote must load (a converter bug otherwise)
    const mtc::Status s = mtc::nn::Net::load_file(out, nullptr, &net);
    if (!s.ok()) {
      std::fprintf(stderr, "converted net does not load: %s\n", s.message().c_str());
      std::abort();
    }
  }
  return 0;
}
