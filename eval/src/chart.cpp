#include "vlight/eval/chart.h"

#include <fcntl.h>
#include <plplot.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <numbers>
#include <system_error>

#include "vlight/lightfield/file_io.h"

namespace vlight::eval {
namespace {

namespace fs = std::filesystem;

// Strong, mutually distinct colours (8-bit sRGB), none white, grey or black.
constexpr std::array<std::array<int, 3>, 10> kPalette = {{
    {230, 25, 75},   // red
    {0, 130, 200},   // blue
    {60, 180, 75},   // green
    {245, 130, 48},  // orange
    {145, 30, 180},  // purple
    {240, 50, 230},  // magenta
    {0, 150, 150},   // teal
    {170, 110, 40},  // brown
    {128, 128, 0},   // olive
    {0, 0, 128},     // navy
}};

// cmap0 entries: 0 background, 1 axes and text, 2 grid, 3 front line, 4 marker outline, then the
// palette.
constexpr int kColBackground = 0, kColInk = 1, kColGrid = 2, kColFront = 3, kColOutline = 4;
constexpr int kColPalette = 5;
constexpr int kNumCmap0 = kColPalette + int(kPalette.size());

constexpr size_t kMaxLabelBytes = 120;  // the cairo driver refuses strings of 500 bytes or more
constexpr int kMinWidth = 320, kMinHeight = 240, kMaxSize = 16384;
constexpr int kCircleSegments = 48;
constexpr double kDpi = 72.0;     // page resolution
constexpr double kTextPx = 16.0;  // character height of numbers, axis labels and title

bool finite_positive(double v) { return std::isfinite(v) && v > 0; }

// Valid UTF-8 with invalid bytes replaced by '?', cut to at most `max_bytes` bytes on a character
// boundary, and PLplot's text escape character '#' doubled (so the text is drawn literally).
std::string plplot_text(const std::string& s, size_t max_bytes) {
  std::string valid;
  size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    size_t n = 0;
    uint32_t cp = 0;
    if (c < 0x80)
      n = 1, cp = c;
    else if ((c & 0xE0) == 0xC0)
      n = 2, cp = c & 0x1Fu;
    else if ((c & 0xF0) == 0xE0)
      n = 3, cp = c & 0x0Fu;
    else if ((c & 0xF8) == 0xF0)
      n = 4, cp = c & 0x07u;
    bool ok = n > 0 && i + n <= s.size();
    for (size_t k = 1; ok && k < n; ++k) {
      const auto d = static_cast<unsigned char>(s[i + k]);
      ok = (d & 0xC0) == 0x80;
      cp = (cp << 6) | (d & 0x3Fu);
    }
    // Overlong forms, surrogates and code points past U+10FFFF are invalid too.
    static constexpr uint32_t kMinOf[5] = {0, 0, 0x80, 0x800, 0x10000};
    if (ok && (cp < kMinOf[n] || (cp >= 0xD800 && cp <= 0xDFFF) || cp > 0x10FFFF)) ok = false;
    // Control characters would be drawn as boxes or move the text: drawn as spaces.
    if (ok && n == 1 && (cp < 0x20 || cp == 0x7F)) {
      valid += ' ';
    } else if (ok) {
      valid.append(s, i, n);
    } else {
      valid += '?';
      n = 1;
    }
    i += n;
    if (valid.size() > max_bytes) break;
  }
  if (valid.size() > max_bytes) {
    size_t cut = max_bytes;
    while (cut > 0 && (static_cast<unsigned char>(valid[cut]) & 0xC0) == 0x80) --cut;
    valid.resize(cut);
  }
  std::string out;
  for (char ch : valid) {
    out += ch;
    if (ch == '#') out += '#';
  }
  return out;
}

// Sets $PLPLOT_LIB, when unset, to PLplot's installed data directory: PLplot otherwise reads its
// fonts and default palettes from the current directory when files of those names are there.
void pin_plplot_data_dir() {
#ifdef VLIGHT_PLPLOT_DATA_DIR
  static std::once_flag once;
  std::call_once(once, [] { ::setenv("PLPLOT_LIB", VLIGHT_PLPLOT_DATA_DIR, 0); });
#endif
}

// plgDevs fills arrays the caller provides; n is their capacity on input, the count on output.
bool pngcairo_available() {
  std::array<const char*, 256> menu{}, names{};
  const char** pm = menu.data();
  const char** pn = names.data();
  int n = int(names.size());
  plgDevs(&pm, &pn, &n);
  for (int i = 0; i < n; ++i)
    if (names[size_t(i)] && std::strcmp(names[size_t(i)], "pngcairo") == 0) return true;
  return false;
}

uint32_t be32(const unsigned char* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | uint32_t(p[3]);
}

// Checks that the file behind `fd` is a whole PNG (signature, IHDR of the expected size, IEND at
// the end); an empty string when it is, else what is wrong.
std::string check_png(int fd, int width, int height) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) return std::string("cannot stat: ") + std::strerror(errno);
  unsigned char head[24], tail[12];
  if (st.st_size < off_t(sizeof(head) + sizeof(tail)) ||
      ::pread(fd, head, sizeof(head), 0) != ssize_t(sizeof(head)) ||
      ::pread(fd, tail, sizeof(tail), st.st_size - off_t(sizeof(tail))) != ssize_t(sizeof(tail)))
    return "PLplot wrote no complete PNG (" + std::to_string(st.st_size) + " bytes)";
  static constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  static constexpr unsigned char kIend[12] = {0,   0,   0,    0,    'I',  'E',
                                              'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  if (std::memcmp(head, kSignature, 8) != 0 || std::memcmp(head + 12, "IHDR", 4) != 0)
    return "PLplot did not write a PNG";
  if (be32(head + 16) != uint32_t(width) || be32(head + 20) != uint32_t(height))
    return "PLplot wrote a PNG of " + std::to_string(be32(head + 16)) + " x " +
           std::to_string(be32(head + 20)) + " pixels, not " + std::to_string(width) + " x " +
           std::to_string(height);
  if (std::memcmp(tail, kIend, sizeof(tail)) != 0) return "PLplot wrote a truncated PNG";
  return {};
}

// The data-to-pixel mapping of the plot frame: x in log10(ms), y in dB.
struct Frame {
  double left, top, plot_w, plot_h;  // pixels
  double lx0, lx1, y0, y1;           // world window
  glm::dvec2 pixel(double lx, double y) const {
    return {left + (lx - lx0) / (lx1 - lx0) * plot_w, top + (y1 - y) / (y1 - y0) * plot_h};
  }
  double px_per_lx() const { return plot_w / (lx1 - lx0); }
  double px_per_y() const { return plot_h / (y1 - y0); }
};

Frame make_frame(const std::vector<ChartPoint>& points, const ChartOptions& options) {
  double lmin = INFINITY, lmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (const auto& p : points) {
    lmin = std::min(lmin, std::log10(p.ms_per_frame));
    lmax = std::max(lmax, std::log10(p.ms_per_frame));
    ymin = std::min(ymin, p.accuracy_db);
    ymax = std::max(ymax, p.accuracy_db);
  }
  const double pad = std::log10(1.5);
  double lx0 = lmin - pad, lx1 = lmax + pad;
  if (lx1 - lx0 < 1.0) {  // at least one decade, so that a power of ten is labelled
    const double c = 0.5 * (lx0 + lx1);
    lx0 = c - 0.5;
    lx1 = c + 0.5;
  }
  Frame f{};
  f.left = kChartMarginLeftPx;
  f.top = kChartMarginTopPx;
  f.plot_w = options.width - kChartMarginLeftPx - kChartMarginRightPx;
  f.plot_h = options.height - kChartMarginTopPx - kChartMarginBottomPx;
  f.lx0 = lx0;
  f.lx1 = lx1;
  f.y0 = ymin - 1.0;
  f.y1 = ymax + 1.0;
  return f;
}

// Draws the chart on the current (initialised) PLplot stream.
void draw(const std::vector<ChartPoint>& points, const ChartOptions& options, const Frame& f) {
  const double w = options.width, h = options.height;
  pladv(0);
  plvpor(f.left / w, (f.left + f.plot_w) / w, 1.0 - (f.top + f.plot_h) / h, 1.0 - f.top / h);
  plwind(f.lx0, f.lx1, f.y0, f.y1);

  // PLplot scales its default character height with the page; a fixed height in pixels instead.
  plschr(kTextPx * 25.4 / kDpi, 1.0);
  // Pixels per character height (plmtex distances are in character heights).
  PLFLT def_mm = 0, ht_mm = 0, sx0 = 0, sx1 = 0, sy0 = 0, sy1 = 0;
  plgchr(&def_mm, &ht_mm);
  plgspa(&sx0, &sx1, &sy0, &sy1);
  const double char_px = ht_mm * w / (sx1 - sx0);

  // Grid first, then the frame, ticks and numbers on top of it. x: decades (and minor ticks at
  // 2..9) from PLplot's log axis, numbered here: 1, 2, 5 times a power of ten where there is room.
  plcol0(kColGrid);
  plwidth(1.0);
  plbox("gl", 0.0, 0, "g", 0.0, 0);
  plcol0(kColInk);
  plbox("bclst", 0.0, 0, "bcnstv", 0.0, 0);
  const bool dense = f.px_per_lx() >= 3 * 55.0;
  for (int d = int(std::floor(f.lx0)); d <= int(std::ceil(f.lx1)); ++d)
    for (int m : {1, 2, 5}) {
      if (m != 1 && !dense) continue;
      const double lx = d + std::log10(double(m));
      if (lx < f.lx0 - 1e-9 || lx > f.lx1 + 1e-9) continue;
      char text[64];
      if (d >= 0 && d <= 6)
        std::snprintf(text, sizeof(text), "%d", int(m * std::pow(10.0, d) + 0.5));
      else if (d < 0 && d >= -6)
        std::snprintf(text, sizeof(text), "%.*f", -d, m * std::pow(10.0, d));
      else
        std::snprintf(text, sizeof(text), "%de%d", m, d);
      plmtex("b", 1.6, (lx - f.lx0) / (f.lx1 - f.lx0), 0.5, text);
    }
  // Axis labels and title at fixed distances from the PNG border.
  const double bottom_margin = h - f.top - f.plot_h;
  plmtex("b", (bottom_margin - 16.0) / char_px, 0.5, 0.5,
         plplot_text(options.x_label, 200).c_str());
  plmtex("l", (f.left - 18.0) / char_px, 0.5, 0.5, plplot_text(options.y_label, 200).c_str());
  plmtex("t", (f.top - 20.0) / char_px, 0.5, 0.5, plplot_text(options.title, 200).c_str());

  // The Pareto front, sorted by ms.
  std::vector<int> front;
  for (int i = 0; i < int(points.size()); ++i)
    if (points[size_t(i)].pareto) front.push_back(i);
  std::stable_sort(front.begin(), front.end(), [&](int a, int b) {
    return points[size_t(a)].ms_per_frame < points[size_t(b)].ms_per_frame;
  });
  if (front.size() >= 2) {
    std::vector<PLFLT> xs, ys;
    for (int i : front) {
      xs.push_back(std::log10(points[size_t(i)].ms_per_frame));
      ys.push_back(points[size_t(i)].accuracy_db);
    }
    plcol0(kColFront);
    plwidth(2.0);
    plline(PLINT(xs.size()), xs.data(), ys.data());
    plwidth(1.0);
  }

  // Each series (kernel:K over K), in ms order, as a dashed line.
  std::map<std::string, std::vector<int>> series;
  for (int i = 0; i < int(points.size()); ++i)
    if (!points[size_t(i)].series.empty()) series[points[size_t(i)].series].push_back(i);
  for (auto& [name, members] : series) {
    if (members.size() < 2) continue;
    std::stable_sort(members.begin(), members.end(), [&](int a, int b) {
      return points[size_t(a)].ms_per_frame < points[size_t(b)].ms_per_frame;
    });
    std::vector<PLFLT> xs, ys;
    for (int i : members) {
      xs.push_back(std::log10(points[size_t(i)].ms_per_frame));
      ys.push_back(points[size_t(i)].accuracy_db);
    }
    plcol0(kColFront);
    pllsty(2);  // dashed, thinner than the front
    plwidth(1.5);
    plline(PLINT(xs.size()), xs.data(), ys.data());
    plwidth(1.0);
    pllsty(1);
  }

  // Labels before markers, so that no label covers a marker's centre.
  const double gap_px = kChartMarkerRadiusPx + 5.0;
  plcol0(kColInk);
  plschr(0.0, 0.9);
  for (const auto& p : points) {
    const double lx = std::log10(p.ms_per_frame);
    const bool right_half = f.pixel(lx, p.accuracy_db).x > f.left + 0.62 * f.plot_w;
    const double dx = (right_half ? -gap_px : gap_px) / f.px_per_lx();
    plptex(lx + dx, p.accuracy_db, 1.0, 0.0, right_half ? 1.0 : 0.0,
           plplot_text(p.label, kMaxLabelBytes).c_str());
  }

  // Filled circles of kChartMarkerRadiusPx (a polygon in world coordinates), outlined.
  const double rx = kChartMarkerRadiusPx / f.px_per_lx(), ry = kChartMarkerRadiusPx / f.px_per_y();
  std::vector<PLFLT> cx(kCircleSegments + 1), cy(kCircleSegments + 1);
  for (size_t i = 0; i < points.size(); ++i) {
    const double lx = std::log10(points[i].ms_per_frame), y = points[i].accuracy_db;
    for (int k = 0; k <= kCircleSegments; ++k) {
      const double a = 2.0 * std::numbers::pi * k / kCircleSegments;
      cx[size_t(k)] = lx + rx * std::cos(a);
      cy[size_t(k)] = y + ry * std::sin(a);
    }
    plcol0(kColPalette + int(i % kPalette.size()));
    plfill(kCircleSegments, cx.data(), cy.data());
    plcol0(kColOutline);
    plline(kCircleSegments + 1, cx.data(), cy.data());
  }
}

}  // namespace

glm::ivec3 chart_marker_color(int i) {
  const auto& c =
      kPalette[size_t(((i % int(kPalette.size())) + int(kPalette.size())) % int(kPalette.size()))];
  return {c[0], c[1], c[2]};
}

Status write_chart(const fs::path& file, const std::vector<ChartPoint>& points,
                   const ChartOptions& options, ChartLayout* layout) {
  const std::string name = file.string();
  if (points.empty()) return make_error(name, "", "no points to chart");
  for (size_t i = 0; i < points.size(); ++i) {
    const auto& p = points[i];
    const std::string field = "points[" + std::to_string(i) + "] (" + p.label + ")";
    if (!finite_positive(p.ms_per_frame))
      return make_error(name, field, "ms per frame is not a finite number > 0");
    if (!std::isfinite(p.accuracy_db)) return make_error(name, field, "accuracy is not finite");
  }
  if (options.width < kMinWidth || options.width > kMaxSize || options.height < kMinHeight ||
      options.height > kMaxSize)
    return make_error(name, "",
                      "chart size " + std::to_string(options.width) + " x " +
                          std::to_string(options.height) + " is outside " +
                          std::to_string(kMinWidth) + ".." + std::to_string(kMaxSize) + " x " +
                          std::to_string(kMinHeight) + ".." + std::to_string(kMaxSize));

  const Frame frame = make_frame(points, options);

  // Absolute once, so that the temporary and the rename use one directory whatever happens to
  // the current directory meanwhile.
  std::error_code ec;
  const fs::path target = fs::absolute(file, ec);
  if (ec) return make_error(name, "", "cannot resolve the path: " + ec.message());
  const fs::path tmp = lightfield::temporary_sibling(target);

  // The file is created here and handed to PLplot as an open stream: PLplot never opens a file by
  // name (it retries and then exits the process when it cannot, and treats "%n" in a name as a
  // family-file pattern).
  const int fd = ::open(tmp.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return make_error(name, "", std::string("cannot create: ") + std::strerror(errno));
  auto fail = [&](const std::string& why) -> Status {
    ::close(fd);
    ::unlink(tmp.c_str());
    return make_error(name, "", why);
  };
  const int fd2 = ::fcntl(fd, F_DUPFD_CLOEXEC, 0);
  FILE* stream = fd2 >= 0 ? ::fdopen(fd2, "wb") : nullptr;
  if (!stream) {
    const std::string why = std::strerror(errno);
    if (fd2 >= 0) ::close(fd2);
    return fail("cannot open for writing: " + why);
  }

  {
    static std::mutex plplot_mutex;  // PLplot's state (current stream, driver table) is global
    std::lock_guard<std::mutex> lock(plplot_mutex);
    pin_plplot_data_dir();
    if (!pngcairo_available()) {
      std::fclose(stream);
      return fail("PLplot's pngcairo device is missing (Debian package plplot-driver-cairo)");
    }
    PLINT strm = -1;
    plmkstrm(&strm);
    if (strm < 0) {
      std::fclose(stream);
      return fail("PLplot cannot create a new stream");
    }
    // Colours before plinit so that the background is white from the first pixel.
    std::array<PLINT, kNumCmap0> r{}, g{}, b{};
    auto set = [&](int i, int rr, int gg, int bb) {
      r[size_t(i)] = rr, g[size_t(i)] = gg, b[size_t(i)] = bb;
    };
    set(kColBackground, 255, 255, 255);
    set(kColInk, 0, 0, 0);
    set(kColGrid, 222, 222, 222);
    set(kColFront, 70, 70, 70);
    set(kColOutline, 25, 25, 25);
    for (size_t i = 0; i < kPalette.size(); ++i)
      set(kColPalette + int(i), kPalette[i][0], kPalette[i][1], kPalette[i][2]);
    plscmap0(r.data(), g.data(), b.data(), kNumCmap0);
    plsdev("pngcairo");
    plsfile(stream);                                           // closed by PLplot at plend1
    plspage(kDpi, kDpi, options.width, options.height, 0, 0);  // fixed DPI: text size in pixels
    plsfam(0, 0, 0);
    plinit();
    draw(points, options, frame);
    plend1();
  }

  const std::string bad = check_png(fd, options.width, options.height);
  if (!bad.empty()) return fail(bad);
  if (::fsync(fd) != 0) return fail(std::string("write failed: ") + std::strerror(errno));
  if (::close(fd) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    return make_error(name, "", "write failed: " + why);
  }
  // fsync'd above, through fd; renamed to the path as given, so that errors name it.
  if (Status s = lightfield::replace_with_temporary(tmp, file, /*sync=*/false); !s) return s;

  if (layout) {
    layout->pixel.clear();
    for (const auto& p : points)
      layout->pixel.push_back(frame.pixel(std::log10(p.ms_per_frame), p.accuracy_db));
  }
  return Status::success();
}

std::vector<int> pareto_front(const std::vector<ChartPoint>& points) {
  auto valid = [](const ChartPoint& p) {
    return finite_positive(p.ms_per_frame) && std::isfinite(p.accuracy_db);
  };
  std::vector<int> front;
  for (int i = 0; i < int(points.size()); ++i) {
    const auto& p = points[size_t(i)];
    if (!valid(p)) continue;
    bool dominated = false;
    for (int j = 0; j < int(points.size()) && !dominated; ++j) {
      const auto& q = points[size_t(j)];
      if (j == i || !valid(q)) continue;
      dominated = q.ms_per_frame <= p.ms_per_frame && q.accuracy_db >= p.accuracy_db &&
                  (q.ms_per_frame < p.ms_per_frame || q.accuracy_db > p.accuracy_db);
    }
    if (!dominated) front.push_back(i);
  }
  std::stable_sort(front.begin(), front.end(), [&](int a, int b) {
    return points[size_t(a)].ms_per_frame < points[size_t(b)].ms_per_frame;
  });
  return front;
}

}  // namespace vlight::eval
