// OpenEXR read and written by vlight itself (exr_file.h, issue 14): what it writes reads back
// the same through OpenImageIO (the reference), and what it reads — its own fast path for the
// ZIP files it writes, OpenEXR for the rest — matches OpenImageIO's reading, for every size of
// chunk (1 to 33 rows, ZIP's 16-row chunks cut anywhere), 1 to 9 channels, compressible and
// incompressible (stored raw) data, float files; damaged files are errors, never a crash.
#include "vlight/lightfield/exr_file.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>

#include "lightfield_fixtures.h"
#include "vlight/lightfield/image.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
namespace fs = std::filesystem;

std::vector<float> oiio_read(const fs::path& file, int* w, int* h, int* c) {
  auto in = OIIO::ImageInput::open(file.string());
  EXPECT_TRUE(in) << file;
  if (!in) return {};
  *w = in->spec().width, *h = in->spec().height, *c = in->spec().nchannels;
  std::vector<float> v(size_t(*w) * *h * *c);
  EXPECT_TRUE(in->read_image(0, 0, 0, *c, OIIO::TypeDesc::FLOAT, v.data()));
  return v;
}

TEST(ExrFile, WhatItWritesAndReadsAgreesWithOpenImageIO) {
  TempDir dir;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 4.0f);
  int cases = 0;
  for (int channels : {1, 3, 4, 9})
    for (auto [w, h] : {std::pair{1, 1}, {7, 15}, {5, 16}, {13, 17}, {33, 33}})
      for (bool noise : {false, true})
        for (ExrPixelType type : {ExrPixelType::kHalf, ExrPixelType::kFloat}) {
          Image img(w, h, channels);
          for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
              for (int c = 0; c < channels; ++c)
                img.at(x, y, c) = noise ? u(rng) : 0.25f * c + 0.01f * float(x + y);
          std::string name = std::to_string(cases++);  // not "i" + ...: GCC 12's -Wrestrict
          name += ".exr";
          const fs::path f = dir / name;
          ASSERT_TRUE(write_exr(f, img, type).ok());
          int ow = 0, oh = 0, oc = 0;
          const std::vector<float> ref = oiio_read(f, &ow, &oh, &oc);
          ASSERT_EQ(ow, w);
          ASSERT_EQ(oh, h);
          ASSERT_EQ(oc, channels);
          auto back = read_image(f);
          ASSERT_TRUE(back.ok()) << back.message();
          EXPECT_EQ(back->pixels, ref) << f;
          // Half-float reads, from memory (as the package reads its files), agree too.
          std::ifstream in(f, std::ios::binary);
          const std::string bytes((std::istreambuf_iterator<char>(in)), {});
          auto half = decode_exr_half(f.string(), bytes.data(), bytes.size());
          ASSERT_TRUE(half.ok()) << half.message();
          ASSERT_EQ(half->pixels.size(), ref.size());
          for (size_t i = 0; i < ref.size(); ++i)
            ASSERT_EQ(half->pixels[i], float_to_half(ref[i])) << f << " " << i;
        }
  // The named channels of a model file, read in any order asked.
  const fs::path named = dir / "named.exr";
  std::vector<uint16_t> data(4 * 3 * 3);
  for (size_t i = 0; i < data.size(); ++i) data[i] = float_to_half(float(i));
  ASSERT_TRUE(write_exr_channels(named, 4, 3, {"q01", "q00", "b.R"}, ExrType::kHalf, data.data(),
                                 ExrType::kHalf, {{"vlight:model", "x"}})
                  .ok());
  auto header = read_exr_header(named);
  ASSERT_TRUE(header.ok());
  EXPECT_EQ(header->strings.at("vlight:model"), "x");
  std::ifstream in(named, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::vector<uint16_t> got(data.size());
  ASSERT_TRUE(decode_exr_pixels("named", bytes.data(), bytes.size(), *header, {"b.R", "q00", "q01"},
                                ExrType::kHalf, got.data())
                  .ok());
  for (size_t p = 0; p < 12; ++p) {
    EXPECT_EQ(got[p * 3 + 0], data[p * 3 + 2]);
    EXPECT_EQ(got[p * 3 + 1], data[p * 3 + 1]);
    EXPECT_EQ(got[p * 3 + 2], data[p * 3 + 0]);
  }
  EXPECT_FALSE(decode_exr_pixels("named", bytes.data(), bytes.size(), *header, {"nope"},
                                 ExrType::kHalf, got.data())
                   .ok());
}

// The span conversions (F16C where the CPU has it; the test runs again under
// VLIGHT_PORTABLE_KERNELS) agree with the scalar ones bit for bit (NaN: a NaN): every half, and
// floats around every rounding boundary, beyond the half range, subnormal, infinite and NaN.
TEST(ExrFile, SpanConversionsAgreeWithTheScalarOnes) {
  std::vector<uint16_t> halves(65536 + 3);  // every half, and a tail that is not 8 long
  for (size_t i = 0; i < halves.size(); ++i) halves[i] = uint16_t(i * 40503u);
  std::vector<float> floats(halves.size());
  half_to_float(halves.data(), halves.size(), floats.data());
  for (size_t i = 0; i < halves.size(); ++i) {
    const float want = half_to_float(halves[i]);
    if (std::isnan(want))
      ASSERT_TRUE(std::isnan(floats[i])) << i;
    else
      ASSERT_EQ(floats[i], want) << i;
  }
  std::vector<float> in;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (uint32_t h = 0; h < 0x7c00; h += 7) {  // each half, halfway to the next, and just off
    const float a = half_to_float(uint16_t(h)), b = half_to_float(uint16_t(h + 1));
    for (float f :
         {a, 0.5f * (a + b), std::nextafter(0.5f * (a + b), a), std::nextafter(0.5f * (a + b), b)})
      in.insert(in.end(), {f, -f});
  }
  for (int i = 0; i < 1000; ++i) in.push_back(u(rng) * 70000.0f);
  for (float f :
       {65504.0f, 65519.0f, 65520.0f, 1e9f, 1e-9f, 1e-30f, std::numeric_limits<float>::infinity(),
        std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::denorm_min()})
    in.insert(in.end(), {f, -f});
  in.push_back(1.0f);  // a tail
  std::vector<uint16_t> out(in.size());
  float_to_half(in.data(), in.size(), out.data());
  for (size_t i = 0; i < in.size(); ++i) {
    const uint16_t want = float_to_half(in[i]);
    if (std::isnan(in[i]))
      ASSERT_TRUE((out[i] & 0x7c00) == 0x7c00 && (out[i] & 0x3ff) != 0) << i;
    else
      ASSERT_EQ(out[i], want) << in[i];
  }
}

TEST(ExrFile, DamagedFilesAreErrorsNamingTheFile) {
  TempDir dir;
  Image img(40, 37, 3);
  for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = float(i % 97) / 97.0f;
  const fs::path f = dir / "a.exr";
  ASSERT_TRUE(write_exr(f, img).ok());
  std::ifstream in(f, std::ios::binary);
  const std::vector<char> good((std::istreambuf_iterator<char>(in)), {});
  std::mt19937 rng(9);
  for (int k = 0; k < 300; ++k) {
    std::vector<char> bad = good;
    if (k % 3 == 0) {
      bad.resize(size_t(rng() % good.size()));  // truncated
    } else {
      for (int j = 0; j < 1 + k % 5; ++j) bad[rng() % bad.size()] = char(rng());  // flipped bytes
    }
    auto r = decode_exr("a.exr", bad.data(), bad.size());
    if (!r.ok()) {
      EXPECT_EQ(r.message().rfind("a.exr: ", 0), 0u) << r.message();
    }
  }
  EXPECT_FALSE(decode_exr("a.exr", good.data(), 3).ok());
}

// OpenEXR reads a channel list to its empty name and a fixed-size value by its type, whatever
// the attribute's size says, and allocates what the content claims: a header whose sizes and
// contents disagree is refused before OpenEXR sees it, naming the attribute (the fuzzer's
// 592-byte file, tests/fuzz/corpus/exr/chlist-longer-than-its-size.exr, made OpenEXR allocate
// 2 GB).
TEST(ExrFile, AttributesWhoseSizeAndContentDisagreeAreRefused) {
  TempDir dir;
  Image img(8, 5, 3, 0.5f);
  const fs::path f = dir / "a.exr";
  ASSERT_TRUE(write_exr(f, img).ok());
  std::ifstream in(f, std::ios::binary);
  const std::vector<char> good((std::istreambuf_iterator<char>(in)), {});
  ASSERT_TRUE(decode_exr("a.exr", good.data(), good.size()).ok());
  auto size_field = [&](const std::string& attribute_and_kind) {
    const auto it =
        std::search(good.begin(), good.end(), attribute_and_kind.begin(), attribute_and_kind.end());
    EXPECT_NE(it, good.end()) << attribute_and_kind;
    return size_t(it - good.begin()) + attribute_and_kind.size();
  };
  const std::pair<std::string, std::string> cases[] = {
      {std::string("channels\0chlist\0", 16), "channels (chlist"},
      {std::string("compression\0compression\0", 24), "compression (compression"},
  };
  for (const auto& [field, named] : cases) {
    std::vector<char> bad = good;
    int32_t bytes;
    const size_t at = size_field(field);
    std::memcpy(&bytes, bad.data() + at, 4);
    bytes += 1;  // one byte more than its content: OpenEXR would read on from elsewhere
    std::memcpy(bad.data() + at, &bytes, 4);
    auto r = decode_exr("a.exr", bad.data(), bad.size());
    ASSERT_FALSE(r.ok()) << named;
    EXPECT_EQ(r.message().rfind("a.exr: header attribute " + named, 0), 0u) << r.message();
  }
}

}  // namespace
}  // namespace vlight::test
