// Progress for long work, on stderr: a redrawn bar on a TTY, a line every few seconds otherwise.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace vlight {

// A caller's view of long work (the Python module's progress callbacks): (label, done, total),
// called only on the thread that constructed the Progress (the caller's: never a worker's, so a
// callback that takes a lock its caller holds, such as Python's GIL, cannot deadlock a parallel
// loop), at most every 0.1 s, at the start and at the end.
using ProgressCallback = std::function<void(const std::string& label, int64_t done, int64_t total)>;

// While one lives, every Progress constructed on this thread also reports to its callback
// (whether or not it draws on stderr). Nests: the innermost listener of the thread is used.
class ProgressListener {
 public:
  explicit ProgressListener(ProgressCallback callback);
  ~ProgressListener();
  ProgressListener(const ProgressListener&) = delete;
  ProgressListener& operator=(const ProgressListener&) = delete;

 private:
  std::shared_ptr<const ProgressCallback> previous_;
};

class Progress {
 public:
  Progress(std::string label, int64_t total, bool enabled = true);
  ~Progress();
  void advance(int64_t n = 1);  // thread-safe
  void finish();

 private:
  void draw(bool final);
  std::string label_;
  int64_t total_;
  int64_t done_ = 0;
  bool enabled_;
  bool tty_;
  bool finished_ = false;
  std::shared_ptr<const ProgressCallback> listener_;  // the thread's at construction, or null
  std::chrono::steady_clock::time_point last_told_;
  std::thread::id owner_;  // the constructing thread: the only one that calls listener_
  std::chrono::steady_clock::time_point start_, last_;
  std::mutex mutex_;
};

}  // namespace vlight
