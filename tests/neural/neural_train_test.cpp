// vlight-neural-train and `vlight export --method neural` end to end (issue 18): a seed gives
// the same model, vlight's decoder matches libtorch's forward pass, the model file renders
// without libtorch, and what cannot work says so.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cli_support.h"
#include "vlight/lightfield/reflectance_model.h"

namespace vlight::test {
namespace {
namespace fs = std::filesystem;

// 49 distant lights on the dome benchmark's rings, the relief scene at 24x24.
class NeuralTrain : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    ASSERT_EQ(vlight("capture plan --preset dome -o " + (*dir_ / "dome.json").string()).status, 0);
    CliRun s = vlight("capture synth --plan " + (*dir_ / "dome.json").string() + " --scene " +
                      VLIGHT_SOURCE_DIR + "/samples/relief_scene.json --size 24x24 -q -o " +
                      (*dir_ / "relief.vlight").string());
    ASSERT_EQ(s.status, 0) << s.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string pkg() { return (*dir_ / "relief.vlight").string(); }
  static fs::path path(const std::string& s) { return *dir_ / s; }
  static CliRun train(const std::string& args) {
    const fs::path out = fs::temp_directory_path() / ("vlight-train-" + std::to_string(::getpid()));
    const std::string cmd = std::string(VLIGHT_NEURAL_TRAINER) + " " + args + " >" + out.string() +
                            ".out 2>" + out.string() + ".err </dev/null";
    const int raw = std::system(cmd.c_str());
    CliRun r;
    r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
    r.out = slurp(out.string() + ".out");
    r.err = slurp(out.string() + ".err");
    return r;
  }
  static inline TempDir* dir_ = nullptr;
};

TEST_F(NeuralTrain, ASeedGivesTheSameModelAndTheDecoderMatchesLibtorch) {
  const std::string common = pkg() + " --epochs 2 --samples 300 --json -q -o ";
  CliRun a = train(common + path("a.exr").string() + " --seed 5");
  ASSERT_EQ(a.status, 0) << a.err;
  CliRun b = train(common + path("b.exr").string() + " --seed 5");
  ASSERT_EQ(b.status, 0) << b.err;
  CliRun c = train(common + path("c.exr").string() + " --seed 6");
  ASSERT_EQ(c.status, 0) << c.err;
  const auto ra = nlohmann::json::parse(a.out);
  EXPECT_EQ(ra["method"], "neural");
  EXPECT_EQ(ra["epochs"], 2);
  EXPECT_EQ(ra["width"], 24);
  // vlight's own decoder against libtorch's forward pass, on every held-out pixel and light.
  EXPECT_LE(ra["decoder_max_difference"].get<double>(), 1e-4);
  EXPECT_GT(ra["heldout_psnr_db"].get<double>(), 5.0);
  // The same seed: the same model, but for the training time it records.
  auto ma = lightfield::read_model_exr(path("a.exr")),
       mb = lightfield::read_model_exr(path("b.exr")),
       mc = lightfield::read_model_exr(path("c.exr"));
  ASSERT_TRUE(ma.ok() && mb.ok() && mc.ok());
  EXPECT_EQ(ma->neural.codes, mb->neural.codes);
  for (size_t i = 0; i < ma->neural.decoder.size(); ++i)
    EXPECT_EQ(ma->neural.decoder[i].weights, mb->neural.decoder[i].weights) << i;
  EXPECT_NE(ma->neural.codes, mc->neural.codes);             // another seed, another model
  EXPECT_LE(ma->bytes(), size_t(24 * 24 * 12) + 64 * 1024);  // 9 B a pixel, plus the decoder
}

TEST_F(NeuralTrain, ExportTrainsAndTheModelFileRendersWithoutLibtorch) {
  const fs::path model = path("e.exr"), frame = path("f.png");
  CliRun e = vlight("export " + pkg() + " --model " + model.string() +
                    " --method neural --epochs 1 --samples 200 -q");
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_NE(e.out.find("wrote " + model.string() + " (neural, 9 codes, 24x24"), std::string::npos)
      << e.out;
  CliRun info = vlight("info " + model.string() + " --json");
  ASSERT_EQ(info.status, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["method"], "neural");
  EXPECT_EQ(j["decoder"], "11-50-50-50-3");
  EXPECT_EQ(j["epochs"], 1);
  CliRun r = vlight("render " + model.string() + " --pos 0.3,-0.2,-0.9 -q -o " + frame.string());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(frame));
  // vlight itself does not link libtorch (only the trainer does).
  const fs::path libs = path("ldd.txt");
  ASSERT_EQ(std::system(("ldd " + std::string(VLIGHT_BINARY) + " >" + libs.string()).c_str()), 0);
  const std::string linked = slurp(libs);
  EXPECT_NE(linked.find("libc.so"), std::string::npos) << linked;
  EXPECT_EQ(linked.find("torch"), std::string::npos) << linked;
  EXPECT_EQ(linked.find("libc10"), std::string::npos) << linked;
}

TEST_F(NeuralTrain, WhatCannotWorkSaysSo) {
  // A package is not trained at start-up.
  CliRun r = vlight("render " + pkg() + " --method neural --pos 0.3,-0.2,-0.9 -q -o " +
                    path("x.png").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("neural is trained once, not at start-up"), std::string::npos) << r.err;
  // Training options without the neural method; a neural model with .ptm.
  CliRun u =
      vlight("export " + pkg() + " --model " + path("m.exr").string() + " --method ptm --epochs 3");
  EXPECT_EQ(u.status, 2) << u.err;
  EXPECT_NE(u.err.find("--epochs, --samples, --seed, --time-budget go with --method neural"),
            std::string::npos)
      << u.err;
  CliRun p = vlight("export " + pkg() + " --model " + path("m.exr").string() +
                    " --method neural --ptm " + path("m.ptm").string());
  EXPECT_EQ(p.status, 2) << p.err;
  // A missing trainer is named.
  CliRun t = vlight("export " + pkg() + " --model " + path("m.exr").string() + " --method neural",
                    "VLIGHT_NEURAL_TRAINER=/nonexistent/trainer");
  EXPECT_EQ(t.status, 1) << t.err;
  EXPECT_NE(t.err.find("/nonexistent/trainer: the neural trainer is not built"), std::string::npos)
      << t.err;
  // Too small to hold pixels out: refused, not a 99 dB figure.
  ASSERT_EQ(vlight("capture synth --plan " + path("dome.json").string() + " --scene " +
                   VLIGHT_SOURCE_DIR + "/samples/relief_scene.json --size 3x3 -q -o " +
                   path("tiny.vlight").string())
                .status,
            0);
  CliRun tiny = train(path("tiny.vlight").string() + " -q -o " + path("t.exr").string());
  EXPECT_EQ(tiny.status, 1) << tiny.err;
  EXPECT_NE(tiny.err.find("3x3 is too small to train on"), std::string::npos) << tiny.err;
  CliRun lin =
      vlight("export " + pkg() + " --model " + path("m.exr").string() + " --method neural@linear");
  EXPECT_EQ(lin.status, 2) << lin.err;
  EXPECT_NE(lin.err.find("trained on display values only"), std::string::npos) << lin.err;
  // The trainer's own bad input: not a package.
  CliRun b = train(path("nothing.vlight").string() + " -o " + path("n.exr").string());
  EXPECT_EQ(b.status, 1) << b.err;
  EXPECT_NE(b.err.find("nothing.vlight"), std::string::npos) << b.err;
  EXPECT_FALSE(fs::exists(path("m.exr")));
  EXPECT_FALSE(fs::exists(path("n.exr")));
}

}  // namespace
}  // namespace vlight::test
