// File helpers for reading outside input under a size limit and for writing files so that an
// existing one is replaced whole or not at all. Used by every module that touches files.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "vlight/lightfield/expected.h"

namespace vlight::lightfield {

// Reads a whole regular file, refusing one larger than `max_bytes` before reading it. Errors
// name the file.
Expected<std::string> read_text_file(const std::filesystem::path& file, int64_t max_bytes);

// Writes `content` to a temporary sibling, fsyncs it and renames it over `file`. Every write,
// the fsync and the close are checked: on failure (ENOSPC: "No space left on device", EFBIG
// past a file-size limit) the error names `file` and the OS's reason, `file` is untouched and
// the temporary is removed.
Status write_file_atomic(const std::filesystem::path& file, const std::string& content);
// The same for `size` bytes at `data`; without `sync` no fsync (frames of a sequence: a full
// disk still fails at write(), which reserves the blocks).
Status write_bytes_atomic(const std::filesystem::path& file, const void* data, size_t size,
                          bool sync = true);

// The mark of vlight's temporaries: "dir/.NAME.vlight-tmp-PID-N.ext" (temporary_sibling) and
// "dir/.NAME.vlight-tmp-PID" (a frame directory's staging).
inline constexpr const char* kTemporaryMarker = ".vlight-tmp-";
inline constexpr long kMaxPid = 4194304;  // Linux's PID_MAX_LIMIT

// "dir/.NAME.vlight-tmp-PID-N.ext": a unique sibling of `file`, keeping its extension (so that
// writers choosing a format by extension still work).
std::filesystem::path temporary_sibling(const std::filesystem::path& file);

// An exclusive flock on a temporary (file or directory) that its writer holds while it lives,
// so that no other process takes it for a dead writer's. Not held when the lock is taken
// already (held() false).
class TemporaryHold {
 public:
  TemporaryHold() = default;
  explicit TemporaryHold(const std::filesystem::path& path);
  TemporaryHold(TemporaryHold&&) noexcept;
  TemporaryHold& operator=(TemporaryHold&&) noexcept;
  ~TemporaryHold();
  bool held() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

// Removes the temporaries of dead writers in `dir`: names with kTemporaryMarker and a PID that
// is no process (kill(PID, 0) says ESRCH), owned by this user, that no live writer holds
// (TemporaryHold: a writer in another PID namespace or on another NFS client keeps its own).
// Returns how many were removed. write_bytes_atomic does this once per directory and process;
// PackageWriter and the frame writer when they begin.
int remove_dead_temporaries(const std::filesystem::path& dir);

// Moves a finished temporary sibling (temporary_sibling) over `file`, fsync'ing it first when
// `sync`; on failure removes it and says so, naming `file`.
Status replace_with_temporary(const std::filesystem::path& tmp, const std::filesystem::path& file,
                              bool sync = true);

// An exclusive lock on writing `destination` (a package, or anything written in several steps):
// flock on "dir/.NAME.lock" beside it, held until the object is destroyed, with the holder's
// PID in the file. A second writer, in another process, fails at once: "DEST is being written
// by process N". Within one process the lock is shared (ingest holds it while its package
// writer takes it again). The lock file is removed on release.
class DestinationLock {
 public:
  static Expected<DestinationLock> acquire(const std::filesystem::path& destination);
  DestinationLock(DestinationLock&&) noexcept;
  DestinationLock& operator=(DestinationLock&&) noexcept;
  ~DestinationLock();

 private:
  DestinationLock() = default;
  std::string key_;  // the lock file's path; empty once moved from
};

// fsync a file or directory; false on failure.
bool fsync_path(const std::filesystem::path& path);

}  // namespace vlight::lightfield
