// The neural model without libtorch (issue 18): its decoder against a double-precision
// reference, its model file's round trip, and damaged files refused naming the field. (Against
// libtorch's own forward pass: vlight-neural-train measures it, tests/neural.)
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "test_support.h"
#include "vlight/lightfield/reflectance_model.h"

namespace vlight::lightfield {
namespace {

// Random layers of the given widths, of a trained network's scale.
std::vector<NeuralLayer> random_layers(const std::vector<int>& widths, std::mt19937& rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<NeuralLayer> layers;
  for (size_t i = 0; i + 1 < widths.size(); ++i) {
    NeuralLayer l;
    l.in = widths[i];
    l.out = widths[i + 1];
    const float s = 1.0f / std::sqrt(float(l.in));
    for (int e = 0; e < l.in * l.out; ++e) l.weights.push_back(s * g(rng));
    for (int e = 0; e < l.out; ++e) l.bias.push_back(0.1f * g(rng));
    layers.push_back(l);
  }
  return layers;
}

// A NeuralRTI-sized model (9 codes, decoder 11-50-50-50-3) of w x h pixels, random weights of
// a trained network's scale.
FittedModel random_model(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  FittedModel m;
  m.spec = *parse_model_spec("neural");
  m.space = FitSpace::kDisplay;
  m.width = w;
  m.height = h;
  NeuralNet& n = m.neural;
  n.code_size = 9;
  for (int j = 0; j < 9; ++j) {
    n.code_scale.push_back(0.01f + 0.001f * float(j));
    n.code_bias.push_back(-1.0f + 0.1f * float(j));
  }
  n.codes.resize(size_t(w) * h * 9);
  for (uint8_t& c : n.codes) c = uint8_t(rng() & 0xff);
  const int widths[] = {11, 50, 50, 50, 3};
  for (int i = 0; i < 4; ++i) {
    NeuralLayer l;
    l.in = widths[i];
    l.out = widths[i + 1];
    const float s = 1.0f / std::sqrt(float(l.in));
    for (int e = 0; e < l.in * l.out; ++e) l.weights.push_back(s * g(rng));
    for (int e = 0; e < l.out; ++e) l.bias.push_back(0.1f * g(rng));
    n.decoder.push_back(l);
  }
  n.training = {12, 4000, 7, 3.5, 31.25};
  return m;
}

// Pixel p's RGB for light (lu, lv), in double precision (the student's with `student`).
std::array<double, 3> reference(const NeuralNet& n, size_t p, double lu, double lv,
                                bool student = false) {
  std::vector<double> x;
  for (int j = 0; j < n.code_size; ++j)
    x.push_back(double(n.code_scale[j]) * n.codes[p * n.code_size + j] + n.code_bias[j]);
  if (n.light_input == NeuralLightInput::kCubic) {
    const double u = lu, v = lv, z = std::sqrt(1 - u * u - v * v);
    for (double t : {u, v, z, u * u, v * v, u * v, u * z, v * z, u * u * u, v * v * v, u * u * v,
                     u * v * v, u * u * z, v * v * z, u * v * z, z * z})
      x.push_back(t);
  } else {
    x.push_back(lu);
    x.push_back(lv);
  }
  const std::vector<NeuralLayer>& layers = student ? n.student : n.decoder;
  for (size_t li = 0; li < layers.size(); ++li) {
    const NeuralLayer& l = layers[li];
    std::vector<double> y(size_t(l.out));
    for (int o = 0; o < l.out; ++o) {
      double a = l.bias[o];
      for (int i = 0; i < l.in; ++i) a += double(l.weights[size_t(o) * l.in + i]) * x[i];
      y[o] = li + 1 < layers.size() && a < 0 ? std::expm1(a) : a;
    }
    x = y;
  }
  return {x[0], x[1], x[2]};
}

TEST(NeuralModel, TheDecoderMatchesADoublePrecisionReference) {
  const FittedModel m = random_model(37, 5, 1);  // 185 pixels: batches of 32 and a tail
  const size_t pixels = 37 * 5;
  double worst = 0;
  for (auto [lu, lv] : {std::pair{0.0, 0.0}, {0.5, -0.3}, {-0.9, 0.1}}) {
    std::vector<float> out(pixels * 3, -7.0f);
    m.neural.decode(lu, lv, 0, pixels, out.data());
    for (size_t p = 0; p < pixels; ++p) {
      const auto r = reference(m.neural, p, lu, lv);
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(out[p * 3 + c] - r[c]));
    }
    // A sub-range writes only its own pixels.
    std::vector<float> part(pixels * 3, -7.0f);
    m.neural.decode(lu, lv, 40, 77, part.data() + 40 * 3);
    for (size_t e = 0; e < part.size(); ++e)
      if (e < 40 * 3 || e >= 77 * 3) {
        ASSERT_EQ(part[e], -7.0f) << e;
      } else {
        ASSERT_FLOAT_EQ(part[e], out[e]) << e;
      }
  }
  EXPECT_LT(worst, 2e-5);  // float32 over 5.7k multiply-adds a pixel
}

// vlight's default network: 16 cubic light terms, and a student decoder beside the teacher.
TEST(NeuralModel, CubicLightTermsAndTheStudentMatchTheReference) {
  test::TempDir dir;
  FittedModel m = random_model(33, 3, 6);
  NeuralNet& n = m.neural;
  n.light_input = NeuralLightInput::kCubic;
  std::mt19937 rng(9);
  n.decoder = random_layers({25, 50, 50, 50, 3}, rng);
  n.student = random_layers({25, 16, 16, 3}, rng);
  n.training.student_heldout_psnr_db = 30.5;
  ASSERT_EQ(n.problem(99), "");
  const size_t pixels = 99;
  for (bool student : {false, true}) {
    double worst = 0;
    std::vector<float> out(pixels * 3);
    n.decode(0.4, 0.3, 0, pixels, out.data(), student);
    for (size_t p = 0; p < pixels; ++p) {
      const auto r = reference(n, p, 0.4, 0.3, student);
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(out[p * 3 + c] - r[c]));
    }
    EXPECT_LT(worst, 2e-5) << student;
  }
  // The file keeps both decoders and the light terms; the student is chosen by name.
  ASSERT_TRUE(write_model_exr(dir / "s.exr", m).ok());
  auto r = read_model_exr(dir / "s.exr");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->spec.name(), "neural");
  EXPECT_EQ(r->neural.light_input, NeuralLightInput::kCubic);
  ASSERT_EQ(r->neural.student.size(), 3u);
  EXPECT_EQ(r->neural.student[1].weights, n.student[1].weights);
  EXPECT_DOUBLE_EQ(r->neural.training.student_heldout_psnr_db, 30.5);
  FittedModel teacher = *r;
  ASSERT_TRUE(use_student(&*r).ok());
  EXPECT_EQ(r->spec.name(), "neural-student");
  Image a, b;
  teacher.evaluate({0.4, 0.3, std::sqrt(0.75)}, glm::dvec3(1.0), &a);
  r->evaluate({0.4, 0.3, std::sqrt(0.75)}, glm::dvec3(1.0), &b);
  const auto ref = reference(n, 7, 0.4, 0.3, true);
  EXPECT_NEAR(b.pixels[7 * 3], srgb_decode(float(std::max(ref[0], 0.0))), 1e-4);
  EXPECT_NE(a.pixels, b.pixels);
  // What is not there, or not right, is named.
  FittedModel plain = random_model(4, 4, 7);
  plain.source = "plain.exr";
  Status none = use_student(&plain);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.message().find("plain.exr: neural-student: the model has no student"),
            std::string::npos)
      << none.message();
  NeuralNet wrong = n;
  wrong.student[0].in = 11;
  EXPECT_EQ(wrong.problem(99), "student[0].in: 25 is needed");
  wrong = n;
  wrong.light_input = NeuralLightInput::kUv;  // 11 inputs then, the decoder has 25
  EXPECT_EQ(wrong.problem(99), "decoder[0].in: 11 is needed");
}

TEST(NeuralModel, TheModelFileKeepsEverything) {
  test::TempDir dir;
  const FittedModel m = random_model(20, 12, 2);
  ASSERT_TRUE(write_model_exr(dir / "n.exr", m).ok());
  auto r = read_model_exr(dir / "n.exr");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->spec.name(), "neural");
  EXPECT_EQ(r->width, 20);
  EXPECT_EQ(r->height, 12);
  EXPECT_EQ(r->neural.codes, m.neural.codes);
  EXPECT_EQ(r->neural.code_scale, m.neural.code_scale);
  EXPECT_EQ(r->neural.code_bias, m.neural.code_bias);
  ASSERT_EQ(r->neural.decoder.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(r->neural.decoder[i].weights, m.neural.decoder[i].weights) << i;  // bit-exact
    EXPECT_EQ(r->neural.decoder[i].bias, m.neural.decoder[i].bias) << i;
  }
  EXPECT_EQ(r->neural.training.epochs, 12);
  EXPECT_EQ(r->neural.training.seed, 7u);
  EXPECT_DOUBLE_EQ(r->neural.training.heldout_psnr_db, 31.25);
  EXPECT_EQ(r->bytes(),
            size_t(20 * 12 * 9 + 9 * 2 * 4 + (11 * 50 + 50 + 2 * (50 * 50 + 50) + 50 * 3 + 3) * 4));
  // Evaluated as a model file is: the decoder, clamped at 0, decoded from display values.
  Image frame;
  r->evaluate({0.3, -0.2, 0.93}, glm::dvec3(1.0), &frame);
  const double len = std::sqrt(0.3 * 0.3 + 0.2 * 0.2 + 0.93 * 0.93);
  for (size_t p = 0; p < 240; p += 17) {
    const auto ref = reference(m.neural, p, 0.3 / len, -0.2 / len);
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(frame.pixels[p * 3 + c], srgb_decode(float(std::max(ref[c], 0.0))), 1e-4) << p;
  }
}

// More than 100 codes: OpenEXR sorts channels by name (q100 before q11); they are read by name.
TEST(NeuralModel, ManyCodesSurviveTheFilesChannelOrder) {
  test::TempDir dir;
  FittedModel m = random_model(4, 3, 4);
  NeuralNet& n = m.neural;
  n.code_size = 120;
  n.code_scale.assign(120, 0.01f);
  n.code_bias.assign(120, -0.5f);
  n.codes.resize(size_t(4 * 3 * 120));
  for (size_t e = 0; e < n.codes.size(); ++e) n.codes[e] = uint8_t((e * 37) & 0xff);
  NeuralLayer& first = n.decoder[0];
  first.in = 122;
  first.weights.assign(size_t(122) * first.out, 0.01f);
  ASSERT_EQ(n.problem(12), "");
  ASSERT_TRUE(write_model_exr(dir / "wide.exr", m).ok());
  auto r = read_model_exr(dir / "wide.exr");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->neural.codes, n.codes);
}

// `file` copied to `copy` with its vlight:neural attribute replaced (when not empty) and its
// sixth code value set to `code` (when >= 0).
void rewrite(const std::filesystem::path& file, const std::filesystem::path& copy,
             const std::string& attribute, float code = -1) {
  auto in = OIIO::ImageInput::open(file.string());
  ASSERT_TRUE(in);
  OIIO::ImageSpec spec = in->spec();
  std::vector<float> px(size_t(spec.width) * spec.height * spec.nchannels);
  ASSERT_TRUE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data()));
  in->close();
  if (!attribute.empty()) spec.attribute("vlight:neural", attribute);
  if (code >= 0) px[5] = code;
  auto out = OIIO::ImageOutput::create(copy.string());
  ASSERT_TRUE(out->open(copy.string(), spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
}

// Rewrites n.exr's vlight:neural attribute (or a code) and expects `message` from the reader.
void expect_refused(const std::filesystem::path& file, const std::string& attribute,
                    const std::string& message, float code = -1) {
  const auto bad = file.parent_path() / "bad.exr";
  rewrite(file, bad, attribute, code);
  auto r = read_model_exr(bad);
  ASSERT_FALSE(r.ok()) << message;
  EXPECT_NE(r.message().find(message), std::string::npos) << r.message();
}

TEST(NeuralModel, ADamagedModelFileIsRefusedNamingTheField) {
  test::TempDir dir;
  const FittedModel m = random_model(8, 8, 3);
  ASSERT_TRUE(write_model_exr(dir / "n.exr", m).ok());
  auto good = [&] {
    auto in = OIIO::ImageInput::open((dir / "n.exr").string());
    std::string a = in->spec().get_string_attribute("vlight:neural");
    in->close();
    return a;
  }();
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string a = good;
    const size_t at = a.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? a : a.replace(at, from.size(), to);
  };
  // A file from before light_input was written reads as NeuralRTI's (lu, lv).
  {
    rewrite(dir / "n.exr", dir / "old.exr", replaced("\"light_input\":\"uv\",", ""));
    auto r = read_model_exr(dir / "old.exr");
    ASSERT_TRUE(r.ok()) << r.message();
    EXPECT_EQ(r->neural.light_input, NeuralLightInput::kUv);
    EXPECT_EQ(r->neural.codes, m.neural.codes);
  }
  expect_refused(dir / "n.exr", "{]", "vlight:neural: not valid JSON");
  expect_refused(dir / "n.exr", "[1]", "vlight:neural: not a JSON object");
  expect_refused(dir / "n.exr", replaced("\"code_size\":9", "\"code_size\":0"),
                 "vlight:neural: code_size: an integer from 1 to 256 is needed");
  expect_refused(dir / "n.exr", replaced("\"in\":50", "\"in\":49"),
                 "vlight:neural: decoder[1].in: 50 is needed");
  expect_refused(dir / "n.exr", replaced("\"out\":3", "\"out\":4"),
                 "vlight:neural: decoder[3].weights: in x out values needed");
  expect_refused(dir / "n.exr", replaced("\"code_bias\":[", "\"code_bias\":[\"x\","),
                 "vlight:neural: code_bias: an array of finite numbers (float range) is needed");
  expect_refused(dir / "n.exr", replaced("\"epochs\":12", "\"epochs\":1e300"),
                 "vlight:neural: training.epochs: an integer from 0 to 2^30 is needed");
  expect_refused(dir / "n.exr", replaced("\"seed\":7", "\"seed\":-5"),
                 "vlight:neural: training.seed: an integer from 0 to 2^32 - 1 is needed");
  expect_refused(dir / "n.exr", replaced("\"light_input\":\"uv\"", "\"light_input\":\"quartic\""),
                 "vlight:neural: light_input: \"uv\" or \"cubic\" is needed");
  expect_refused(dir / "n.exr", replaced("\"decoder\":", "\"student\":[{\"in\":11}],\"decoder\":"),
                 "vlight:neural: student[0].out: an integer from 1 to 256 is needed");
  expect_refused(dir / "n.exr", "", "q05: pixel 0 is not an 8-bit code (0 to 255)", 3.5f);
  expect_refused(dir / "n.exr", "", "q05: pixel 0 is not an 8-bit code (0 to 255)", 256.0f);
}

TEST(NeuralModel, ANeuralModelIsInDisplaySpace) {
  test::TempDir dir;
  FittedModel m = random_model(4, 4, 5);
  m.space = FitSpace::kLinear;  // written as it is; refused when read
  ASSERT_TRUE(write_model_exr(dir / "lin.exr", m).ok());
  auto r = read_model_exr(dir / "lin.exr");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("vlight:fit_space: a neural model is trained on display values"),
            std::string::npos)
      << r.message();
}

}  // namespace
}  // namespace vlight::lightfield
