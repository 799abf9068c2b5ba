#include "core/container.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "core/checked.h"
#include "core/crc32.h"

namespace mtc {

size_t dtype_size(DType t) {
  switch (t) {
    case DType::F32: return 4;
    case DType::F16: return 2;
    case DType::I32: return 4;
    case DType::U8: return 1;
    case DType::F64: return 8;
    case DType::I16: return 2;
    case DType::U16: return 2;
    case DType::U32: return 4;
    case DType::I64: return 8;
  }
  return 0;
}

const char* dtype_name(DType t) {
  switch (t) {
    case DType::F32: return "f32";
    case DType::F16: return "f16";
    case DType::I32: return "i32";
    case DType::U8: return "u8";
    case DType::F64: return "f64";
    case DType::I16: return "i16";
    case DType::U16: return "u16";
    case DType::U32: return "u32";
    case DType::I64: return "i64";
  }
  return "?";
}

std::string shape_to_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ",";
    s += std::to_string(shape[i]);
  }
  return s + "]";
}

int64_t TensorView::element_count() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}
std::string TensorView::shape_string() const { return shape_to_string(shape); }

namespace {

constexpr size_t kHeaderSize = 64;
constexpr uint32_t kBom = 0x01020304u;

uint32_t rd32(const uint8_t* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
uint64_t rd64(const uint8_t* p) { return uint64_t(rd32(p)) | uint64_t(rd32(p + 4)) << 32; }
uint16_t rd16(const uint8_t* p) { return uint16_t(p[0] | p[1] << 8); }

void wr16(std::vector<uint8_t>& v, uint16_t x) {
  v.push_back(uint8_t(x));
  v.push_back(uint8_t(x >> 8));
}
void wr32(std::vector<uint8_t>& v, uint32_t x) {
  for (int i = 0; i < 4; ++i) v.push_back(uint8_t(x >> (8 * i)));
}
void wr64(std::vector<uint8_t>& v, uint64_t x) {
  for (int i = 0; i < 8; ++i) v.push_back(uint8_t(x >> (8 * i)));
}
void put32(uint8_t* p, uint32_t x) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(x >> (8 * i));
}
void put64(uint8_t* p, uint64_t x) {
  for (int i = 0; i < 8; ++i) p[i] = uint8_t(x >> (8 * i));
}

// Bounds-checked cursor over the tensor table.
struct Cursor {
  const uint8_t* p;
  size_t left;
  bool take(size_t n, const uint8_t** out) {
    if (n > left) return false;
    *out = p;
    p += n;
    left -= n;
    return true;
  }
};

}  // namespace

Status open_regular_file(const std::string& path, std::FILE** out, uint64_t* size) {
  *out = nullptr;
  errno = 0;
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return Status::Errorf("%s: cannot open: %s", path.c_str(), std::strerror(errno));
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    const int e = errno;
    ::close(fd);
    return Status::Errorf("%s: cannot stat: %s", path.c_str(), std::strerror(e));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    const char* what = S_ISDIR(st.st_mode) ? "a folder" : S_ISFIFO(st.st_mode) ? "a FIFO (named pipe)"
                       : S_ISSOCK(st.st_mode) ? "a socket" : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device"
                       : "not a regular file";
    return Status::Errorf("%s: is %s, not a regular file", path.c_str(), what);
  }
  const int fl = ::fcntl(fd, F_GETFL);
  if (fl >= 0) (void)::fcntl(fd, F_SETFL, fl & ~O_NONBLOCK);
  std::FILE* f = ::fdopen(fd, "rb");
  if (!f) {
    const int e = errno;
    ::close(fd);
    return Status::Errorf("%s: cannot open: %s", path.c_str(), std::strerror(e));
  }
  *out = f;
  *size = uint64_t(st.st_size);
  return Status::Ok();
}

Status Container::open_file(const std::string& path, Container* out) {
  FILE* f = nullptr;
  uint64_t size = 0;
  MTC_TRY(open_regular_file(path, &f, &size));
  if (size > kMaxContainerBytes) {
    std::fclose(f);
    return Status::Errorf("%s: file is %llu bytes, over the %llu-byte limit", path.c_str(),
                          (unsigned long long)size, (unsigned long long)kMaxContainerBytes);
  }
  if (size < kHeaderSize) {
    std::fclose(f);
    return Status::Errorf("%s: truncated: %llu bytes, a container header alone is 64", path.c_str(),
                          (unsigned long long)size);
  }
  void* mem = std::aligned_alloc(64, size_t((size + 63) & ~uint64_t(63)));
  if (!mem) {
    std::fclose(f);
    return Status::Errorf("%s: out of memory for %llu bytes", path.c_str(), (unsigned long long)size);
  }
  std::shared_ptr<uint8_t> buf(static_cast<uint8_t*>(mem), [](uint8_t* p) { std::free(p); });
  const size_t got = std::fread(buf.get(), 1, size_t(size), f);
  std::fclose(f);
  if (got != size) return Status::Errorf("%s: short read (%zu of %llu bytes)", path.c_str(), got, (unsigned long long)size);
  Container c;
  c.label_ = path;
  c.owned_ = buf;
  MTC_TRY(c.parse(buf.get(), size_t(size)));
  *out = std::move(c);
  return Status::Ok();
}

Status Container::open_memory(const void* data, size_t size, const std::string& label, Container* out) {
  if (reinterpret_cast<uintptr_t>(data) % 64 != 0)
    return Status::Errorf("%s: container memory is not 64-byte aligned", label.c_str());
  Container c;
  c.label_ = label;
  MTC_TRY(c.parse(static_cast<const uint8_t*>(data), size));
  *out = std::move(c);
  return Status::Ok();
}

Status Container::parse(const uint8_t* b, size_t size) {
  const char* L = label_.c_str();
  if (size < kHeaderSize) return Status::Errorf("%s: truncated: %zu bytes, a container header alone is 64", L, size);
  if (std::memcmp(b, "MTCF", 4) != 0) return Status::Errorf("%s: not an mtc container (bad magic)", L);
  version_ = rd32(b + 4);
  const uint32_t bom = rd32(b + 8);
  if (bom == 0x04030201u) return Status::Errorf("%s: big-endian container; only little-endian files are supported", L);
  if (bom != kBom) return Status::Errorf("%s: bad byte-order mark 0x%08x", L, bom);
  if (version_ == 0 || version_ > kContainerVersion)
    return Status::Errorf("%s: container version %u, this mtc reads versions up to %u (rebuild it with this weights_tool)",
                          L, version_, kContainerVersion);
  std::memcpy(kind_, b + 12, 4);
  const uint64_t file_size = rd64(b + 16);
  const uint32_t count = rd32(b + 24);
  const uint32_t meta_size = rd32(b + 28);
  const uint64_t table_off = rd64(b + 32);
  const uint64_t meta_off = rd64(b + 40);
  const uint64_t data_off = rd64(b + 48);
  const uint32_t checksum = rd32(b + 56);
  if (file_size != size)
    return Status::Errorf("%s: %s: header says %llu bytes, have %zu", L, file_size > size ? "truncated" : "trailing bytes",
                          (unsigned long long)file_size, size);
  if (count > kMaxTensors) return Status::Errorf("%s: %u tensors, over the limit of %u", L, count, kMaxTensors);
  if (meta_size > kMaxMetadata) return Status::Errorf("%s: metadata of %u bytes, over the limit", L, meta_size);
  uint64_t meta_end;
  if (table_off != kHeaderSize || meta_off < table_off || !checked_add(meta_off, meta_size, &meta_end) ||
      meta_end > data_off || data_off % 64 != 0 || data_off > size)
    return Status::Errorf("%s: corrupt header (section offsets out of order or out of bounds)", L);
  const uint32_t crc = crc32(b + kHeaderSize, size - kHeaderSize);
  if (crc != checksum) return Status::Errorf("%s: checksum mismatch (file corrupt): stored 0x%08x, computed 0x%08x", L, checksum, crc);

  metadata_.assign(reinterpret_cast<const char*>(b + meta_off), meta_size);
  tensors_.clear();
  tensors_.reserve(count);
  Cursor cur{b + table_off, size_t(meta_off - table_off)};
  const uint64_t data_size = size - data_off;
  for (uint32_t i = 0; i < count; ++i) {
    const uint8_t* p;
    if (!cur.take(2, &p)) return Status::Errorf("%s: tensor table truncated at entry %u", L, i);
    const uint16_t nlen = rd16(p);
    if (nlen == 0 || nlen > kMaxName) return Status::Errorf("%s: tensor %u has a bad name length %u", L, i, nlen);
    if (!cur.take(nlen, &p)) return Status::Errorf("%s: tensor table truncated at entry %u", L, i);
    TensorView t;
    t.name.assign(reinterpret_cast<const char*>(p), nlen);
    if (!cur.take(2, &p)) return Status::Errorf("%s: tensor table truncated at '%s'", L, t.name.c_str());
    t.dtype = DType(p[0]);
    const uint8_t rank = p[1];
    const size_t esize = dtype_size(t.dtype);
    if (esize == 0) return Status::Errorf("%s: tensor '%s' has unknown dtype code %u", L, t.name.c_str(), p[0]);
    if (rank > kMaxRank) return Status::Errorf("%s: tensor '%s' has rank %u, over %u", L, t.name.c_str(), rank, kMaxRank);
    uint64_t n = esize;
    for (uint8_t r = 0; r < rank; ++r) {
      if (!cur.take(4, &p)) return Status::Errorf("%s: tensor table truncated at '%s'", L, t.name.c_str());
      const uint32_t d = rd32(p);
      t.shape.push_back(int64_t(d));
      if (!checked_mul(n, d, &n)) return Status::Errorf("%s: tensor '%s' size overflows", L, t.name.c_str());
    }
    if (!cur.take(16, &p)) return Status::Errorf("%s: tensor table truncated at '%s'", L, t.name.c_str());
    const uint64_t off = rd64(p), nbytes = rd64(p + 8);
    uint64_t end;
    if (nbytes != n)
      return Status::Errorf("%s: tensor '%s' %s %s claims %llu bytes, shape needs %llu", L, t.name.c_str(),
                            dtype_name(t.dtype), t.shape_string().c_str(), (unsigned long long)nbytes, (unsigned long long)n);
    if (off % 64 != 0 || !checked_add(off, nbytes, &end) || end > data_size)
      return Status::Errorf("%s: tensor '%s' data [%llu, +%llu) lies outside the file", L, t.name.c_str(),
                            (unsigned long long)off, (unsigned long long)nbytes);
    t.data = b + data_off + off;
    t.byte_size = nbytes;
    for (const TensorView& o : tensors_)
      if (o.name == t.name) return Status::Errorf("%s: tensor name '%s' appears twice", L, t.name.c_str());
    tensors_.push_back(std::move(t));
  }
  return Status::Ok();
}

const TensorView* Container::find(const std::string& name) const {
  for (const TensorView& t : tensors_)
    if (t.name == name) return &t;
  return nullptr;
}

Status Container::get(const std::string& name, DType dtype, const std::vector<int64_t>& expected,
                      const TensorView** out) const {
  const TensorView* t = find(name);
  if (!t) return Status::Errorf("%s: tensor '%s' is missing", label_.c_str(), name.c_str());
  if (t->dtype != dtype)
    return Status::Errorf("%s: tensor '%s' has dtype %s, expected %s", label_.c_str(), name.c_str(),
                          dtype_name(t->dtype), dtype_name(dtype));
  bool match = t->shape.size() == expected.size();
  for (size_t i = 0; match && i < expected.size(); ++i) match = expected[i] < 0 || expected[i] == t->shape[i];
  if (!match)
    return Status::Errorf("%s: tensor '%s' has shape %s, expected %s", label_.c_str(), name.c_str(),
                          t->shape_string().c_str(), shape_to_string(expected).c_str());
  *out = t;
  return Status::Ok();
}

Status Container::expect_kind(const char kind4[4]) const {
  if (std::memcmp(kind_, kind4, 4) != 0) {
    char want[5] = {kind4[0], kind4[1], kind4[2], kind4[3], 0};
    return Status::Errorf("%s: holds a '%s' container, expected '%s'", label_.c_str(), kind_, want);
  }
  return Status::Ok();
}

ContainerWriter::ContainerWriter(const char kind4[4]) { std::memcpy(kind_, kind4, 4); }

Status ContainerWriter::add(const std::string& name, DType dtype, const std::vector<int64_t>& shape,
                            const void* data, size_t byte_size) {
  if (name.empty() || name.size() > kMaxName) return Status::Errorf("tensor name '%s' has a bad length", name.c_str());
  if (shape.size() > kMaxRank) return Status::Errorf("tensor '%s' has rank %zu, over %u", name.c_str(), shape.size(), kMaxRank);
  uint64_t n = dtype_size(dtype);
  for (int64_t d : shape) {
    if (d < 0 || d > 0xFFFFFFFFll || !checked_mul(n, uint64_t(d), &n))
      return Status::Errorf("tensor '%s' has a bad shape %s", name.c_str(), shape_to_string(shape).c_str());
  }
  if (n != byte_size)
    return Status::Errorf("tensor '%s': %zu bytes given, shape %s of %s needs %llu", name.c_str(), byte_size,
                          shape_to_string(shape).c_str(), dtype_name(dtype), (unsigned long long)n);
  for (const Entry& e : entries_)
    if (e.name == name) return Status::Errorf("tensor '%s' added twice", name.c_str());
  Entry e{name, dtype, shape, {}};
  const uint8_t* p = static_cast<const uint8_t*>(data);
  e.bytes.assign(p, p + byte_size);
  entries_.push_back(std::move(e));
  return Status::Ok();
}

std::vector<uint8_t> ContainerWriter::serialize() const {
  std::vector<uint8_t> out(kHeaderSize, 0);
  for (const Entry& e : entries_) {
    wr16(out, uint16_t(e.name.size()));
    out.insert(out.end(), e.name.begin(), e.name.end());
    out.push_back(uint8_t(e.dtype));
    out.push_back(uint8_t(e.shape.size()));
    for (int64_t d : e.shape) wr32(out, uint32_t(d));
    wr64(out, 0);  // offset, patched below
    wr64(out, e.bytes.size());
  }
  const uint64_t meta_off = out.size();
  out.insert(out.end(), metadata_.begin(), metadata_.end());
  while (out.size() % 64) out.push_back(0);
  const uint64_t data_off = out.size();
  // Patch offsets: walk the table again.
  size_t pos = kHeaderSize;
  for (const Entry& e : entries_) {
    while ((out.size() - data_off) % 64) out.push_back(0);
    const uint64_t off = out.size() - data_off;
    pos += 2 + e.name.size() + 2 + 4 * e.shape.size();
    put64(out.data() + pos, off);
    pos += 16;
    out.insert(out.end(), e.bytes.begin(), e.bytes.end());
  }
  std::memcpy(out.data(), "MTCF", 4);
  put32(out.data() + 4, kContainerVersion);
  put32(out.data() + 8, kBom);
  std::memcpy(out.data() + 12, kind_, 4);
  put64(out.data() + 16, out.size());
  put32(out.data() + 24, uint32_t(entries_.size()));
  put32(out.data() + 28, uint32_t(metadata_.size()));
  put64(out.data() + 32, kHeaderSize);
  put64(out.data() + 40, meta_off);
  put64(out.data() + 48, data_off);
  put32(out.data() + 56, crc32(out.data() + kHeaderSize, out.size() - kHeaderSize));
  return out;
}

Status ContainerWriter::write_file(const std::string& path) const {
  const std::vector<uint8_t> bytes = serialize();
  const std::string tmp = path + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return Status::Errorf("%s: cannot create: %s", tmp.c_str(), std::strerror(errno));
  const size_t put = std::fwrite(bytes.data(), 1, bytes.size(), f);
  const bool flushed = std::fflush(f) == 0;
  const bool closed = std::fclose(f) == 0;
  if (put != bytes.size() || !flushed || !closed) {
    std::remove(tmp.c_str());
    return Status::Errorf("%s: write failed (disk full?)", path.c_str());
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return Status::Errorf("%s: cannot rename into place: %s", path.c_str(), std::strerror(errno));
  }
  return Status::Ok();
}

}  // namespace mtc
