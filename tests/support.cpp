#include "support.h"

#include <doctest/doctest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

namespace mtc_test {

std::string repo_path(const std::string& rel) {
  const char* root = std::getenv("MTC_ROOT");
  return std::string(root && *root ? root : ".") + "/" + rel;
}

TmpDir::TmpDir() {
  char tmpl[] = "/tmp/mtc_test_XXXXXX";
  const char* p = mkdtemp(tmpl);
  REQUIRE(p != nullptr);
  path = p;
}
TmpDir::~TmpDir() { run_sh("rm -rf '" + path + "'"); }

std::string bin_dir() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return repo_path("build");
  const std::string s(buf, size_t(n));
  return s.substr(0, s.rfind('/'));
}
std::string mtc_bin() {
  const std::string p = bin_dir() + "/mtc";
  if (!file_exists(p)) FAIL_CHECK(p << " is missing: `make test` builds it (TEST_PREREQS)");
  return p;
}

bool file_exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string run_sh(const std::string& cmd, int* rc) {
  std::string out;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) {
    if (rc) *rc = -1;
    return out;
  }
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = ::pclose(p);
  if (rc) *rc = WIFEXITED(st) ? WEXITSTATUS(st) : WIFSIGNALED(st) ? 128 + WTERMSIG(st) : -1;
  return out;
}

std::string asset_path(const std::string& member) {
  const std::string cmd = "bash '" + repo_path("tools/assets.sh") + "' file '" + member + "' 2>&1";
  std::string out;
  if (FILE* p = ::popen(cmd.c_str(), "r")) {
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    ::pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  const size_t nl = out.rfind('\n');
  const std::string last = nl == std::string::npos ? out : out.substr(nl + 1);
  if (!file_exists(last)) {
    FAIL_CHECK("test asset '" << member << "' is missing: tools/assets.sh said: " << out);
    return "";
  }
  return last;
}

std::string model_path(const std::string& name) {
  const std::string p = repo_path("models/" + name);
  if (!file_exists(p)) {
    FAIL_CHECK("model file " << p << " is missing: run `make models`");
    return "";
  }
  return p;
}

}  // namespace mtc_test
