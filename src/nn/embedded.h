// nn/embedded.h — nets linked into the binary as const arrays (`make EMBED=1`).
//
// `weights_tool emit-c FILE -o X.c --symbol S` writes the .mtcnet bytes as a 64-byte aligned
// const array `S` plus `S_size`; mk/nn.mk generates a table (embedded_nets.c) naming each net
// and its array:
//   const struct mtc_embedded_net mtc_embedded_nets[] = {{"blazepose-full", S, S_size}, ...};
//   const int mtc_embedded_net_count = N;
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

// nullptr when NAME is not linked in.
const mtc_embedded_net* find_embedded_net(const std::string& name);
// Number of embedded nets and the I-th of them (for listings).
int embedded_net_count();
const mtc_embedded_net* embedded_net(int i);

}  // namespace nn
}  // namespace mtc
