// io/vmc.h — the VMC protocol (Virtual Motion Capture, protocol.vmc.info): OSC 1.0 messages over
// UDP, as live avatar apps (VSeeFace, VNyan, VMagicMirror, Warudo, EVMC4U, VMC4UE) receive them.
//
// OSC encoding (written here, no OSC library): a message is the address string, the type-tag
// string (",sfff..."), then the arguments; strings are NUL-terminated and padded with NULs to a
// multiple of 4 bytes, int32 and float32 are big-endian. A bundle is "#bundle\0", an 8-byte
// time tag (1 = immediately), then per element its int32 size and the message.
//
// One frame (VmcSender::send_frame), in this order:
//   /VMC/Ext/OK        i 1 (model loaded)
//   /VMC/Ext/T         f seconds (the frame's time)
//   /VMC/Ext/Root/Pos  s "root", f px py pz, f qx qy qz qw
//   /VMC/Ext/Bone/Pos  s name, f px py pz, f qx qy qz qw        per bone (Unity HumanBodyBones)
//   /VMC/Ext/Blend/Val s name, f value                         per blendshape
//   /VMC/Ext/Blend/Apply
// Coordinates are Unity's: left-handed, metres, Y up, the avatar faces +Z; bone poses are local
// (relative to the parent bone, the Hips relative to the root). Units and frames are the
// caller's to convert (capture/outputs.cpp does).
// Bundled (default): the whole frame is one UDP datagram; unbundled: one datagram per message,
// for receivers that reject bundles.
// Memory: open() sizes the buffer; send_frame() allocates nothing.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace mtc {
namespace io {

// Appends OSC 1.0 pieces to a byte buffer (no allocation once the buffer has capacity).
class OscWriter {
 public:
  explicit OscWriter(std::vector<uint8_t>* out) : out_(out) {}
  // Starts a message: address and type tags (e.g. ",sfffffff"); then the arguments in order.
  void begin(const char* address, const char* types);
  void str(const char* s);
  void f32(float v);
  void i32(int32_t v);

 private:
  std::vector<uint8_t>* out_;
};

struct VmcBone {
  const char* name;
  float p[3];
  float q[4];  // x, y, z, w
};

struct VmcFrame {
  double time = 0;
  float root_p[3] = {0, 0, 0};
  float root_q[4] = {0, 0, 0, 1};
  const VmcBone* bones = nullptr;
  int bone_count = 0;
  const char* const* blend_names = nullptr;
  const float* blend_values = nullptr;
  int blend_count = 0;
};

class VmcSender {
 public:
  VmcSender() = default;
  VmcSender(const VmcSender&) = delete;
  VmcSender& operator=(const VmcSender&) = delete;
  ~VmcSender();
  // TARGET is HOST:PORT (IPv4 address or name). MAX_BONES / MAX_BLENDS size the buffers.
  Status open(const std::string& target, bool bundled, int max_bones, int max_blends);
  Status send_frame(const VmcFrame& f);
  void close();
  int64_t datagrams_sent() const { return datagrams_; }
  // The bytes of the last frame (bundled: one bundle; unbundled: the messages back to back).
  const std::vector<uint8_t>& last_bytes() const { return buf_; }
  // Encodes F as send_frame() would, without a socket (tests).
  static void encode(const VmcFrame& f, bool bundled, std::vector<uint8_t>* out, std::vector<size_t>* message_ends);

 private:
  int fd_ = -1;
  bool bundled_ = true;
  std::string label_;
  std::vector<uint8_t> buf_;
  std::vector<size_t> ends_;
  uint8_t addr_[16] = {};  // sockaddr_in
  int64_t datagrams_ = 0;
};

}  // namespace io
}  // namespace mtc
