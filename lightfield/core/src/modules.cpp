#include "vlight/lightfield/detail/modules.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace vlight::lightfield::detail {
namespace fs = std::filesystem;

namespace {

std::vector<fs::path> module_dirs() {
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("VLIGHT_MODULE_DIR"); env && *env) dirs.emplace_back(env);
  std::error_code ec;
  // The shared library this code is in (libvlight.so: another project's program, the Python
  // module), whose modules are beside it in vlight/.
  Dl_info self{};
  if (dladdr(reinterpret_cast<void*>(&module_function), &self) && self.dli_fname) {
    const fs::path object = fs::weakly_canonical(self.dli_fname, ec);
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!object.empty() && object != exe) dirs.push_back(object.parent_path() / "vlight");
  }
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) dirs.push_back(exe.parent_path().parent_path() / "lib" / "vlight");
#ifdef VLIGHT_MODULE_BUILD_DIR
  dirs.emplace_back(VLIGHT_MODULE_BUILD_DIR);
#endif
  return dirs;
}

Expected<void*> load(const std::string& name, const std::string& symbol) {
  std::string tried;
  std::error_code ec;
  for (const fs::path& dir : module_dirs()) {
    const fs::path file = dir / name;
    tried += (tried.empty() ? "" : ", ") + dir.string();
    if (!fs::is_regular_file(file, ec)) continue;
    void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      const char* e = dlerror();
      return Error{file.string() + ": cannot be loaded: " + (e ? e : "unknown error")};
    }
    void* f = dlsym(handle, symbol.c_str());
    if (!f) {
      dlclose(handle);
      return Error{file.string() + ": has no " + symbol + " (not this build's module)"};
    }
    return f;  // never unloaded
  }
  return Error{"vlight's module " + name + " is not in " + tried};
}

}  // namespace

Expected<void*> module_function(const char* file_name, const char* symbol) {
  static std::mutex mutex;
  static std::map<std::pair<std::string, std::string>, Expected<void*>> loaded;
  std::lock_guard<std::mutex> lock(mutex);
  const std::pair<std::string, std::string> key{file_name, symbol};
  auto it = loaded.find(key);
  if (it == loaded.end()) it = loaded.emplace(key, load(file_name, symbol)).first;
  return it->second;
}

}  // namespace vlight::lightfield::detail
