// Progress reports reaching a caller (ProgressListener: the Python module's callbacks).
#include "vlight/lightfield/progress.h"

#include <gtest/gtest.h>
#include <tbb/parallel_for.h>

#include <mutex>
#include <thread>
#include <vector>

namespace vlight {
namespace {

struct Seen {
  std::mutex mutex;
  struct Call {
    std::string label;
    int64_t done, total;
    std::thread::id thread;
  };
  std::vector<Call> calls;
  ProgressCallback callback() {
    return [this](const std::string& label, int64_t done, int64_t total) {
      std::lock_guard<std::mutex> lock(mutex);
      calls.push_back({label, done, total, std::this_thread::get_id()});
    };
  }
};

// Workers advance the work; only the calling thread hears of it.
TEST(ProgressListener, HearsTheStartAndTheEndOfWorkOnItsThread) {
  Seen seen;
  {
    ProgressListener listen(seen.callback());
    Progress p("fit", 1000, /*enabled=*/false);  // no bars on stderr, still reported
    tbb::parallel_for(0, 1000, [&](int) { p.advance(); });
  }
  ASSERT_GE(seen.calls.size(), 2u);
  for (const auto& c : seen.calls) EXPECT_EQ(std::this_thread::get_id(), c.thread);
  EXPECT_EQ(seen.calls.front().label, "fit");
  EXPECT_EQ(seen.calls.front().done, 0);
  EXPECT_EQ(seen.calls.back().done, 1000);
  EXPECT_EQ(seen.calls.back().total, 1000);
}

TEST(ProgressListener, NestsAndStaysOnItsOwnThread) {
  Seen outer, inner;
  ProgressListener a(outer.callback());
  {
    ProgressListener b(inner.callback());
    Progress p("inner", 1, false);
    p.advance();
  }
  { Progress p("outer", 1, false); }
  std::thread([] { Progress other("elsewhere", 1, false); }).join();  // no listener there
  ASSERT_FALSE(inner.calls.empty());
  for (const auto& c : inner.calls) EXPECT_EQ(c.label, "inner");
  ASSERT_FALSE(outer.calls.empty());
  for (const auto& c : outer.calls) EXPECT_EQ(c.label, "outer");
}

}  // namespace
}  // namespace vlight
