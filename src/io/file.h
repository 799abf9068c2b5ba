// io/file.h — checked file access shared by every reader and writer of io/.
//
// OutFile: a write handle whose every error is reported, not lost. Each write checks the short
// count and errno; ENOSPC and EDQUOT become "disk full", so a writer on a full disk stops with a
// clear Status and never reports success for a truncated file. flush() pushes stdio buffers to
// the kernel (params.jsonl calls it after every line, so a killed run leaves whole lines).
// Writers that must never leave a half-written file use open_atomic(): the bytes go to
// PATH.tmp and commit() renames it over PATH; a failed or abandoned write removes PATH.tmp.
//
// read_file(): reads a whole file into a buffer, refusing files over MAX_BYTES before
// allocating (the cap is the caller's documented limit).
#pragma once
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "core/status.h"

namespace mtc {
namespace io {

class OutFile {
 public:
  OutFile() = default;
  ~OutFile();  // closes; an uncommitted atomic file is removed
  OutFile(const OutFile&) = delete;
  OutFile& operator=(const OutFile&) = delete;

  // Creates or truncates PATH.
  Status open(const std::string& path);
  // Writes to PATH.tmp; commit() renames it to PATH.
  Status open_atomic(const std::string& path);
  Status write(const void* data, size_t n);
  Status write(const std::string& s) { return write(s.data(), s.size()); }
  // Writes at absolute offset OFF and returns to the end (AVI header fix-ups).
  Status write_at(uint64_t off, const void* data, size_t n);
  Status flush();
  uint64_t position() const { return pos_; }
  // Drops everything after byte OFF (the stdio buffer included) so a record-per-flush writer
  // whose write or flush failed halfway (disk full) leaves only whole records. The handle stays
  // failed: later writes are refused, close() reports the error.
  Status truncate_to(uint64_t off);
  // Flushes, closes (and renames an atomic file). Errors from the kernel on close are reported.
  Status close();
  Status commit() { return close(); }
  bool is_open() const { return f_ != nullptr; }
  const std::string& path() const { return path_; }

 private:
  Status fail(const char* what);
  std::FILE* f_ = nullptr;
  std::string path_;      // the final name
  std::string tmp_path_;  // non-empty for atomic files
  uint64_t pos_ = 0;
  bool failed_ = false;
};

// Message for errno E after WHAT on PATH: "PATH: disk full while writing" for ENOSPC/EDQUOT.
std::string io_error_message(const std::string& path, const char* what, int e);

// Reads all of PATH into *out; refuses files larger than MAX_BYTES (message names the cap).
Status read_file(const std::string& path, uint64_t max_bytes, std::vector<uint8_t>* out);

// Writes BYTES to PATH atomically (PATH.tmp then rename).
Status write_file_atomic(const std::string& path, const void* bytes, size_t n);

}  // namespace io
}  // namespace mtc
