// The accuracy-against-speed chart (vlight/eval/chart.h): a real PNG of the requested size, one
// visible marker of its own colour per point where the layout says, the Pareto front, and
// rejected input.
#include "vlight/eval/chart.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "test_support.h"

namespace vlight::eval {
namespace {

namespace fs = std::filesystem;

struct Png {
  int width = 0, height = 0, channels = 0;
  std::vector<unsigned char> pixels;
  glm::ivec3 at(int x, int y) const {
    const unsigned char* p = &pixels[(size_t(y) * width + x) * channels];
    return {p[0], p[1], p[2]};
  }
};

Png read_png(const fs::path& file) {
  Png png;
  auto in = OIIO::ImageInput::open(file.string());
  if (!in) {
    ADD_FAILURE() << "OpenImageIO cannot open " << file << ": " << OIIO::geterror();
    return png;
  }
  EXPECT_STREQ(in->format_name(), "png");
  const OIIO::ImageSpec& spec = in->spec();
  png.width = spec.width;
  png.height = spec.height;
  png.channels = spec.nchannels;
  EXPECT_GE(png.channels, 3);
  png.pixels.resize(size_t(png.width) * png.height * png.channels);
  EXPECT_TRUE(in->read_image(0, 0, 0, png.channels, OIIO::TypeDesc::UINT8, png.pixels.data()));
  in->close();
  return png;
}

std::string file_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

int max_diff(glm::ivec3 a, glm::ivec3 b) {
  const glm::ivec3 d = glm::abs(a - b);
  return std::max(d.x, std::max(d.y, d.z));
}

// Files in `dir` (the chart and any temporary left behind).
std::vector<std::string> listing(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  return names;
}

std::vector<ChartPoint> five_points() {
  return {
      {"nearest", 0.4, 24.5, true},     {"bilinear #2", 1.5, 29.0, true},
      {"rbf (slow)", 40.0, 33.5, true}, {"cubic", 6.0, 27.0, false},
      {"neural", 120.0, 31.0, false},
  };
}

TEST(Chart, WritesPngOfRequestedSize) {
  test::TempDir dir;
  ChartOptions options;
  options.width = 800;
  options.height = 500;
  options.title = "Accuracy against speed";
  const fs::path file = dir / "chart.png";
  const Status st = write_chart(file, five_points(), options);
  ASSERT_TRUE(st.ok()) << st.message();
  ASSERT_TRUE(fs::is_regular_file(file));
  const Png png = read_png(file);
  EXPECT_EQ(png.width, 800);
  EXPECT_EQ(png.height, 500);
  // Only the chart: the temporary sibling is gone.
  EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"chart.png"});
  // White background in the corners.
  for (auto [x, y] : {std::pair{0, 0}, {799, 0}, {0, 499}, {799, 499}})
    EXPECT_EQ(png.at(x, y), glm::ivec3(255)) << x << "," << y;
  // The smallest size allowed, and a large one.
  for (auto [w, h] : {std::pair{320, 240}, {1600, 900}}) {
    options.width = w;
    options.height = h;
    const Status s2 = write_chart(file, five_points(), options);
    ASSERT_TRUE(s2.ok()) << s2.message();
    const Png p2 = read_png(file);
    EXPECT_EQ(p2.width, w);
    EXPECT_EQ(p2.height, h);
  }
}

TEST(Chart, DefaultSizeAndReplacesExistingFile) {
  test::TempDir dir;
  const fs::path file = dir / "chart.png";
  { std::ofstream(file) << "old"; }
  ASSERT_TRUE(write_chart(file, five_points(), ChartOptions{}).ok());
  const Png png = read_png(file);
  EXPECT_EQ(png.width, 960);
  EXPECT_EQ(png.height, 640);
}

TEST(Chart, EachPointIsAVisibleMarkerOfItsOwnColour) {
  test::TempDir dir;
  const fs::path file = dir / "chart.png";
  const auto points = five_points();
  ChartOptions options;
  options.title = "five methods";
  ChartLayout layout;
  const Status st = write_chart(file, points, options, &layout);
  ASSERT_TRUE(st.ok()) << st.message();
  ASSERT_EQ(layout.pixel.size(), points.size());
  const Png png = read_png(file);
  ASSERT_EQ(png.width, options.width);
  ASSERT_EQ(png.height, options.height);

  const double left = kChartMarginLeftPx, top = kChartMarginTopPx;
  const double right = options.width - kChartMarginRightPx;
  const double bottom = options.height - kChartMarginBottomPx;
  for (size_t i = 0; i < points.size(); ++i) {
    const glm::dvec2 p = layout.pixel[i];
    SCOPED_TRACE(points[i].label);
    // Inside the frame, off its edges.
    EXPECT_GT(p.x, left + kChartMarkerRadiusPx);
    EXPECT_LT(p.x, right - kChartMarkerRadiusPx);
    EXPECT_GT(p.y, top + kChartMarkerRadiusPx);
    EXPECT_LT(p.y, bottom - kChartMarkerRadiusPx);
    const glm::ivec3 want = chart_marker_color(int(i));
    EXPECT_NE(want, glm::ivec3(255));
    // The centre and a ring of radius 5 px around it are the marker colour.
    const int cx = int(std::floor(p.x)), cy = int(std::floor(p.y));
    EXPECT_LE(max_diff(png.at(cx, cy), want), 6) << "at " << cx << "," << cy;
    for (auto [dx, dy] : {std::pair{5, 0}, {-5, 0}, {0, 5}, {0, -5}})
      EXPECT_LE(max_diff(png.at(cx + dx, cy + dy), want), 6) << "at " << cx + dx << "," << cy + dy;
    // Well outside the marker (but in the plot) it is not the marker colour.
    for (size_t j = 0; j < i; ++j) EXPECT_GT(max_diff(chart_marker_color(int(j)), want), 60);
  }
  // The layout follows the documented mapping: log10 in x, linear in y, both increasing.
  EXPECT_LT(layout.pixel[0].x, layout.pixel[1].x);  // 0.4 ms left of 1.5 ms
  EXPECT_LT(layout.pixel[2].y, layout.pixel[1].y);  // 33.5 dB above 29 dB
  const double decade = (layout.pixel[2].x - layout.pixel[0].x) / std::log10(40.0 / 0.4);
  EXPECT_NEAR(layout.pixel[3].x - layout.pixel[1].x, decade * std::log10(6.0 / 1.5), 1e-6);
}

TEST(Chart, ManyPointsCycleThePalette) {
  test::TempDir dir;
  std::vector<ChartPoint> points;
  for (int i = 0; i < 14; ++i)
    points.push_back({std::string("m").append(std::to_string(i)), 0.5 * std::pow(1.6, i),
                      20.0 + 1.1 * i, i % 3 == 0});
  ChartLayout layout;
  ASSERT_TRUE(write_chart(dir / "many.png", points, ChartOptions{}, &layout).ok());
  const Png png = read_png(dir / "many.png");
  for (size_t i = 0; i < points.size(); ++i) {
    const glm::dvec2 p = layout.pixel[i];
    EXPECT_LE(max_diff(png.at(int(p.x), int(p.y)), chart_marker_color(int(i))), 6) << i;
  }
}

TEST(Chart, PrintsNothingOnStdout) {
  test::TempDir dir;
  testing::internal::CaptureStdout();
  const Status st = write_chart(dir / "quiet.png", five_points(), ChartOptions{});
  const std::string out = testing::internal::GetCapturedStdout();
  EXPECT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(out, "");
}

TEST(Chart, OutputDoesNotDependOnTheCurrentDirectory) {
  test::TempDir a, b;
  ChartOptions options;
  options.title = "cwd";
  ASSERT_TRUE(write_chart(a / "chart.png", five_points(), options).ok());
  // Files that PLplot would read from the current directory if they were looked for there.
  for (const char* name : {"plxtnd5.fnt", "plstnd5.fnt", "cmap0_default.pal", "cmap1_default.pal"})
    std::ofstream(b / name) << "garbage\n1 2 3\n";
  const fs::path cwd = fs::current_path();
  fs::current_path(b.path());
  testing::internal::CaptureStderr();
  const Status st = write_chart("chart.png", five_points(), options);  // relative: into b
  const std::string err = testing::internal::GetCapturedStderr();
  fs::current_path(cwd);
  ASSERT_TRUE(st.ok()) << st.message();
  // Had PLplot read them, it would have warned about them on stderr.
  EXPECT_EQ(err, "");
  EXPECT_EQ(file_bytes(a / "chart.png"), file_bytes(b / "chart.png"));
}

TEST(Chart, RejectsBadInputAndWritesNoFile) {
  test::TempDir dir;
  const fs::path file = dir / "bad.png";
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    std::string name;
    std::vector<ChartPoint> points;
    std::string what;
  };
  const std::vector<Case> cases = {
      {"empty", {}, "no points"},
      {"zero ms", {{"a", 1.0, 30.0}, {"zero", 0.0, 31.0}}, "ms per frame"},
      {"negative ms", {{"neg", -2.0, 30.0}}, "ms per frame"},
      {"NaN ms", {{"a", 1.0, 30.0}, {"nan", nan, 31.0}}, "ms per frame"},
      {"inf ms", {{"inf", inf, 31.0}}, "ms per frame"},
      {"NaN dB", {{"nan", 2.0, nan}}, "accuracy"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const Status st = write_chart(file, c.points, ChartOptions{});
    ASSERT_FALSE(st.ok());
    EXPECT_NE(st.message().find(file.string()), std::string::npos) << st.message();
    EXPECT_NE(st.message().find(c.what), std::string::npos) << st.message();
  }
  ChartOptions tiny;
  tiny.width = 10;
  const Status st = write_chart(file, five_points(), tiny);
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("size"), std::string::npos) << st.message();
  EXPECT_TRUE(listing(dir.path()).empty());
}

TEST(Chart, WriteFailureNamesTheFile) {
  test::TempDir dir;
  const fs::path file = dir / "missing-dir" / "chart.png";
  const Status st = write_chart(file, five_points(), ChartOptions{});
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find(file.string()), std::string::npos) << st.message();
  EXPECT_FALSE(fs::exists(file));
  EXPECT_TRUE(listing(dir.path()).empty());
}

TEST(Chart, ConcurrentChartsAreEachComplete) {
  test::TempDir dir;
  ChartOptions options;
  options.title = "same";
  ASSERT_TRUE(write_chart(dir / "reference.png", five_points(), options).ok());
  std::vector<Status> results(4);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < results.size(); ++t)
    threads.emplace_back([&, t] {
      results[t] = write_chart(dir / std::string("c").append(std::to_string(t)).append(".png"),
                               five_points(), options);
    });
  for (auto& th : threads) th.join();
  const std::string reference = file_bytes(dir / "reference.png");
  for (size_t t = 0; t < results.size(); ++t) {
    EXPECT_TRUE(results[t].ok()) << results[t].message();
    EXPECT_EQ(file_bytes(dir / std::string("c").append(std::to_string(t)).append(".png")),
              reference)
        << t;
  }
}

TEST(Chart, ParetoFront) {
  // index:                 0      1      2      3      4      5      6
  const std::vector<ChartPoint> points = {
      {"slow good", 50.0, 35.0},  // front: most accurate
      {"fast bad", 0.5, 20.0},    // front: fastest
      {"dominated", 10.0, 25.0},  // by 3 (faster, more accurate)
      {"mid", 5.0, 30.0},         // front
      {"tie ms", 5.0, 28.0},      // by 3 (as fast, less accurate)
      {"tie dB", 60.0, 35.0},     // by 0 (as accurate, slower)
      {"mid twin", 5.0, 30.0},    // duplicate of 3: neither dominates
  };
  EXPECT_EQ(pareto_front(points), (std::vector<int>{1, 3, 6, 0}));
  EXPECT_TRUE(pareto_front({}).empty());
  EXPECT_EQ(pareto_front({{"only", 3.0, 10.0}}), std::vector<int>{0});
  // Unplottable points are never on the front and dominate nothing.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(
      pareto_front({{"a", 2.0, 20.0}, {"nan", nan, 40.0}, {"zero", 0.0, 50.0}, {"b", 1.0, nan}}),
      std::vector<int>{0});
}

TEST(Chart, ParetoFlagsFromParetoFrontDrawTheFrontLine) {
  test::TempDir dir;
  auto points = five_points();
  for (auto& p : points) p.pareto = false;
  for (int i : pareto_front(points)) points[size_t(i)].pareto = true;
  EXPECT_TRUE(points[0].pareto && points[1].pareto && points[2].pareto);
  EXPECT_FALSE(points[3].pareto || points[4].pareto);
  ChartLayout layout;
  ASSERT_TRUE(write_chart(dir / "front.png", points, ChartOptions{}, &layout).ok());
  const Png png = read_png(dir / "front.png");
  // Midway between two front points, outside both markers, lies the (dark grey) front line.
  const glm::dvec2 mid = 0.5 * (layout.pixel[0] + layout.pixel[1]);
  int darkest = 255;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) {
      const glm::ivec3 c = png.at(int(mid.x) + dx, int(mid.y) + dy);
      darkest = std::min(darkest, std::max(c.x, std::max(c.y, c.z)));
    }
  EXPECT_LT(darkest, 160);

  // Without front flags there is no line there.
  for (auto& p : points) p.pareto = false;
  ASSERT_TRUE(write_chart(dir / "nofront.png", points, ChartOptions{}).ok());
  const Png plain = read_png(dir / "nofront.png");
  int lightest = 0;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) {
      const glm::ivec3 c = plain.at(int(mid.x) + dx, int(mid.y) + dy);
      lightest = std::max(lightest, std::min(c.x, std::min(c.y, c.z)));
    }
  EXPECT_GT(lightest, 200);
}

}  // namespace
}  // namespace vlight::eval
