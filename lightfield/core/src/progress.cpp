#include "vlight/lightfield/progress.h"

#include <unistd.h>

#include <cstdio>

namespace vlight {

namespace {
thread_local std::shared_ptr<const ProgressCallback> t_listener;
}  // namespace

ProgressListener::ProgressListener(ProgressCallback callback) : previous_(std::move(t_listener)) {
  t_listener = std::make_shared<const ProgressCallback>(std::move(callback));
}

ProgressListener::~ProgressListener() { t_listener = std::move(previous_); }

Progress::Progress(std::string label, int64_t total, bool enabled)
    : label_(std::move(label)),
      total_(total),
      enabled_(enabled),
      tty_(::isatty(2) != 0),
      listener_(t_listener),
      owner_(std::this_thread::get_id()) {
  start_ = last_ = last_told_ = std::chrono::steady_clock::now();
  if (listener_) (*listener_)(label_, 0, total_);
}

Progress::~Progress() { finish(); }

void Progress::advance(int64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ += n;
  if (finished_) return;
  auto now = std::chrono::steady_clock::now();
  if (listener_ && std::this_thread::get_id() == owner_ &&
      std::chrono::duration<double>(now - last_told_).count() > 0.1) {
    last_told_ = now;
    (*listener_)(label_, done_, total_);
  }
  if (!enabled_) return;
  auto since = std::chrono::duration<double>(now - last_).count();
  if ((tty_ && since > 0.1) || (!tty_ && since > 5.0)) {
    last_ = now;
    draw(false);
  }
}

void Progress::finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (listener_ && std::this_thread::get_id() == owner_) (*listener_)(label_, done_, total_);
  if (enabled_) draw(true);
}

void Progress::draw(bool final) {
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  int pct = total_ > 0 ? int(100 * done_ / total_) : 100;
  if (tty_) {
    constexpr int kWidth = 30;
    int filled = total_ > 0 ? int(kWidth * done_ / total_) : kWidth;
    std::fprintf(stderr, "\r%s [%.*s%*s] %lld/%lld %.1fs", label_.c_str(), filled,
                 "##############################", kWidth - filled, "", (long long)done_,
                 (long long)total_, secs);
    if (final) std::fputc('\n', stderr);
  } else {
    std::fprintf(stderr, "%s: %lld/%lld (%d%%) %.1fs\n", label_.c_str(), (long long)done_,
                 (long long)total_, pct, secs);
  }
  std::fflush(stderr);
}

}  // namespace vlight
