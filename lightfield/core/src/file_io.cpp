#include "vlight/lightfield/file_io.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <system_error>

namespace vlight::lightfield {

std::filesystem::path temporary_sibling(const std::filesystem::path& file) {
  static std::atomic<int> counter{0};
  // Built with append: GCC 12 warns falsely (-Wrestrict) on "." + std::string.
  std::string name(1, '.');
  name.append(file.stem().string()).append(kTemporaryMarker).append(std::to_string(::getpid()));
  name.append("-").append(std::to_string(counter++)).append(file.extension().string());
  return file.parent_path() / name;
}

namespace {

// The PID in a temporary's name ".NAME.vlight-tmp-PID[-N][.ext]", or 0 when it is not one.
long temporary_pid(const std::string& name) {
  const size_t at = name.rfind(kTemporaryMarker);
  if (name.empty() || name[0] != '.' || at == std::string::npos || at == 0) return 0;
  const char* p = name.c_str() + at + std::strlen(kTemporaryMarker);
  if (*p < '0' || *p > '9') return 0;
  char* end = nullptr;
  const long pid = std::strtol(p, &end, 10);
  if (pid <= 0 || pid > kMaxPid) return 0;  // beyond Linux's PID_MAX_LIMIT: not a PID
  if (*end == '-') {                        // -N, then the extension or nothing
    const char* n = end + 1;
    if (*n < '0' || *n > '9') return 0;
    std::strtol(n, &end, 10);
  }
  return *end == '\0' || *end == '.' ? pid : 0;
}

}  // namespace

TemporaryHold::TemporaryHold(const std::filesystem::path& path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd_ >= 0 && ::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    fd_ = -1;
  }
}
TemporaryHold::TemporaryHold(TemporaryHold&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }
TemporaryHold& TemporaryHold::operator=(TemporaryHold&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = o.fd_;
    o.fd_ = -1;
  }
  return *this;
}
TemporaryHold::~TemporaryHold() {
  if (fd_ >= 0) ::close(fd_);
}

int remove_dead_temporaries(const std::filesystem::path& dir) {
  std::error_code ec;
  int removed = 0;
  const std::filesystem::path d = dir.empty() ? std::filesystem::path(".") : dir;
  for (const auto& e : std::filesystem::directory_iterator(d, ec)) {
    const long pid = temporary_pid(e.path().filename().string());
    if (pid == 0 || pid == long(::getpid())) continue;
    struct stat st {};
    if (::lstat(e.path().c_str(), &st) != 0 || st.st_uid != ::geteuid()) continue;  // not ours
    if (!S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode)) continue;
    if (::kill(pid_t(pid), 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to judge
    // Its writer holds a lock on it while it lives (another PID namespace, another NFS client):
    // only a temporary nobody holds is removed, under our own hold.
    TemporaryHold hold(e.path());
    if (!hold.held()) continue;
    std::error_code rm;
    if (std::filesystem::remove_all(e.path(), rm) > 0 && !rm) ++removed;
  }
  return removed;
}

namespace {

// write_bytes_atomic's once-per-directory cleaning.
void remove_dead_temporaries_once(const std::filesystem::path& dir) {
  static std::mutex mutex;
  static std::set<std::string> done;
  std::error_code ec;
  const std::string key = std::filesystem::absolute(dir.empty() ? "." : dir, ec).string();
  {
    std::lock_guard<std::mutex> guard(mutex);
    if (!done.insert(key).second) return;
  }
  remove_dead_temporaries(dir);
}

// The locks this process holds: lock file -> (fd, holders).
struct HeldLocks {
  std::mutex mutex;
  std::map<std::string, std::pair<int, int>> held;
};
HeldLocks& held_locks() {
  static HeldLocks h;
  return h;
}

}  // namespace

Expected<DestinationLock> DestinationLock::acquire(const std::filesystem::path& destination) {
  std::error_code ec;
  // One spelling per destination: resolved (symlinks followed), normalised, no trailing "/" or
  // "/." (so "pkg.vlight/." and a link to it lock the same file).
  std::filesystem::path abs = std::filesystem::absolute(destination, ec);
  abs = std::filesystem::weakly_canonical(abs, ec).lexically_normal();
  while (!abs.empty() && (abs.filename().empty() || abs.filename() == ".") &&
         abs != abs.root_path())
    abs = abs.parent_path();
  std::string lock_name(1, '.');  // appended: GCC 12 warns falsely (-Wrestrict) on "." + string
  lock_name.append(abs.filename().string()).append(".lock");
  const std::filesystem::path file = abs.parent_path() / lock_name;
  HeldLocks& h = held_locks();
  std::lock_guard<std::mutex> guard(h.mutex);
  // key_ is set only on success: a lock destroyed here on failure must not release anything
  // (nor take h.mutex again).
  DestinationLock lock;
  const std::string key = file.string();
  if (auto it = h.held.find(key); it != h.held.end()) {
    ++it->second.second;
    lock.key_ = key;
    return lock;
  }
  std::filesystem::create_directories(abs.parent_path(), ec);
  // Open, lock, and check that the file locked is still the one at the path (a releasing writer
  // unlinks it): otherwise try again.
  for (int attempt = 0; attempt < 100; ++attempt) {
    // Read-only when it is another user's (flock works on any descriptor; the PID is then not
    // written); 0666 less the umask.
    int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0 && errno == EACCES) fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0)
      return make_error(destination.string(), "",
                        std::string("cannot create its lock file: ") + std::strerror(errno));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int why = errno;
      char buf[32] = {0};
      const ssize_t n = ::pread(fd, buf, sizeof(buf) - 1, 0);
      ::close(fd);
      if (why != EWOULDBLOCK)
        return make_error(destination.string(), "",
                          std::string("cannot be locked: ") + std::strerror(why));
      const long pid = n > 0 ? std::strtol(buf, nullptr, 10) : 0;
      return Error{destination.string() + " is being written by " +
                   (pid > 0 ? "process " + std::to_string(pid) : std::string("another process")) +
                   " (its lock: " + file.string() + ")"};
    }
    struct stat a {
    }, b{};
    if (::fstat(fd, &a) != 0 || ::stat(file.c_str(), &b) != 0 || a.st_ino != b.st_ino ||
        a.st_dev != b.st_dev) {
      ::close(fd);  // unlinked by its previous holder meanwhile
      continue;
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != ssize_t(pid.size())) {
      // The lock holds without the PID; a second writer then names "another process".
    }
    h.held[key] = {fd, 1};
    lock.key_ = key;
    return lock;
  }
  return make_error(destination.string(), "", "cannot be locked (its lock file keeps changing)");
}

DestinationLock::DestinationLock(DestinationLock&& o) noexcept : key_(std::move(o.key_)) {
  o.key_.clear();
}

DestinationLock& DestinationLock::operator=(DestinationLock&& o) noexcept {
  if (this != &o) {
    DestinationLock old(std::move(*this));
    key_ = std::move(o.key_);
    o.key_.clear();
  }
  return *this;
}

DestinationLock::~DestinationLock() {
  if (key_.empty()) return;
  HeldLocks& h = held_locks();
  std::lock_guard<std::mutex> guard(h.mutex);
  auto it = h.held.find(key_);
  if (it == h.held.end() || --it->second.second > 0) return;
  ::unlink(key_.c_str());  // while holding it: the next writer's open finds a new file
  ::close(it->second.first);
  h.held.erase(it);
}

bool fsync_path(const std::filesystem::path& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  bool ok = ::fsync(fd) == 0;
  ::close(fd);
  return ok;
}

Expected<std::string> read_text_file(const std::filesystem::path& file, int64_t max_bytes) {
  const std::string name = file.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    return make_error(name, "",
                      std::filesystem::exists(file, ec) ? "not a regular file" : "no such file");
  }
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) return make_error(name, "", "cannot read size: " + ec.message());
  if (int64_t(size) > max_bytes) {
    return make_error(
        name, "",
        std::to_string(size) + " bytes, more than the limit " + std::to_string(max_bytes));
  }
  std::ifstream in(file, std::ios::binary);
  if (!in) return make_error(name, "", "cannot open for reading");
  std::string text(size_t(size), '\0');
  in.read(text.data(), std::streamsize(size));
  if (in.gcount() != std::streamsize(size)) return make_error(name, "", "read failed");
  return text;
}

Status write_file_atomic(const std::filesystem::path& file, const std::string& content) {
  return write_bytes_atomic(file, content.data(), content.size(), true);
}

Status write_bytes_atomic(const std::filesystem::path& file, const void* data, size_t size,
                          bool sync) {
  const char* bytes = static_cast<const char*>(data);
  const std::string name = file.string();
  remove_dead_temporaries_once(file.parent_path());
  const std::filesystem::path tmp = temporary_sibling(file);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return make_error(name, "", std::string("cannot create: ") + std::strerror(errno));
  ::flock(fd, LOCK_EX | LOCK_NB);  // held until closed: a live writer's (remove_dead_temporaries)
  size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd, bytes + done, size - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(n < 0 ? errno : ENOSPC);
      ::close(fd);
      ::unlink(tmp.c_str());
      return make_error(name, "", "write failed: " + why);
    }
    done += size_t(n);
  }
  const bool synced = !sync || ::fsync(fd) == 0;
  const int sync_errno = errno;
  const bool closed = ::close(fd) == 0;
  if (!synced || !closed) {
    const std::string why = std::strerror(synced ? errno : sync_errno);
    ::unlink(tmp.c_str());
    return make_error(name, "", "write failed: " + why);
  }
  return replace_with_temporary(tmp, file, /*sync=*/false);  // fsync'd above, through fd
}

Status replace_with_temporary(const std::filesystem::path& tmp, const std::filesystem::path& file,
                              bool sync) {
  if (sync && !fsync_path(tmp)) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    return make_error(file.string(), "", "write failed: " + why);
  }
  if (::rename(tmp.c_str(), file.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    return make_error(file.string(), "", "cannot rename into place: " + why);
  }
  return Status::success();
}

}  // namespace vlight::lightfield
