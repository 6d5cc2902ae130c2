#include "vlight/lightfield/detail/modules.h"

#include <dlfcn.h>
#include <link.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace vlight::lightfield::detail {
namespace fs = std::filesystem;

namespace {

// Whether `address` is in the main program's loaded segments (dl_iterate_phdr's first object).
bool in_main_program(const void* address) {
  struct Query {
    uintptr_t address;
    bool inside = false;
  } q{reinterpret_cast<uintptr_t>(address)};
  dl_iterate_phdr(
      [](dl_phdr_info* info, size_t, void* data) {
        auto* q = static_cast<Query*>(data);
        for (int i = 0; i < info->dlpi_phnum; ++i) {
          const ElfW(Phdr)& ph = info->dlpi_phdr[i];
          const uintptr_t lo = info->dlpi_addr + ph.p_vaddr;
          if (ph.p_type == PT_LOAD && q->address >= lo && q->address < lo + ph.p_memsz)
            q->inside = true;
        }
        return 1;  // the first object only
      },
      &q);
  return q.inside;
}

std::vector<fs::path> module_dirs() {
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("VLIGHT_MODULE_DIR"); env && *env) dirs.emplace_back(env);
  std::error_code ec;
  // The shared library this code is in (libvlight.so: another project's program, the Python
  // module), whose modules are beside it in vlight/; not when it is the program itself (whose
  // dladdr name is argv[0], maybe relative to the working directory).
  Dl_info self{};
  const void* here = reinterpret_cast<const void*>(&module_function);
  if (!in_main_program(here) && dladdr(here, &self) && self.dli_fname &&
      fs::path(self.dli_fname).is_absolute())
    dirs.push_back(fs::path(self.dli_fname).parent_path() / "vlight");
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
