// nn/embedded.h — nets linked into the binary as const arrays (`make EMBED=1`).
//
// `weights_tool emit-c FILE -o X.c --symbol S` writes the .mtcnet bytes as a 64-byte aligned
// const array `S` plus `S_size`; mk/nn.mk generates a table (embedded_nets.c) naming each net
// and its array:
//   const struct mtc_embedded_net mtc_embedded_nets[] = {{"blazepose-full", S, S_size}, ...};
//   const int mtc_embedded_net_count = N;
// The table also holds non-net files under their file name (the body model, "body.mtcmodel").
// In builds with MTC_EMBED=1 find_embedded_net() searches that table; otherwise there is none and
// it always returns nullptr, so callers fall back to files.
#pragma once
#include <cstddef>
#include <string>

extern "C" {
struct mtc_embedded_net {
  const char* name;            // net name, e.g. "blazepose-full"
  const unsigned char* data;   // 64-byte aligned .mtcnet bytes
  const unsigned long* size;   // byte count
};
}

namespace mtc {
namespace nn {

// A models folder spelled kEmbeddedDir ("embedded:") means "the files linked into this build":
// Net::load_file("embedded:/blazepose-full.mtcnet") and the capture pipeline's body model
// ("embedded:/body.mtcmodel") read the linked-in bytes and touch no file. default_models_dir() is
// kEmbeddedDir in a build that links files in (make EMBED=1), else "models".
constexpr const char* kEmbeddedDir = "embedded:";
bool is_embedded_path(const std::string& path);
const char* default_models_dir();
// The linked-in file for an "embedded:" PATH ("embedded:/NAME.mtcnet" finds the net NAME,
// "embedded:/body.mtcmodel" the entry named "body.mtcmodel"); nullptr when not linked in.
const mtc_embedded_net* find_embedded_file(const std::string& path);
// "blazepose-full, facemesh, ..." or "none" (for messages).
std::string embedded_names();

// nullptr when NAME is not linked in.
const mtc_embedded_net* find_embedded_net(const std::string& name);
// Number of embedded nets and the I-th of them (for listings).
int embedded_net_count();
const mtc_embedded_net* embedded_net(int i);

}  // namespace nn
}  // namespace mtc
