// tests/support.h — helpers shared by the test files.
//  - repo_path("fixtures/x"): a path inside the checkout (MTC_ROOT, set by `make test`, else ".").
//  - asset_path("messi5.jpg"): a fetched, checksum-verified file from tools/assets.sh's cache;
//    fails the current test with the name of the missing asset rather than skipping silently.
//  - run_sh(cmd, &rc): a shell command's output and exit code.
//  - AllocCounter: counts calls to the global operator new while alive (tests/alloc_counter.cpp).
//  - TmpDir: a fresh /tmp/mtc_test_XXXXXX folder, removed with everything in it at scope exit.
//  - bin_dir(), mtc_bin(): the folder of this test binary (build/ or build-san/) and the mtc
//    binary beside it.
#pragma once

// MTC_TEST_ASAN: this build runs under AddressSanitizer (make test-san), whose shadow memory
// makes peak-RSS and address-space measurements meaningless.
#if defined(__SANITIZE_ADDRESS__)
#define MTC_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MTC_TEST_ASAN 1
#endif
#endif
#include <cstdint>
#include <string>

namespace mtc_test {

std::string repo_path(const std::string& rel);
// Returns "" (and records a doctest failure naming the asset) when it cannot be had.
std::string asset_path(const std::string& member);
// The built model file models/NAME (e.g. "blazepose-full.mtcnet"); "" + failure when missing.
std::string model_path(const std::string& name);
bool file_exists(const std::string& path);
// Runs CMD through /bin/sh; returns its stdout and stderr together. *RC (if given): the exit code,
// 128 + the signal number when it was killed, -1 when it could not be started.
std::string run_sh(const std::string& cmd, int* rc = nullptr);

struct TmpDir {
  TmpDir();  // fails the current test when the folder cannot be made
  ~TmpDir();
  TmpDir(const TmpDir&) = delete;
  TmpDir& operator=(const TmpDir&) = delete;
  std::string operator/(const std::string& name) const { return path + "/" + name; }
  std::string path;
};

// The folder of the running test binary; the mtc binary `make test` builds beside it (a failed
// check naming it when it is missing).
std::string bin_dir();
std::string mtc_bin();

class AllocCounter {
 public:
  AllocCounter();
  ~AllocCounter();
  uint64_t count() const;  // operator new calls since construction, on any thread
 private:
  uint64_t start_;
};

}  // namespace mtc_test
