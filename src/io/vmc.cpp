// io/vmc.cpp — see vmc.h.
#include "io/vmc.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace mtc {
namespace io {

void OscWriter::str(const char* s) {
  const size_t n = std::strlen(s);
  out_->insert(out_->end(), reinterpret_cast<const uint8_t*>(s), reinterpret_cast<const uint8_t*>(s) + n);
  out_->push_back(0);
  while (out_->size() % 4) out_->push_back(0);
}

void OscWriter::i32(int32_t v) {
  const uint32_t u = uint32_t(v);
  for (int k = 3; k >= 0; --k) out_->push_back(uint8_t(u >> (8 * k)));
}

void OscWriter::f32(float v) {
  uint32_t u;
  std::memcpy(&u, &v, 4);
  i32(int32_t(u));
}

void OscWriter::begin(const char* address, const char* types) {
  str(address);
  str(types);
}

namespace {

// Appends one message to OUT (inside a bundle: its int32 size first); records its end.
struct FrameEncoder {
  std::vector<uint8_t>* out;
  std::vector<size_t>* ends;
  bool bundled;
  size_t size_at = 0;
  void start() {
    if (bundled) {
      size_at = out->size();
      OscWriter(out).i32(0);  // size, patched in end()
    }
  }
  void end() {
    if (bundled) {
      const uint32_t n = uint32_t(out->size() - size_at - 4);
      for (int k = 0; k < 4; ++k) (*out)[size_at + size_t(k)] = uint8_t(n >> (8 * (3 - k)));
    }
    if (ends) ends->push_back(out->size());
  }
};

}  // namespace

void VmcSender::encode(const VmcFrame& f, bool bundled, std::vector<uint8_t>* out, std::vector<size_t>* ends) {
  out->clear();
  if (ends) ends->clear();
  OscWriter w(out);
  if (bundled) {
    w.str("#bundle");
    w.i32(0);
    w.i32(1);  // time tag 1: immediately
  }
  FrameEncoder e{out, ends, bundled};
  e.start();
  w.begin("/VMC/Ext/OK", ",i");
  w.i32(1);
  e.end();
  e.start();
  w.begin("/VMC/Ext/T", ",f");
  w.f32(float(f.time));
  e.end();
  e.start();
  w.begin("/VMC/Ext/Root/Pos", ",sfffffff");
  w.str("root");
  for (int k = 0; k < 3; ++k) w.f32(f.root_p[k]);
  for (int k = 0; k < 4; ++k) w.f32(f.root_q[k]);
  e.end();
  for (int b = 0; b < f.bone_count; ++b) {
    e.start();
    w.begin("/VMC/Ext/Bone/Pos", ",sfffffff");
    w.str(f.bones[b].name);
    for (int k = 0; k < 3; ++k) w.f32(f.bones[b].p[k]);
    for (int k = 0; k < 4; ++k) w.f32(f.bones[b].q[k]);
    e.end();
  }
  for (int b = 0; b < f.blend_count; ++b) {
    e.start();
    w.begin("/VMC/Ext/Blend/Val", ",sf");
    w.str(f.blend_names[b]);
    w.f32(f.blend_values[b]);
    e.end();
  }
  e.start();
  w.begin("/VMC/Ext/Blend/Apply", ",");
  e.end();
}

VmcSender::~VmcSender() { close(); }

Status VmcSender::open(const std::string& target, bool bundled, int max_bones, int max_blends) {
  close();
  label_ = "--vmc " + target;
  const size_t colon = target.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 >= target.size())
    return Status::Error(label_ + ": expected HOST:PORT (e.g. 127.0.0.1:39539)");
  const std::string host = target.substr(0, colon), port_s = target.substr(colon + 1);
  char* end = nullptr;
  const long port = std::strtol(port_s.c_str(), &end, 10);
  if (*end != 0 || port < 1 || port > 65535) return Status::Error(label_ + ": port must be 1..65535");
  addrinfo hints;
  std::memset(&hints, 0, sizeof hints);
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  const int gai = getaddrinfo(host.c_str(), port_s.c_str(), &hints, &res);
  if (gai != 0 || !res) return Status::Errorf("%s: cannot resolve %s: %s", label_.c_str(), host.c_str(), gai_strerror(gai));
  static_assert(sizeof(sockaddr_in) <= sizeof(addr_), "sockaddr_in fits");
  std::memcpy(addr_, res->ai_addr, sizeof(sockaddr_in));
  freeaddrinfo(res);
  fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) return Status::Errorf("%s: socket: %s", label_.c_str(), std::strerror(errno));
  bundled_ = bundled;
  // Worst case per message: address 20 + tags 12 + name 32 + 7 floats 28 + size 4.
  buf_.reserve(size_t(96) * size_t(max_bones + max_blends + 8) + 64);
  ends_.reserve(size_t(max_bones + max_blends + 8));
  return Status::Ok();
}

Status VmcSender::send_frame(const VmcFrame& f) {
  if (fd_ < 0) return Status::Error("VMC sender: not open");
  encode(f, bundled_, &buf_, &ends_);
  size_t start = 0;
  const size_t n = bundled_ ? 1 : ends_.size();
  for (size_t m = 0; m < n; ++m) {
    const size_t stop = bundled_ ? buf_.size() : ends_[m];
    const ssize_t s = ::sendto(fd_, buf_.data() + start, stop - start, 0, reinterpret_cast<const sockaddr*>(addr_),
                               sizeof(sockaddr_in));
    // A receiver that is not (yet) listening makes localhost UDP report ECONNREFUSED on a later
    // send: that is not an error of ours, the stream goes on.
    if (s < 0 && errno != ECONNREFUSED) return Status::Errorf("%s: send: %s", label_.c_str(), std::strerror(errno));
    ++datagrams_;
    start = stop;
  }
  return Status::Ok();
}

void VmcSender::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

}  // namespace io
}  // namespace mtc
