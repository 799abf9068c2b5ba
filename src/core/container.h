// core/container.h — the one binary file layout of mtc (.mtcnet networks, .mtcmodel body models).
//
// ===================================== FILE FORMAT (version 1) =====================================
// All integers little-endian. Offsets are from the start of the file. Sizes in bytes.
//
//   header (64 bytes)
//     0   char[4]  magic            "MTCF"
//     4   u32      version          1 (readers refuse any version newer than theirs)
//     8   u32      byte_order_mark  0x01020304 as written by a little-endian writer; a reader that
//                                   sees 0x04030201 has a big-endian file and refuses it
//     12  char[4]  kind             what the file holds: "NET\0" (.mtcnet), "BODY" (.mtcmodel), ...
//     16  u64      file_size        total size of the file; a shorter file is truncated
//     24  u32      tensor_count     number of entries in the tensor table (<= kMaxTensors)
//     28  u32      metadata_size    bytes of the metadata text (<= kMaxMetadata)
//     32  u64      table_offset     start of the tensor table (= 64)
//     40  u64      metadata_offset  start of the metadata text (right after the table)
//     48  u64      data_offset      start of tensor data, a multiple of 64
//     56  u32      checksum         CRC-32 (core/crc32.h) of bytes [64, file_size)
//     60  u32      reserved         0
//
//   tensor table: tensor_count entries, each
//     u16 name_length (1..kMaxName), name bytes (UTF-8, no NUL), u8 dtype (DType below),
//     u8 rank (0..kMaxRank), u32 dims[rank], u64 offset (relative to data_offset, multiple of 64),
//     u64 byte_size (== product(dims) * dtype size; checked with overflow detection)
//     Names are unique.
//
//   metadata: metadata_size bytes of UTF-8 text, by convention "key=value" lines; the writer of
//     each kind documents its keys (e.g. the network graph of .mtcnet lives here).
//
//   data: each tensor's bytes at data_offset + offset, 64-byte aligned, zero padding between.
// ====================================================================================================
//
// The reader keeps the whole file in one 64-byte aligned buffer (or borrows caller memory for
// weights linked into the binary) and hands out pointers into it; nothing is copied per tensor.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"

namespace mtc {

enum class DType : uint8_t { F32 = 1, F16 = 2, I32 = 3, U8 = 4, F64 = 5, I16 = 6, U16 = 7, U32 = 8, I64 = 9 };
size_t dtype_size(DType t);     // 0 for an unknown code
const char* dtype_name(DType t);  // "f32", "f16", ... or "?"

constexpr uint32_t kContainerVersion = 1;
constexpr uint32_t kMaxTensors = 1u << 20;
constexpr uint32_t kMaxMetadata = 64u << 20;
constexpr uint32_t kMaxName = 1024;
constexpr uint32_t kMaxRank = 8;
constexpr uint64_t kMaxContainerBytes = 4ull << 30;  // refuse files over 4 GiB before reading

struct TensorView {
  std::string name;
  DType dtype = DType::F32;
  std::vector<int64_t> shape;
  const uint8_t* data = nullptr;  // 64-byte aligned, inside the container's buffer
  uint64_t byte_size = 0;
  int64_t element_count() const;
  std::string shape_string() const;  // "[2,3]"
};

std::string shape_to_string(const std::vector<int64_t>& shape);

// Opens PATH for reading only when it is a regular file: O_NONBLOCK, so a FIFO does not block
// the open, then fstat; a folder, FIFO, socket or device is refused by name ("PATH: is a folder,
// not a file"). *SIZE: its size in bytes. The caller closes *OUT.
Status open_regular_file(const std::string& path, std::FILE** out, uint64_t* size);

class Container {
 public:
  // Reads and validates PATH (magic, version, byte order, bounds, checksum). The label used in
  // every later message is the path.
  static Status open_file(const std::string& path, Container* out);
  // Validates caller memory without copying (the bytes must outlive the Container and be 64-byte
  // aligned, e.g. weights emitted as a C array). LABEL names it in messages.
  static Status open_memory(const void* data, size_t size, const std::string& label, Container* out);

  const std::string& label() const { return label_; }
  const char* kind() const { return kind_; }  // 4 chars + NUL
  uint32_t version() const { return version_; }
  const std::string& metadata() const { return metadata_; }
  const std::vector<TensorView>& tensors() const { return tensors_; }

  // nullptr when absent.
  const TensorView* find(const std::string& name) const;
  // Looks up NAME and checks dtype and shape; a -1 in EXPECTED matches any extent. Error text:
  // "<label>: tensor 'NAME' has shape [..], expected [..]" (or the dtype equivalent, or "missing").
  Status get(const std::string& name, DType dtype, const std::vector<int64_t>& expected,
             const TensorView** out) const;
  // Checks the kind tag ("NET\0", "BODY").
  Status expect_kind(const char kind4[4]) const;

 private:
  Status parse(const uint8_t* bytes, size_t size);
  std::string label_;
  char kind_[5] = {0, 0, 0, 0, 0};
  uint32_t version_ = 0;
  std::string metadata_;
  std::vector<TensorView> tensors_;
  std::shared_ptr<uint8_t> owned_;  // the file's bytes when read from disk
};

// Builds a container in memory and writes it. Tensors are written in the order added, so the
// output is byte-identical for identical inputs (deterministic builds).
class ContainerWriter {
 public:
  explicit ContainerWriter(const char kind4[4]);
  Status add(const std::string& name, DType dtype, const std::vector<int64_t>& shape,
             const void* data, size_t byte_size);
  void set_metadata(std::string text) { metadata_ = std::move(text); }
  std::vector<uint8_t> serialize() const;
  // Writes to PATH.tmp then renames, so a reader never sees a half-written file.
  Status write_file(const std::string& path) const;

 private:
  struct Entry {
    std::string name;
    DType dtype;
    std::vector<int64_t> shape;
    std::vector<uint8_t> bytes;
  };
  char kind_[4];
  std::string metadata_;
  std::vector<Entry> entries_;
};

}  // namespace mtc
