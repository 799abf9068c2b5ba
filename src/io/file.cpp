// io/file.cpp — see file.h.
#include "io/file.h"

#include "core/container.h"

#include <cerrno>
#include <cstring>
#include <stdio_ext.h>
#include <unistd.h>

namespace mtc {
namespace io {

std::string io_error_message(const std::string& path, const char* what, int e) {
  if (e == ENOSPC
#ifdef EDQUOT
      || e == EDQUOT
#endif
  )
    return path + ": disk full while " + what;
  if (e == EFBIG) return path + ": file size limit reached (ulimit -f, RLIMIT_FSIZE) while " + what;
  if (e == 0) return path + ": error while " + what;
  return path + ": " + what + " failed: " + std::strerror(e);
}

OutFile::~OutFile() {
  if (f_) {
    std::fclose(f_);
    f_ = nullptr;
    if (!tmp_path_.empty()) std::remove(tmp_path_.c_str());
  }
}

Status OutFile::open(const std::string& path) {
  if (f_) return Status::Error(path + ": OutFile already open on " + path_);
  path_.assign(path);
  tmp_path_.clear();
  pos_ = 0;
  failed_ = false;
  errno = 0;
  f_ = std::fopen(path.c_str(), "wb");
  if (!f_) return Status::Error(io_error_message(path, "opening for writing", errno));
  return Status::Ok();
}

Status OutFile::open_atomic(const std::string& path) {
  if (f_) return Status::Error(path + ": OutFile already open on " + path_);
  path_.assign(path);  // assign/append reuse the capacity of a reused OutFile (no allocation)
  tmp_path_.assign(path);
  tmp_path_.append(".tmp");
  pos_ = 0;
  failed_ = false;
  errno = 0;
  f_ = std::fopen(tmp_path_.c_str(), "wb");
  if (!f_) return Status::Error(io_error_message(tmp_path_, "opening for writing", errno));
  return Status::Ok();
}

Status OutFile::fail(const char* what) {
  const int e = errno;
  failed_ = true;
  return Status::Error(io_error_message(path_, what, e));
}

Status OutFile::write(const void* data, size_t n) {
  if (!f_) return Status::Error(path_ + ": write on a closed file");
  if (failed_) return Status::Error(path_ + ": write after an earlier error");
  if (n == 0) return Status::Ok();
  errno = 0;
  const size_t w = std::fwrite(data, 1, n, f_);
  if (w != n) return fail("writing");
  pos_ += n;
  return Status::Ok();
}

Status OutFile::truncate_to(uint64_t off) {
  if (!f_) return Status::Error(path_ + ": truncate on a closed file");
  __fpurge(f_);  // the unwritten tail of the stdio buffer must never reach the file later
  failed_ = true;
  if (ftruncate(fileno(f_), off_t(off)) != 0 || std::fseek(f_, long(off), SEEK_SET) != 0)
    return Status::Error(io_error_message(path_, "cutting back to the last whole record", errno));
  pos_ = off;
  return Status::Ok();
}

Status OutFile::write_at(uint64_t off, const void* data, size_t n) {
  if (!f_) return Status::Error(path_ + ": write on a closed file");
  if (failed_) return Status::Error(path_ + ": write after an earlier error");
  errno = 0;
  if (std::fseek(f_, long(off), SEEK_SET) != 0) return fail("seeking");
  if (std::fwrite(data, 1, n, f_) != n) return fail("writing");
  if (std::fseek(f_, 0, SEEK_END) != 0) return fail("seeking");
  return Status::Ok();
}

Status OutFile::flush() {
  if (!f_) return Status::Error(path_ + ": flush on a closed file");
  if (failed_) return Status::Error(path_ + ": flush after an earlier error");
  errno = 0;
  if (std::fflush(f_) != 0) return fail("flushing");
  return Status::Ok();
}

Status OutFile::close() {
  if (!f_) return Status::Error(path_ + ": close on a closed file");
  errno = 0;
  bool bad = failed_;
  int e = 0;
  if (!bad && std::fflush(f_) != 0) {
    bad = true;
    e = errno;
  }
  if (!bad && fsync(fileno(f_)) != 0 && errno != EINVAL && errno != EROFS) {
    bad = true;
    e = errno;
  }
  if (std::fclose(f_) != 0 && !bad) {
    bad = true;
    e = errno;
  }
  f_ = nullptr;
  if (bad) {
    if (!tmp_path_.empty()) std::remove(tmp_path_.c_str());
    failed_ = true;
    return Status::Error(io_error_message(path_, "writing", e));
  }
  if (!tmp_path_.empty()) {
    errno = 0;
    if (std::rename(tmp_path_.c_str(), path_.c_str()) != 0) {
      const int re = errno;
      std::remove(tmp_path_.c_str());
      return Status::Error(io_error_message(path_, "renaming the finished file into place", re));
    }
    tmp_path_.clear();
  }
  return Status::Ok();
}

Status read_file(const std::string& path, uint64_t max_bytes, std::vector<uint8_t>* out) {
  std::FILE* f = nullptr;
  uint64_t usz = 0;
  MTC_TRY(open_regular_file(path, &f, &usz));  // a folder or FIFO is refused, never read or waited on
  const long sz = long(usz);
  if (uint64_t(sz) > max_bytes) {
    std::fclose(f);
    return Status::Errorf("%s: file is %ld bytes, over the limit of %llu bytes", path.c_str(), sz,
                          (unsigned long long)max_bytes);
  }
  std::rewind(f);
  out->resize(size_t(sz));
  const size_t got = sz ? std::fread(out->data(), 1, size_t(sz), f) : 0;
  std::fclose(f);
  if (got != size_t(sz)) return Status::Errorf("%s: short read (%zu of %ld bytes)", path.c_str(), got, sz);
  return Status::Ok();
}

Status write_file_atomic(const std::string& path, const void* bytes, size_t n) {
  OutFile f;
  MTC_TRY(f.open_atomic(path));
  MTC_TRY(f.write(bytes, n));
  return f.commit();
}

}  // namespace io
}  // namespace mtc
