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
  std::vector<std::tuple<std::string, int64_t, int64_t>> calls;
  ProgressCallback callback() {
    return [this](const std::string& label, int64_t done, int64_t total) {
      std::lock_guard<std::mutex> lock(mutex);
      calls.emplace_back(label, done, total);
    };
  }
};

TEST(ProgressListener, HearsTheStartAndTheEndOfWorkOnItsThread) {
  Seen seen;
  {
    ProgressListener listen(seen.callback());
    Progress p("fit", 1000, /*enabled=*/false);  // no bars on stderr, still reported
    tbb::parallel_for(0, 1000, [&](int) { p.advance(); });
  }
  ASSERT_GE(seen.calls.size(), 2u);
  EXPECT_EQ(seen.calls.front(), std::make_tuple(std::string("fit"), int64_t{0}, int64_t{1000}));
  EXPECT_EQ(seen.calls.back(), std::make_tuple(std::string("fit"), int64_t{1000}, int64_t{1000}));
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
  for (const auto& c : inner.calls) EXPECT_EQ(std::get<0>(c), "inner");
  ASSERT_FALSE(outer.calls.empty());
  for (const auto& c : outer.calls) EXPECT_EQ(std::get<0>(c), "outer");
}

}  // namespace
}  // namespace vlight
