#include <gtest/gtest.h>

#include <cstdlib>

#include "test_support.h"

namespace vlight::test {
unsigned seed() {
  static const unsigned s = [] {
    const char* env = std::getenv("VLIGHT_TEST_SEED");
    return env ? unsigned(std::strtoul(env, nullptr, 10)) : 20021u;
  }();
  return s;
}
}  // namespace vlight::test

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  std::fprintf(stderr, "vlight tests: seed %u (set VLIGHT_TEST_SEED to change)\n",
               vlight::test::seed());
  return RUN_ALL_TESTS();
}
