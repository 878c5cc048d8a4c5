// The torch plugin's module, opened when dvs first trains a network (plugins.hpp).
#include <dlfcn.h>

#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>

#include "plugins.hpp"

#if DVS_TORCH_ENABLED
#include "dvs_torch/torch_net.hpp"
#endif

namespace dvs::app {

#if DVS_TORCH_ENABLED
namespace {

// trainNet from the first of the module's places that opens, or the reasons none did. The
// module stays open for the life of the process.
torchnet::TrainNet openTorchModule() {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  std::string why;
  // an installed dvs's own first (the build tree may still be there), then the build's
  for (const fs::path& p : {exe.parent_path() / DVS_TORCH_MODULE_INSTALLED, fs::path(DVS_TORCH_MODULE_BUILT)}) {
    if (!fs::exists(p, ec)) {
      why += "\n  " + p.lexically_normal().string() + ": no such file";
      continue;
    }
    void* h = dlopen(p.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      why += "\n  " + p.lexically_normal().string() + ": " + dlerror();
      continue;
    }
    using Entry = torchnet::TrainNet (*)();
    if (const auto entry = reinterpret_cast<Entry>(dlsym(h, "dvs_torch_train_net"))) return entry();
    why += "\n  " + p.lexically_normal().string() + ": no entry point dvs_torch_train_net";
  }
  throw std::runtime_error("the neural networks need the torch plugin's module, which could not be opened:" + why);
}

}  // namespace
#endif

PixelNet trainNetWithTorch(const Dataset& d, const NetOptions& o, NetSummary* summary) {
#if DVS_TORCH_ENABLED
  static std::once_flag once;
  static torchnet::TrainNet train = nullptr;
  std::call_once(once, [] { train = openTorchModule(); });
  return train(d, o, summary);
#else
  (void)d, (void)o, (void)summary;
  throw std::runtime_error("this dvs was built without libtorch: the neural networks are not available");
#endif
}

}  // namespace dvs::app
