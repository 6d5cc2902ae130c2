// vlight-neural-train and `vlight export --method neural` end to end (issue 18): a seed gives
// the same model, vlight's decoder matches libtorch's forward pass, the model file renders
// without libtorch, a stopped training resumes to the same model, the network beats delaunay
// where it should and eval --auto --save can choose it, and what cannot work says so.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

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
  const std::string common = pkg() + " --epochs 2 --samples 300 --student-steps 100 --json -q -o ";
  CliRun a = train(common + path("a.exr").string() + " --seed 5");
  ASSERT_EQ(a.status, 0) << a.err;
  CliRun b = train(common + path("b.exr").string() + " --seed 5");
  ASSERT_EQ(b.status, 0) << b.err;
  CliRun c = train(common + path("c.exr").string() + " --seed 6");
  ASSERT_EQ(c.status, 0) << c.err;
  const auto ra = nlohmann::json::parse(a.out);
  EXPECT_EQ(ra["method"], "neural");
  EXPECT_EQ(ra["light_input"], "cubic");
  EXPECT_EQ(ra["student_hidden"], 32);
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
  ASSERT_EQ(ma->neural.student.size(), 4u);  // the student too (3 hidden layers)
  for (size_t i = 0; i < 3; ++i)
    EXPECT_EQ(ma->neural.student[i].weights, mb->neural.student[i].weights) << i;
  EXPECT_NE(ma->neural.codes, mc->neural.codes);             // another seed, another model
  EXPECT_LE(ma->bytes(), size_t(24 * 24 * 12) + 64 * 1024);  // 9 B a pixel, plus the decoder
}

TEST_F(NeuralTrain, ExportTrainsAndTheModelFileRendersWithoutLibtorch) {
  const fs::path model = path("e.exr"), frame = path("f.png");
  CliRun e = vlight("export " + pkg() + " --model " + model.string() +
                    " --method neural --epochs 1 --samples 200 --student-hidden 0 -q");
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_NE(e.out.find("wrote " + model.string() + " (neural, 9 codes, 24x24"), std::string::npos)
      << e.out;
  CliRun info = vlight("info " + model.string() + " --json");
  ASSERT_EQ(info.status, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["method"], "neural");
  EXPECT_EQ(j["decoder"], "25-50-50-50-3");  // 9 codes and 16 cubic light terms
  EXPECT_TRUE(j["student"].is_null());       // --student-hidden 0: none
  EXPECT_EQ(j["light_input"], "cubic");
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

// The model's codes and both decoders (not its recorded training time).
void expect_same_network(const fs::path& a, const fs::path& b) {
  auto ma = lightfield::read_model_exr(a), mb = lightfield::read_model_exr(b);
  ASSERT_TRUE(ma.ok() && mb.ok());
  EXPECT_EQ(ma->neural.codes, mb->neural.codes);
  EXPECT_EQ(ma->neural.code_scale, mb->neural.code_scale);
  EXPECT_EQ(ma->neural.code_bias, mb->neural.code_bias);
  for (auto d : {&lightfield::NeuralNet::decoder, &lightfield::NeuralNet::student}) {
    const auto &la = ma->neural.*d, &lb = mb->neural.*d;
    ASSERT_EQ(la.size(), lb.size());
    for (size_t i = 0; i < la.size(); ++i) {
      EXPECT_EQ(la[i].weights, lb[i].weights) << i;
      EXPECT_EQ(la[i].bias, lb[i].bias) << i;
    }
  }
}

// kill -9 once a few epochs are checkpointed; --resume ends with the uninterrupted model.
TEST_F(NeuralTrain, AStoppedTrainingResumesToTheSameModel) {
  const std::string common = pkg() + " --epochs 60 --samples 300 --student-steps 200 --seed 3 -o ";
  CliRun whole = train(common + path("whole.exr").string() + " -q");
  ASSERT_EQ(whole.status, 0) << whole.err;
  const fs::path out = path("part.exr"), log = path("part.err");
  // The trainer itself (no shell between), its stderr to `log`.
  const std::vector<std::string> args = {
      VLIGHT_NEURAL_TRAINER, pkg(), "--epochs", "60", "--samples", "300",
      "--student-steps",     "200", "--seed",   "3",  "-o",        out.string()};
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t io;
  posix_spawn_file_actions_init(&io);
  posix_spawn_file_actions_addopen(&io, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&io, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  ASSERT_EQ(::posix_spawn(&pid, argv[0], &io, nullptr, argv.data(), environ), 0);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (slurp(log).find("epoch 5/60") == std::string::npos &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the training ended before it was stopped";
  ASSERT_TRUE(fs::exists(out.string() + ".checkpoint"));
  EXPECT_FALSE(fs::exists(out));
  CliRun resumed = train(common + out.string() + " --resume");
  ASSERT_EQ(resumed.status, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("resumed " + out.string() + ".checkpoint after epoch"),
            std::string::npos)
      << resumed.err;
  EXPECT_FALSE(fs::exists(out.string() + ".checkpoint"));  // finished: nothing to resume
  expect_same_network(path("whole.exr"), out);
  // Other settings than the checkpoint's are refused, naming the setting.
  ASSERT_EQ(::posix_spawn(&pid, argv[0], &io, nullptr, argv.data(), environ), 0);
  while (slurp(log).find("epoch 3/60") == std::string::npos &&
         std::chrono::steady_clock::now() < deadline + std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  posix_spawn_file_actions_destroy(&io);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the training ended before it was stopped";
  ASSERT_TRUE(fs::exists(out.string() + ".checkpoint"));
  CliRun other = train(pkg() + " --epochs 60 --samples 400 --seed 3 --resume -o " + out.string());
  EXPECT_EQ(other.status, 1);
  EXPECT_NE(other.err.find(".checkpoint: samples: the checkpoint was made with 300, this run has "
                           "400 (start afresh without --resume)"),
            std::string::npos)
      << other.err;
  // A damaged checkpoint: one line naming it.
  { std::ofstream(out.string() + ".checkpoint", std::ios::binary) << "not a checkpoint"; }
  CliRun damaged = train(common + out.string() + " --resume -q");
  EXPECT_EQ(damaged.status, 1);
  EXPECT_NE(damaged.err.find(out.string() + ".checkpoint: cannot be resumed ("), std::string::npos)
      << damaged.err;
  EXPECT_EQ(std::count(damaged.err.begin(), damaged.err.end(), '\n'), 1) << damaged.err;
}

// The single glossy object (samples/glossy_pebble_scene.json) at 40x40 under the dome's 49
// lights, measured at the 38 held-out directions: the network beats delaunay and kernel, eval
// reads the trained model, and eval --auto --save chooses it for render to use.
TEST_F(NeuralTrain, OnAGlossyObjectTheNetworkBeatsDelaunayAndEvalAutoChoosesIt) {
  const std::string scene = std::string(VLIGHT_SOURCE_DIR) + "/samples/glossy_pebble_scene.json";
  ASSERT_EQ(vlight("capture plan --preset dome-queries -o " + path("q.json").string()).status, 0);
  for (auto [plan, name] : {std::pair{"dome.json", "pebble"}, {"q.json", "pebble-truth"}})
    ASSERT_EQ(vlight("capture synth --plan " + path(plan).string() + " --scene " + scene +
                     " --size 40x40 -q -o " + path(std::string(name) + ".vlight").string())
                  .status,
              0);
  const std::string p = path("pebble.vlight").string(), t = path("pebble-truth.vlight").string();
  const fs::path model = path("pebble.exr");
  // Batches of 16: at 40x40 an epoch is only 1,536 pixels.
  CliRun tr =
      train(p + " --epochs 100 --batch 16 --samples 2000 --student-steps 1500 -q --json -o " +
            model.string() + " --truth " + t);
  ASSERT_EQ(tr.status, 0) << tr.err;
  CliRun ev = vlight("eval " + p + " --truth " + t + " --model " + model.string() +
                     " --methods delaunay,kernel,neural,neural-student --max-queries 38 --runs 1 "
                     "--json -q");
  ASSERT_EQ(ev.status, 0) << ev.err;
  std::map<std::string, double> db;
  const nlohmann::json report = nlohmann::json::parse(ev.out);
  for (const auto& m : report["methods"]) {
    ASSERT_FALSE(m.contains("error")) << m.dump();
    db[m["method"].get<std::string>()] = m["mean"]["psnr_srgb8_db"].get<double>();
  }
  // Measured (seed 1): neural 42.10 dB, kernel 38.85, delaunay 31.30; the student 34.95 (at
  // this size and 1,500 steps it is 7 dB under its teacher, README "neural").
  EXPECT_GT(db["neural"], db["delaunay"] + 6.0) << ev.out;
  EXPECT_GT(db["neural"], db["kernel"] + 1.5) << ev.out;
  EXPECT_GT(db["neural-student"], db["delaunay"] + 2.0) << ev.out;
  // Leave-one-out cannot measure a model that has seen every light: said per method.
  CliRun loo = vlight("eval " + p + " --model " + model.string() +
                      " --methods delaunay,neural --max-queries 4 --runs 1 --json -q");
  ASSERT_EQ(loo.status, 0) << loo.err;
  const auto lj = nlohmann::json::parse(loo.out)["methods"];
  EXPECT_NE(lj[1].value("error", "").find("a trained model has seen every light"),
            std::string::npos)
      << loo.out;
  // --auto --save with the model among the candidates: neural (or its student) is kept, with
  // its model file, and render uses it without --method.
  CliRun au = vlight("eval " + p + " --truth " + t + " --model " + model.string() +
                     " --auto --save --max-queries 38 --runs 3 -q");
  ASSERT_EQ(au.status, 0) << au.err;
  CliRun info = vlight("info " + p + " --json");
  const auto rec = nlohmann::json::parse(info.out)["recommendation"];
  EXPECT_EQ(rec["method"].get<std::string>().rfind("neural", 0), 0u) << info.out;
  EXPECT_EQ(rec["model"], fs::absolute(model).string()) << info.out;
  CliRun r = vlight("render " + p + " --pos 0.3,-0.2,-0.9 --json -q -o " + path("pf.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["method"].get<std::string>().rfind("neural", 0), 0u)
      << r.out;
  // The same package with --model and no --method renders the teacher; a model file with the
  // student by --method.
  CliRun rm = vlight("render " + p + " --model " + model.string() +
                     " --pos 0.3,-0.2,-0.9 --json -q -o " + path("pm.png").string());
  ASSERT_EQ(rm.status, 0) << rm.err;
  EXPECT_EQ(nlohmann::json::parse(rm.out)["method"], "neural") << rm.out;
  CliRun rs = vlight("render " + model.string() +
                     " --method neural-student --pos 0.3,-0.2,-0.9 "
                     "--json -q -o " +
                     path("ps.png").string());
  ASSERT_EQ(rs.status, 0) << rs.err;
  EXPECT_EQ(nlohmann::json::parse(rs.out)["method"], "neural-student (pebble.exr)") << rs.out;
  // A model of another package is refused, naming both sizes.
  CliRun wrong = vlight("render " + pkg() + " --model " + model.string() +
                        " --pos 0.3,-0.2,-0.9 -q -o " + path("w.png").string());
  EXPECT_EQ(wrong.status, 1);
  EXPECT_NE(wrong.err.find("40x40, the package's images are 24x24 (a model of another package?)"),
            std::string::npos)
      << wrong.err;
}

// --student-of distils a student for a model trained before, in that model's own light terms
// (here NeuralRTI's two), keeping its teacher and codes.
TEST_F(NeuralTrain, AStudentIsDistilledForAModelTrainedBefore) {
  const fs::path old = path("uv.exr"), with = path("uv-student.exr");
  CliRun a = train(pkg() + " --epochs 2 --samples 300 --light-input uv --student-hidden 0 -q -o " +
                   old.string());
  ASSERT_EQ(a.status, 0) << a.err;
  CliRun b = train(pkg() + " --student-of " + old.string() + " --student-steps 200 -q --json -o " +
                   with.string());
  ASSERT_EQ(b.status, 0) << b.err;
  EXPECT_EQ(nlohmann::json::parse(b.out)["light_input"], "uv");
  auto ma = lightfield::read_model_exr(old), mb = lightfield::read_model_exr(with);
  ASSERT_TRUE(ma.ok() && mb.ok());
  EXPECT_TRUE(ma->neural.student.empty());
  ASSERT_EQ(mb->neural.student.size(), 4u);
  EXPECT_EQ(mb->neural.student[0].in, 11);  // 9 codes and (lu, lv)
  EXPECT_EQ(mb->neural.codes, ma->neural.codes);
  EXPECT_EQ(mb->neural.decoder[2].weights, ma->neural.decoder[2].weights);
  EXPECT_GT(mb->neural.training.student_heldout_psnr_db, 5.0);
  CliRun none = train(pkg() + " --student-of " + old.string() + " --student-hidden 0 -q -o " +
                      path("x.exr").string());
  EXPECT_EQ(none.status, 1);
  EXPECT_NE(none.err.find("--student-hidden 0 would only remove the model's student"),
            std::string::npos)
      << none.err;
}

TEST_F(NeuralTrain, WhatCannotWorkSaysSo) {
  // A package is not trained at start-up.
  CliRun r = vlight("render " + pkg() + " --method neural --pos 0.3,-0.2,-0.9 -q -o " +
                    path("x.png").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("neural is trained once, not at start-up"), std::string::npos) << r.err;
  // --model with a method that is not trained.
  CliRun km = vlight("render " + pkg() + " --method kernel --model " + path("none.exr").string() +
                     " --pos 0.3,-0.2,-0.9 -q -o " + path("k.png").string());
  EXPECT_EQ(km.status, 2) << km.err;
  EXPECT_NE(km.err.find("--model: for a trained method (neural, neural-student), not kernel"),
            std::string::npos)
      << km.err;
  // Training options without the neural method; a neural model with .ptm.
  CliRun u =
      vlight("export " + pkg() + " --model " + path("m.exr").string() + " --method ptm --epochs 3");
  EXPECT_EQ(u.status, 2) << u.err;
  EXPECT_NE(u.err.find("--epochs, --samples, --seed, --time-budget, --student-hidden, --resume go "
                       "with --method neural"),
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
