// .ptm (PTM_1.2 LRGB and RGB) and .rti (#HSH1.2): files written by hand from the format, round
// trips through the writers, row order, and every malformed header field.
#include "vlight/interop/rti_formats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>

#include "test_support.h"
#include "vlight/lightfield/file_io.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
using namespace vlight::interop;

std::string read_all(const std::filesystem::path& f) {
  std::ifstream in(f, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A display-space model with random coefficients, a positive constant term and one colour per
// pixel shared by all terms (what an LRGB file holds exactly).
FittedModel random_model(const char* name, int w, int h, unsigned seed) {
  FittedModel m;
  m.spec = *parse_model_spec(name);
  m.space = FitSpace::kDisplay;
  m.width = w;
  m.height = h;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f), k(0.3f, 1.0f);
  const int constant = m.spec.basis == ModelSpec::Basis::kPtm ? 5 : 0;
  std::vector<float> chroma(size_t(w) * h * 3);
  for (float& c : chroma) c = k(rng);
  for (int t = 0; t < m.spec.terms(); ++t) {
    HalfImage p;
    p.width = w;
    p.height = h;
    p.channels = 3;
    std::vector<float> base(size_t(w) * h);
    for (float& b : base) b = u(rng) + (t == constant ? (constant ? 0.6f : 1.4f) : 0.0f);
    for (size_t i = 0; i < base.size(); ++i)
      for (int c = 0; c < 3; ++c) p.pixels.push_back(float_to_half(base[i] * chroma[i * 3 + c]));
    m.planes.push_back(p);
  }
  return m;
}

// PSNR between two models' renders over a set of lights, in display units (peak 1).
double render_psnr(const FittedModel& a, const FittedModel& b) {
  double se = 0;
  size_t n = 0;
  for (const glm::dvec3& l :
       {glm::dvec3(0, 0, 1), glm::dvec3(0.5, 0.2, 0.84), glm::dvec3(-0.3, -0.6, 0.74)}) {
    Image x, y;
    a.evaluate(glm::normalize(l), glm::dvec3(1.0), &x);
    b.evaluate(glm::normalize(l), glm::dvec3(1.0), &y);
    for (size_t j = 0; j < x.size(); ++j) {
      const double d = srgb_encode(x.pixels[j]) - srgb_encode(y.pixels[j]);
      se += d * d;
      ++n;
    }
  }
  return se == 0 ? 200.0 : 10 * std::log10(double(n) / se);
}

// Per the PTM 1.2 layout: a 2x1 RGB PTM, written byte by byte.
TEST(PtmFormat, ReadsAHandWrittenRgbFile) {
  TempDir dir;
  std::string f = "PTM_1.2\nPTM_FORMAT_RGB\n2 1\n1 1 1 1 1 2\n0 0 0 0 0 10 \n";
  // Blocks R, G, B; 6 bytes per pixel; one row. Pixel 0: c1 byte 60 -> (60 - 10) * 2 = 100.
  for (int ch = 0; ch < 3; ++ch)
    for (int p = 0; p < 2; ++p) {
      const uint8_t b[6] = {0, 0, 0, uint8_t(p == 1 ? 51 : 0), 0, uint8_t(60 + ch)};
      f.append(reinterpret_cast<const char*>(b), 6);
    }
  ASSERT_TRUE(write_file_atomic(dir / "a.ptm", f).ok());
  EXPECT_TRUE(is_rti_model_file(dir / "a.ptm"));
  auto m = read_rti_model(dir / "a.ptm");
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->spec.name(), "ptm");
  EXPECT_EQ(m->width, 2);
  EXPECT_EQ(m->height, 1);
  // Overhead light (lu = lv = 0): c1 only, in 0..255 units -> display 0..1.
  Image out;
  m->evaluate({0, 0, 1}, glm::dvec3(1.0), &out);
  EXPECT_NEAR(srgb_encode(out.at(0, 0, 0)), 100.0 / 255, 2e-3);
  EXPECT_NEAR(srgb_encode(out.at(0, 0, 2)), 104.0 / 255, 2e-3);
  // Pixel 1 has a cu coefficient of 51 * 1 = 51: at lu = 0.5 it adds 25.5.
  m->evaluate(glm::normalize(glm::dvec3(0.5, 0, std::sqrt(0.75))), glm::dvec3(1.0), &out);
  EXPECT_NEAR(srgb_encode(out.at(1, 0, 0)), (100.0 + 25.5) / 255, 3e-3);
}

TEST(PtmFormat, ReadsAHandWrittenLrgbFileBottomRowFirst) {
  TempDir dir;
  std::string f = "PTM_1.2\r\nPTM_FORMAT_LRGB\r\n1\r\n2\r\n1 1 1 1 1 1\r\n0 0 0 0 0 0\r\n";
  // Luminance block (rows bottom to top): bottom pixel L = 255, top pixel L = 128.
  const uint8_t lum[12] = {0, 0, 0, 0, 0, 255, 0, 0, 0, 0, 0, 128};
  const uint8_t rgb[6] = {255, 0, 0, 0, 255, 0};  // bottom red, top green
  f.append(reinterpret_cast<const char*>(lum), 12);
  f.append(reinterpret_cast<const char*>(rgb), 6);
  ASSERT_TRUE(write_file_atomic(dir / "b.ptm", f).ok());
  auto m = read_rti_model(dir / "b.ptm");
  ASSERT_TRUE(m.ok()) << m.message();
  Image out;
  m->evaluate({0, 0, 1}, glm::dvec3(1.0), &out);
  // Image row 0 is the top: green at half luminance.
  EXPECT_NEAR(srgb_encode(out.at(0, 0, 1)), 128.0 / 255, 2e-3);
  EXPECT_NEAR(out.at(0, 0, 0), 0.0, 1e-6);
  EXPECT_NEAR(srgb_encode(out.at(0, 1, 0)), 1.0, 2e-3);
  EXPECT_NEAR(out.at(0, 1, 1), 0.0, 1e-6);
}

TEST(HshFormat, ReadsAHandWrittenFileTopRowFirst) {
  TempDir dir;
  std::string f = "#HSH1.2\r\n# a comment\r\n3\r\n1 2 3\r\n4 2 1\r\n";
  const float scale[4] = {2.0f, 1, 1, 1}, bias[4] = {0.0f, 0, 0, 0};
  f.append(reinterpret_cast<const char*>(scale), sizeof(scale));
  f.append(reinterpret_cast<const char*>(bias), sizeof(bias));
  // Per pixel: R terms, G terms, B terms. Top pixel: R's first term 255 (-> 2.0).
  for (int p = 0; p < 2; ++p)
    for (int ch = 0; ch < 3; ++ch) {
      const uint8_t b[4] = {uint8_t(p == 0 && ch == 0 ? 255 : 0), 0, 0, 0};
      f.append(reinterpret_cast<const char*>(b), 4);
    }
  ASSERT_TRUE(write_file_atomic(dir / "c.rti", f).ok());
  auto m = read_rti_model(dir / "c.rti");
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->spec.name(), "hsh:2");
  Image out;
  m->evaluate({0, 0, 1}, glm::dvec3(1.0), &out);
  // Term 0 is the constant 1 / sqrt(2 pi): display value 2 / sqrt(2 pi) = 0.798.
  EXPECT_NEAR(srgb_encode(out.at(0, 0, 0)), 2.0 / std::sqrt(2 * M_PI), 2e-3);
  EXPECT_EQ(out.at(0, 1, 0), 0.0f);
}

TEST(PtmFormat, RoundTripsRgbAndLrgb) {
  TempDir dir;
  const FittedModel m = random_model("ptm", 13, 7, 1);
  ASSERT_TRUE(write_ptm(dir / "rgb.ptm", m, PtmFormat::kRgb).ok());
  auto rgb = read_rti_model(dir / "rgb.ptm");
  ASSERT_TRUE(rgb.ok()) << rgb.message();
  EXPECT_EQ(rgb->width, 13);
  EXPECT_EQ(rgb->height, 7);
  const double rgb_db = render_psnr(m, *rgb);
  std::printf("PTM RGB round trip: %.1f dB (display units)\n", rgb_db);
  EXPECT_GT(rgb_db, 55.0);  // measured 62.1 dB
  // LRGB keeps one colour per pixel: exact (to quantisation) when the model has one.
  const FittedModel grey = random_model("ptm", 13, 7, 2);
  ASSERT_TRUE(write_ptm(dir / "lrgb.ptm", grey, PtmFormat::kLrgb).ok());
  auto lrgb = read_rti_model(dir / "lrgb.ptm");
  ASSERT_TRUE(lrgb.ok()) << lrgb.message();
  const double lrgb_db = render_psnr(grey, *lrgb);
  std::printf("PTM LRGB round trip: %.1f dB (display units)\n", lrgb_db);
  EXPECT_GT(lrgb_db, 55.0);  // measured 61.6 dB
  const std::string bytes = read_all(dir / "lrgb.ptm");
  EXPECT_EQ(bytes.rfind("PTM_1.2\nPTM_FORMAT_LRGB\n13\n7\n", 0), 0u);
  // A second write of the same model gives the same bytes.
  ASSERT_TRUE(write_ptm(dir / "lrgb2.ptm", grey, PtmFormat::kLrgb).ok());
  EXPECT_EQ(read_all(dir / "lrgb2.ptm"), bytes);
}

TEST(PtmFormat, WritesRowsBottomToTop) {
  TempDir dir;
  FittedModel m = random_model("ptm", 1, 2, 3);
  for (auto& p : m.planes) std::fill(p.pixels.begin(), p.pixels.end(), float_to_half(0.0f));
  // Constant term: top row 0.2, bottom row 0.8 (display units).
  for (int c = 0; c < 3; ++c) {
    m.planes[5].pixels[c] = float_to_half(0.2f);
    m.planes[5].pixels[3 + c] = float_to_half(0.8f);
  }
  ASSERT_TRUE(write_ptm(dir / "r.ptm", m, PtmFormat::kRgb).ok());
  const std::string bytes = read_all(dir / "r.ptm");
  const size_t payload = bytes.size() - 3 * 2 * 6;
  // First pixel in the file is the bottom row: its c1 byte is the larger.
  EXPECT_GT(uint8_t(bytes[payload + 5]), uint8_t(bytes[payload + 6 + 5]));
}

TEST(HshFormat, RoundTripsEveryOrder) {
  TempDir dir;
  for (const char* name : {"hsh:2", "hsh:3", "hsh:4"}) {
    SCOPED_TRACE(name);
    const FittedModel m = random_model(name, 11, 6, 4);
    ASSERT_TRUE(write_hsh(dir / "h.rti", m).ok());
    const std::string bytes = read_all(dir / "h.rti");
    const std::string header = "#HSH1.2\n3\n11 6 3\n" + std::to_string(m.spec.terms()) + " 2 1\n";
    EXPECT_EQ(bytes.rfind(header, 0), 0u);
    EXPECT_EQ(bytes.size(), header.size() + 8 * m.spec.terms() + 11 * 6 * 3 * m.spec.terms());
    auto back = read_rti_model(dir / "h.rti");
    ASSERT_TRUE(back.ok()) << back.message();
    EXPECT_EQ(back->spec.name(), name);
    const double db = render_psnr(m, *back);
    std::printf("HSH %s round trip: %.1f dB (display units)\n", name, db);
    EXPECT_GT(db, 55.0);  // measured 64.7-65.9 dB
  }
}

TEST(RtiFormats, WritersRefuseModelsTheyCannotHold) {
  TempDir dir;
  FittedModel hsh = random_model("hsh:3", 4, 4, 5);
  EXPECT_FALSE(write_ptm(dir / "x.ptm", hsh, PtmFormat::kRgb).ok());
  FittedModel ptm = random_model("ptm", 4, 4, 6);
  EXPECT_FALSE(write_hsh(dir / "x.rti", ptm).ok());
  ptm.space = FitSpace::kLinear;
  auto s = write_ptm(dir / "x.ptm", ptm, PtmFormat::kRgb);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("display"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "x.ptm"));
}

// Each malformed field is reported by name; none crashes.
TEST(RtiFormats, MalformedFilesNameTheField) {
  const std::string ptm_ok =
      "PTM_1.2\nPTM_FORMAT_RGB\n1 1\n1 1 1 1 1 1\n0 0 0 0 0 0\n" + std::string(18, 'x');
  ASSERT_TRUE(parse_ptm(ptm_ok, "f.ptm").ok());
  struct Case {
    std::string bytes, field;
  };
  const std::vector<Case> ptm_cases = {
      {"PTM_1.1\nPTM_FORMAT_RGB\n", "version"},
      {"PTM_1.2\nPTM_FORMAT_JPEG_LRGB\n1 1\n", "format"},
      {"PTM_1.2\n", "format"},
      {"PTM_1.2\nPTM_FORMAT_RGB\n0 5\n1 1 1 1 1 1\n0 0 0 0 0 0\n", "size"},
      {"PTM_1.2\nPTM_FORMAT_RGB\n100000 100000\n1 1 1 1 1 1\n0 0 0 0 0 0\n", "size"},
      {"PTM_1.2\nPTM_FORMAT_RGB\nw 1\n", "size"},
      {"PTM_1.2\nPTM_FORMAT_RGB\n1 1\n1 1 nan 1 1 1\n0 0 0 0 0 0\n", "scale 2"},
      {"PTM_1.2\nPTM_FORMAT_RGB\n1 1\n1 1 1 1 1 1\n0 0 0 0.5 0 0\n", "bias 3"},
      {"PTM_1.2\nPTM_FORMAT_RGB\n1 1\n1 1 1 1 1 1\n-9223372036854775808 0 0 0 0 0\n", "bias 0"},
      {"PTM_1.2\nPTM_FORMAT_RGB\n1 1\n1 1 1 1e30 1 1\n0 0 0 0 0 0\n" + std::string(18, 'x'),
       "scale 3"},
      {"PTM_1.2\nPTM_FORMAT_RGB\n1 1\n1 1 1 1 1 1\n0 0 0 0 0 0 x", "header"},
      {"PTM_1.2\nPTM_FORMAT_RGB\n1 1\n1 1 1 1 1 1\n0 0 0 0 0 0\n" + std::string(17, 'x'),
       "truncated"},
  };
  for (const auto& c : ptm_cases) {
    auto r = parse_ptm(c.bytes, "f.ptm");
    ASSERT_FALSE(r.ok()) << c.bytes;
    EXPECT_EQ(r.message().rfind("f.ptm: ", 0), 0u) << r.message();
    EXPECT_NE(r.message().find(c.field), std::string::npos) << r.message();
  }
  auto floats = [](std::vector<float> v) {
    return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
  };
  const std::string hsh_head = "#HSH1.2\n3\n1 1 3\n4 2 1\n";
  ASSERT_TRUE(
      parse_hsh(hsh_head + floats({1, 1, 1, 1, 0, 0, 0, 0}) + std::string(12, 'x'), "f.rti").ok());
  const std::vector<Case> hsh_cases = {
      {"#HSH1.1\n", "version"},
      {"#HSH1.2\n# only comments\n", "header"},
      {"#HSH1.2\n2\n1 1 3\n4 2 1\n", "file type"},
      {"#HSH1.2\n3\n1 1 4\n4 2 1\n", "bands"},
      {"#HSH1.2\n3\n1 x 3\n4 2 1\n", "size"},
      {"#HSH1.2\n3\n1 1 3\n5 2 1\n", "terms"},
      {"#HSH1.2\n3\n1 1 3\n4 2 2\n", "element size"},
      {hsh_head + floats({1, 1}), "truncated"},
      {hsh_head + floats({1, 1, NAN, 1, 0, 0, 0, 0}) + std::string(12, 'x'), "scale and bias 2"},
      {hsh_head + floats({1, 1, 1, 1e6f, 0, 0, 0, 0}) + std::string(12, 'x'), "scale and bias 3"},
      {hsh_head + floats({1, 1, 1, 1, 0, 0, 0, 0}) + std::string(11, 'x'), "coefficients"},
  };
  for (const auto& c : hsh_cases) {
    auto r = parse_hsh(c.bytes, "f.rti");
    ASSERT_FALSE(r.ok()) << c.field;
    EXPECT_NE(r.message().find(c.field), std::string::npos) << r.message();
  }
  TempDir dir;
  ASSERT_TRUE(write_file_atomic(dir / "n.ptm", "hello\n").ok());
  auto r = read_rti_model(dir / "n.ptm");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("not a PTM"), std::string::npos);
  EXPECT_FALSE(read_rti_model(dir / "absent.ptm").ok());
  EXPECT_FALSE(is_rti_model_file(dir / "absent.ptm"));
}

}  // namespace
}  // namespace vlight::test
