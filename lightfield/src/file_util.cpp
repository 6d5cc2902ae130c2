#include "file_util.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>

namespace vlight::lightfield::detail {

std::filesystem::path temporary_sibling(const std::filesystem::path& file) {
  static std::atomic<int> counter{0};
  // Built with append: GCC 12 warns falsely (-Wrestrict) on "." + std::string.
  std::string name(1, '.');
  name.append(file.stem().string()).append(".tmp-").append(std::to_string(::getpid()));
  name.append("-").append(std::to_string(counter++)).append(file.extension().string());
  return file.parent_path() / name;
}

bool fsync_path(const std::filesystem::path& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  bool ok = ::fsync(fd) == 0;
  ::close(fd);
  return ok;
}

}  // namespace vlight::lightfield::detail
