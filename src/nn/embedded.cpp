#include "nn/embedded.h"

#if defined(MTC_EMBED) && MTC_EMBED
extern "C" {
// Weak, so a program that links libmtc.a without the generated table (tests, weights_tool in an
// EMBED=1 build) still links and simply sees no embedded nets.
extern const struct mtc_embedded_net mtc_embedded_nets[] __attribute__((weak));
extern const int mtc_embedded_net_count __attribute__((weak));
}
#endif

namespace mtc {
namespace nn {

int embedded_net_count() {
#if defined(MTC_EMBED) && MTC_EMBED
  return &mtc_embedded_net_count ? mtc_embedded_net_count : 0;
#else
  return 0;
#endif
}

const mtc_embedded_net* embedded_net(int i) {
#if defined(MTC_EMBED) && MTC_EMBED
  if (i >= 0 && i < mtc_embedded_net_count) return &mtc_embedded_nets[i];
#else
  (void)i;
#endif
  return nullptr;
}

const mtc_embedded_net* find_embedded_net(const std::string& name) {
  for (int i = 0; i < embedded_net_count(); ++i)
    if (name == embedded_net(i)->name) return embedded_net(i);
  return nullptr;
}

bool is_embedded_path(const std::string& path) { return path.compare(0, 9, kEmbeddedDir) == 0; }

const char* default_models_dir() { return embedded_net_count() > 0 ? kEmbeddedDir : "models"; }

const mtc_embedded_net* find_embedded_file(const std::string& path) {
  if (!is_embedded_path(path)) return nullptr;
  std::string name = path.substr(9);
  while (!name.empty() && name[0] == '/') name.erase(0, 1);
  if (const mtc_embedded_net* e = find_embedded_net(name)) return e;
  const std::string ext = ".mtcnet";
  if (name.size() > ext.size() && name.compare(name.size() - ext.size(), ext.size(), ext) == 0)
    return find_embedded_net(name.substr(0, name.size() - ext.size()));
  return nullptr;
}

std::string embedded_names() {
  std::string s;
  for (int i = 0; i < embedded_net_count(); ++i) s += std::string(i ? ", " : "") + embedded_net(i)->name;
  return s.empty() ? "none" : s;
}

}  // namespace nn
}  // namespace mtc
