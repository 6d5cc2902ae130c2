// Reliability (issue 17): each case runs `vlight` as a user would and asserts the exit code, the
// one-line message naming the file, and that nothing good was lost (the previous output intact,
// no temporary left, the package still passing check).
#include <OpenImageIO/imageio.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "cli_support.h"
#include "vlight/interop/lp.h"

namespace vlight::test {
namespace {
namespace fs = std::filesystem;

// A full disk, as far as the child can tell: every write past 512 bytes fails with EFBIG (the
// signal that would kill it is ignored, as a disk-full write returns ENOSPC instead of killing).
const char* kFull = "trap \"\" XFSZ; ulimit -f 1;";

// Temporaries left in `dir` (".NAME.vlight-tmp-PID-N.EXT").
int temporaries(const fs::path& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".vlight-tmp-") != std::string::npos) ++n;
  return n;
}

bool all_finite_exr(const fs::path& file, int* channels = nullptr) {
  auto in = OIIO::ImageInput::open(file.string());
  if (!in) return false;
  const OIIO::ImageSpec spec = in->spec();
  std::vector<float> px(size_t(spec.width) * spec.height * spec.nchannels);
  const bool ok = in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data());
  in->close();
  if (channels) *channels = spec.nchannels;
  if (!ok) return false;
  for (float v : px)
    if (!std::isfinite(v)) return false;
  return true;
}

class Reliability : public SmallPackageSuite {};

// Defect 1: on a full disk a single-file output said "wrote", exited 0 and left a 0-byte or cut
// file in place of the good one.
TEST_F(Reliability, FullDiskKeepsTheGoodOutputAndSaysWhy) {
  fs::create_directories(path("full"));
  struct Case {
    std::string args, output;
  } cases[] = {
      {"render " + pkg() + " --pos 0.05,0,0 -q -o OUT", "full/f.png"},
      {"render " + pkg() + " --pos 0.05,0,0 -q -o OUT", "full/f.exr"},
      {"render " + pkg() + " --pos 0.05,0,0 --layers -q -o OUT", "full/layers.exr"},
      {"capture synth --pos 0,0,0.5 --dir 0,0,1 --size 96x72 -q -o OUT", "full/t.exr"},
      {"capture plan --levels 5x5@0.2 -o OUT", "full/p.json"},
      // A plan small enough to be written under the limit, its drawing not.
      {"capture plan --levels 1x1@0.2 -o " + path("p1.json").string() + " --draw OUT",
       "full/draw.png"},
      {"export " + pkg() + " -q --model OUT --method hsh:2", "full/m.exr"},
      {"export " + pkg() + " -q --ptm OUT", "full/m.ptm"},
  };
  int tried = 0;
  for (const Case& c : cases) {
    const fs::path out = path(c.output);
    std::string args = c.args;
    args.replace(args.find("OUT"), 3, out.string());
    CliRun good = vlight(args);
    ASSERT_EQ(good.status, 0) << args << ": " << good.err;
    const std::string before = slurp(out);
    ASSERT_GT(before.size(), 1024u) << args;  // larger than the limit below
    CliRun full = vlight(args, kFull);
    ++tried;
    EXPECT_EQ(full.status, 1) << args << ": " << full.err;
    EXPECT_NE(full.err.find(out.string()), std::string::npos) << full.err;
    EXPECT_NE(full.err.find("File too large"), std::string::npos) << full.err;
    EXPECT_EQ(std::count(full.err.begin(), full.err.end(), '\n'), 1) << full.err;
    EXPECT_EQ(full.out.find("wrote"), std::string::npos) << full.out;
    EXPECT_EQ(slurp(out), before) << args << ": the good output was replaced";
    EXPECT_EQ(temporaries(path("full")), 0) << args;
  }
  EXPECT_EQ(tried, 8);
}

// Defect 5: outputs could overwrite files inside a package.
TEST_F(Reliability, NoOutputLandsInsideAPackage) {
  fs::create_directories(path("links"));
  std::error_code ec;
  fs::create_directory_symlink(fs::path(pkg()) / "images", path("links/images"), ec);
  const std::string P = pkg();
  for (const std::string& args : {
           "render " + P + " --pos 0,0,0 -q -o " + P + "/images/0000.exr",
           "render " + P + " --pos 0,0,0 -q -o " + path("links/images/0001.exr").string(),
           "capture synth --pos 0,0,0.5 --dir 0,0,1 --size 48x36 -q -o " + P + "/images/0001.exr",
           "export " + P + " --lp " + P + "/manifest.json",
           "export " + P + " --model " + P + "/m.exr --method ptm",
           "capture plan --levels 3x3@0.2 -o " + P + "/plan.json",
       }) {
    CliRun r = vlight(args);
    EXPECT_EQ(r.status, 2) << args << ": " << r.err;
    EXPECT_NE(r.err.find("is inside the package"), std::string::npos) << args << ": " << r.err;
  }
  // A frame output naming the package directory itself (frames would be committed into it).
  CliRun frames = vlight("render " + P + " --pos 0,0,0 -q -o " + P);
  EXPECT_EQ(frames.status, 2) << frames.err;
  EXPECT_NE(frames.err.find("is a package"), std::string::npos) << frames.err;
  CliRun check = vlight("check " + P);
  EXPECT_EQ(check.status, 0) << check.err << check.out;
  // Beside the package is fine.
  EXPECT_EQ(vlight("render " + P + " --pos 0,0,0 -q -o " + path("beside.png").string()).status, 0);
}

// Defect 6: --intensity up to its limit wrote +inf half floats.
TEST_F(Reliability, EveryExrValueIsFinite) {
  for (const std::string flags : {"", " --layers"}) {
    const fs::path out = path("bright" + std::to_string(flags.size()) + ".exr");
    CliRun r = vlight("render " + pkg() + " --pos 0.05,0,0 --intensity 1e6 -q" + flags + " -o " +
                      out.string());
    ASSERT_EQ(r.status, 0) << r.err;
    int channels = 0;
    EXPECT_TRUE(all_finite_exr(out, &channels)) << out;
    EXPECT_EQ(channels, flags.empty() ? 3 : 11);
  }
}

// A 320x240 JPEG of noise (large entropy-coded data), quality 90.
void write_noise_jpeg(const fs::path& file, unsigned seed) {
  std::vector<uint8_t> px(320 * 240 * 3);
  for (size_t i = 0; i < px.size(); ++i) px[i] = uint8_t((i * 2654435761u + seed * 97u) >> 13);
  auto out = OIIO::ImageOutput::create("jpeg");
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(320, 240, 3, OIIO::TypeDesc::UINT8);
  spec.attribute("Compression", "jpeg:90");
  ASSERT_TRUE(out->open(file.string(), spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
  ASSERT_TRUE(out->close());
}

// Defect 2: a photograph truncated to 50 % or 90 %, or with 2 KB scrambled in the middle,
// imported with exit 0 and its lost part grey.
TEST_F(Reliability, DamagedJpegsAreRefusedByName) {
  struct Damage {
    const char* name;
    std::function<void(std::string*)> apply;
  } damages[] = {
      {"half", [](std::string* d) { d->resize(d->size() / 2); }},
      {"ninety", [](std::string* d) { d->resize(d->size() * 9 / 10); }},
      {"scrambled",
       [](std::string* d) {
         for (size_t i = d->size() / 2, k = 0; k < 2048; ++i, ++k)
           (*d)[i] = char((k * 131 + 7) & 0xff);
       }},
  };
  int tried = 0;
  for (const Damage& damage : damages) {
    const fs::path photos = path(std::string("photos-") + damage.name);
    fs::create_directories(photos);
    for (int i = 0; i < 3; ++i)
      write_noise_jpeg(photos / ("image0" + std::to_string(i) + ".jpg"), i);
    std::ofstream(photos / "dirs.lp") << "3\nimage00.jpg 0 0 1\nimage01.jpg 0.6 0 0.8\n"
                                         "image02.jpg 0 0.6 0.8\n";
    std::string data = slurp(photos / "image01.jpg");
    damage.apply(&data);
    std::ofstream(photos / "image01.jpg", std::ios::binary | std::ios::trunc) << data;
    const fs::path out = path(std::string("damaged-") + damage.name + ".vlight");
    const std::string lp = " --lp " + (photos / "dirs.lp").string();
    CliRun r = vlight("import " + photos.string() + " -q -o " + out.string());
    ++tried;
    EXPECT_EQ(r.status, 1) << damage.name << ": " << r.err;
    EXPECT_NE(r.err.find("image01.jpg: damaged JPEG data"), std::string::npos)
        << damage.name << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << damage.name;
    CliRun skip =
        vlight("capture ingest " + photos.string() + lp + " --skip-bad -q -o " + out.string());
    EXPECT_EQ(skip.status, 0) << damage.name << ": " << skip.err;
    EXPECT_NE(skip.err.find("image01.jpg"), std::string::npos) << skip.err;  // reported
    EXPECT_EQ(vlight("check " + out.string()).status, 0) << damage.name;
  }
  EXPECT_EQ(tried, 3);
  // The undamaged photographs pass.
  const fs::path good = path("photos-good");
  fs::create_directories(good);
  for (int i = 0; i < 3; ++i) write_noise_jpeg(good / ("image0" + std::to_string(i) + ".jpg"), i);
  std::ofstream(good / "dirs.lp") << "3\nimage00.jpg 0 0 1\nimage01.jpg 0.6 0 0.8\n"
                                     "image02.jpg 0 0.6 0.8\n";
  CliRun ok = vlight("import " + good.string() + " -q -o " + path("good.vlight").string());
  EXPECT_EQ(ok.status, 0) << ok.err;
}

// Defect 4: two writers of one package mixed their images. Now a second writer fails at once,
// naming the first's PID, and writes once the first is gone. The first writer here is the test
// itself, holding the lock as vlight's writers do (flock on .NAME.lock with its PID): no race
// between two syntheses.
TEST_F(Reliability, ASecondWriterFailsAtOnce) {
  const fs::path dest = path("busy.vlight"), lock = path(".busy.vlight.lock");
  const std::string synth =
      "capture synth --plan " + path("plan.json").string() + " --size 16x12 -q -o " + dest.string();
  ASSERT_EQ(vlight(synth).status, 0);  // a package to protect
  const std::string before = slurp(dest / "manifest.json");
  const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  const std::string pid = std::to_string(::getpid());
  ASSERT_EQ(::write(fd, pid.data(), pid.size()), ssize_t(pid.size()));
  const fs::path photos = path("photos-busy");
  fs::create_directories(photos);
  for (int i = 0; i < 3; ++i) write_noise_jpeg(photos / ("image0" + std::to_string(i) + ".jpg"), i);
  std::ofstream(photos / "dirs.lp") << "3\nimage00.jpg 0 0 1\nimage01.jpg 0.6 0 0.8\n"
                                       "image02.jpg 0 0.6 0.8\n";
  for (const std::string& args :
       {synth, "import " + photos.string() + " -q -o " + dest.string(),
        "eval " + dest.string() +
            " --methods nearest,knn:4 --max-queries 2 --runs 1 --auto --save -q"}) {
    CliRun second = vlight(args);
    EXPECT_EQ(second.status, 1) << args << ": " << second.err;
    EXPECT_NE(second.err.find("busy.vlight is being written by process " + pid), std::string::npos)
        << args << ": " << second.err;
  }
  EXPECT_EQ(slurp(dest / "manifest.json"), before);
  ::close(fd);  // released
  fs::remove(lock);
  EXPECT_EQ(vlight(synth).status, 0);
  EXPECT_EQ(vlight("check " + dest.string()).status, 0);
  EXPECT_FALSE(fs::exists(lock));  // vlight's writer removed its lock
}

// Defect 7: resume reused staged files as they were. A staged file truncated, or swapped with
// another, is now converted again: the resumed package equals one made from scratch.
TEST_F(Reliability, ResumeVerifiesItsStagedFiles) {
  const fs::path photos = path("photos-resume");
  fs::create_directories(photos);
  for (int i = 0; i < 3; ++i) write_noise_jpeg(photos / ("image0" + std::to_string(i) + ".jpg"), i);
  std::ofstream(photos / "dirs.lp") << "3\nimage00.jpg 0 0 1\nimage01.jpg 0.6 0 0.8\n"
                                       "image02.jpg 0 0.6 0.8\n";
  ASSERT_EQ(vlight("import " + photos.string() + " -q -o " + path("fresh.vlight").string()).status,
            0);
  // A late failure (image01 damaged) leaves the other two staged.
  const std::string good01 = slurp(photos / "image01.jpg");
  std::ofstream(photos / "image01.jpg", std::ios::binary | std::ios::trunc)
      << good01.substr(0, good01.size() / 2);
  const fs::path dest = path("resumed.vlight"), work = path(".resumed.vlight.ingest");
  ASSERT_EQ(vlight("import " + photos.string() + " -q -o " + dest.string()).status, 1);
  ASSERT_TRUE(fs::exists(work / "00000.exr"));
  ASSERT_TRUE(fs::exists(work / "00002.exr"));
  // Tampered: 00000 truncated, 00002 replaced by 00000's bytes.
  const std::string a = slurp(work / "00000.exr");
  std::ofstream(work / "00002.exr", std::ios::binary | std::ios::trunc) << a;
  std::ofstream(work / "00000.exr", std::ios::binary | std::ios::trunc)
      << a.substr(0, a.size() / 2);
  std::ofstream(photos / "image01.jpg", std::ios::binary | std::ios::trunc) << good01;
  CliRun r = vlight("import " + photos.string() + " -q -o " + dest.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(vlight("check " + dest.string()).status, 0);
  for (int i = 0; i < 3; ++i) {
    const std::string f = "images/000" + std::to_string(i) + ".exr";
    EXPECT_EQ(slurp(dest / f), slurp(path("fresh.vlight") / f)) << f;
  }
}

// A killed writer's temporary package is removed by the next writer of the same destination;
// one of a live process is left alone.
TEST_F(Reliability, DeadWritersTemporariesAreCleaned) {
  // A PID that is certainly gone: a child's, reaped.
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ASSERT_GT(child, 0);
  ASSERT_EQ(::waitpid(child, nullptr, 0), child);
  const fs::path dead = path(".clean.vlight-tmp-" + std::to_string(child) + "-0.vlight"),
                 live = path(".clean.vlight-tmp-" + std::to_string(::getpid()) + "-7.vlight");
  fs::create_directories(dead / "images");
  fs::create_directories(live);
  // A dead PID's temporary that a writer still holds (as one in another PID namespace, or on
  // another NFS client, would): kept. And files of the user's that look alike: kept.
  const fs::path held = path(".held.vlight-tmp-" + std::to_string(child) + "-1.vlight");
  fs::create_directories(held);
  const int hold = ::open(held.c_str(), O_RDONLY | O_CLOEXEC);
  ASSERT_GE(hold, 0);
  ASSERT_EQ(::flock(hold, LOCK_EX | LOCK_NB), 0);
  const fs::path notes = path(".notes.tmp-" + std::to_string(child) + ".txt"),
                 photos = path(".photos.tmp-" + std::to_string(child));
  std::ofstream(notes) << "mine\n";
  fs::create_directories(photos / "sub");
  ASSERT_EQ(vlight("capture synth --plan " + path("plan.json").string() + " --size 16x12 -q -o " +
                   path("clean.vlight").string())
                .status,
            0);
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(live));
  EXPECT_TRUE(fs::exists(held));
  EXPECT_TRUE(fs::exists(notes));
  EXPECT_TRUE(fs::exists(photos / "sub"));
  ::close(hold);
  fs::remove_all(held);
  fs::remove_all(live);
}

// check followed a symlink inside a package and hashed what it pointed to.
TEST_F(Reliability, CheckRefusesLinksOutOfThePackage) {
  const fs::path copy = path("linked.vlight");
  fs::copy(pkg(), copy, fs::copy_options::recursive);
  fs::copy_file(copy / "images/0000.exr", path("outside.exr"));
  fs::remove(copy / "images/0000.exr");
  fs::create_symlink(path("outside.exr"), copy / "images/0000.exr");
  CliRun r = vlight("check " + copy.string());
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE((r.out + r.err).find("outside the package"), std::string::npos) << r.out << r.err;
}

// Defect 3: an .lp row that overflows on normalisation became (0, -0, -0) and a package its own
// reader refused.
TEST(ReliabilityLp, ADirectionThatOverflowsIsAnErrorNamingTheLine) {
  auto lp = interop::parse_lp("2\nimage00.jpg 0 0 1\nimage01.jpg 1e200 0 0\n", "x.lp", {});
  ASSERT_FALSE(lp.ok());
  EXPECT_NE(lp.message().find("x.lp:3: light direction overflows"), std::string::npos)
      << lp.message();
  EXPECT_TRUE(interop::parse_lp("1\nimage00.jpg 1e150 0 0\n", "y.lp", {}).ok());  // normalised
}

// RTIBuilder's rows with Windows paths: the last component, with a warning.
TEST(ReliabilityLp, WindowsPathsTakeTheirLastComponent) {
  auto lp = interop::parse_lp("1\nC:\\capture\\image00.jpg 0 0 1\n", "w.lp", {});
  ASSERT_TRUE(lp.ok()) << lp.message();
  EXPECT_EQ(lp->entries[0].file, "image00.jpg");
  ASSERT_EQ(lp->warnings.size(), 1u);
  EXPECT_NE(lp->warnings[0].find("w.lp:2: Windows path"), std::string::npos) << lp->warnings[0];
}

// A garbage .lp's first line is quoted, its control bytes replaced and its length cut.
TEST(ReliabilityLp, AGarbageFirstLineIsQuotedAndCut) {
  std::string garbage(100000, 'x');
  garbage[3] = '\x1b';
  auto lp = interop::parse_lp(garbage + "\n", "g.lp", {});
  ASSERT_FALSE(lp.ok());
  EXPECT_LT(lp.message().size(), 200u) << lp.message();
  EXPECT_EQ(lp.message().find('\x1b'), std::string::npos);
  EXPECT_NE(lp.message().find("(100000 bytes)"), std::string::npos) << lp.message();
}

// --size 65536x2048 ran for tens of GB: synth's image size has a stated, overridable limit.
TEST_F(Reliability, SynthRefusesAnImageBeyondItsLimit) {
  CliRun r = vlight("capture synth --pos 0,0,0.5 --dir 0,0,1 --size 65536x2048 -q -o " +
                    path("huge.exr").string());
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("more than the limit of 33554432 (--max-pixels raises it)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(path("huge.exr")));
}

// A scene file's own camera size is held to the same limit as --size.
TEST_F(Reliability, SynthRefusesASceneFileBeyondTheLimit) {
  const fs::path scene = path("huge-scene.json");
  std::string text = slurp(fs::path(VLIGHT_SOURCE_DIR) / "samples/sample_scene.json");
  const size_t w = text.find("\"width\"");
  ASSERT_NE(w, std::string::npos) << text;
  const size_t colon = text.find(':', w), comma = text.find(',', colon);
  text.replace(colon + 1, comma - colon - 1, " 16384");
  const size_t h = text.find("\"height\"");
  const size_t hcolon = text.find(':', h), hcomma = text.find_first_of(",}", hcolon);
  text.replace(hcolon + 1, hcomma - hcolon - 1, " 4096");
  std::ofstream(scene) << text;
  CliRun r = vlight("capture synth --scene " + scene.string() + " --pos 0,0,0.5 -q -o " +
                    path("huge-scene.exr").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find(scene.string() + ": camera: 16384x4096 is 67108864 pixels"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(path("huge-scene.exr")));
}

// render, info and export of a .ptm that is not PTM_1.2 gave OpenImageIO's "could not find a
// format reader"; import gave the clear message. Now all say what import says, and a file that
// is no model at all is called that.
TEST_F(Reliability, AModelFileVlightCannotReadIsNamedClearly) {
  const fs::path ptm = path("old.ptm"), png = path("picture.png");
  std::ofstream(ptm) << "PTM_1.1\nLRGB\n2 2\n";
  ASSERT_EQ(vlight("render " + pkg() + " --pos 0.05,0,0 -q -o " + png.string()).status, 0);
  for (const std::string& args :
       {"render " + ptm.string() + " --pos 0,0,1 -q -o " + path("x.png").string(),
        "info " + ptm.string(), "export " + ptm.string() + " --hsh " + path("x.rti").string(),
        "import " + ptm.string() + " -q -o " + path("x.exr").string()}) {
    CliRun r = vlight(args);
    EXPECT_EQ(r.status, 1) << args << ": " << r.err;
    EXPECT_NE(r.err.find(ptm.string() + ": version: only PTM_1.2 files are read"),
              std::string::npos)
        << args << ": " << r.err;
  }
  CliRun r = vlight("render " + png.string() + " --pos 0,0,1 -q -o " + path("y.png").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find(png.string() + ": not a model file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("x.png")));
  EXPECT_FALSE(fs::exists(path("y.png")));
}

// Photographs and their .lp in `dir`: `n` noise JPEGs on a ring of directions.
void write_capture(const fs::path& dir, int n) {
  fs::create_directories(dir);
  std::ofstream lp(dir / "dirs.lp");
  lp << n << "\n";
  for (int i = 0; i < n; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "image%02d.jpg", i);
    write_noise_jpeg(dir / name, unsigned(i));
    const double a = 2 * M_PI * i / n;
    lp << name << " " << 0.6 * std::cos(a) << " " << 0.6 * std::sin(a) << " 0.8\n";
  }
}

// `vlight ARGS...` as a child of this process, stderr to `err`, stdout and stdin /dev/null:
// for signals sent to vlight itself (no shell between).
pid_t spawn_vlight(const std::vector<std::string>& args, const fs::path& err,
                   bool ignore_sigint = false) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (ignore_sigint) ::signal(SIGINT, SIG_IGN);  // as a background job of a script
    const int null = ::open("/dev/null", O_RDWR);
    const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(null, 0);
    ::dup2(null, 1);
    ::dup2(e, 2);
    std::vector<char*> argv{const_cast<char*>(VLIGHT_BINARY)};
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(VLIGHT_BINARY, argv.data());
    ::_exit(127);
  }
  return pid;
}

int wait_status(pid_t pid) {
  int raw = 0;
  ::waitpid(pid, &raw, 0);
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
}

int count_with_extension(const fs::path& dir, const std::string& ext) {
  int n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().extension() == ext) ++n;
  return n;
}

// Ctrl-C during an ingest exited 130 without a word. It now stops after the photograph in
// hand, says so with the count and where the converted ones wait, and the same command resumes.
TEST_F(Reliability, CtrlCDuringIngestSaysTheRunCanBeResumed) {
  const fs::path photos = path("photos-ctrlc"), dest = path("ctrlc.vlight"),
                 work = path(".ctrlc.vlight.ingest"), err = path("ctrlc.err");
  write_capture(photos, 64);
  const pid_t child = spawn_vlight({"import", photos.string(), "-q", "-o", dest.string()}, err);
  ASSERT_GT(child, 0);
  // Interrupted once the first photograph is staged (its key file written).
  for (int i = 0; i < 20000 && count_with_extension(work, ".key") == 0; ++i) ::usleep(500);
  ASSERT_GT(count_with_extension(work, ".key"), 0) << "no photograph staged";
  ::kill(child, SIGINT);
  const int status = wait_status(child);
  const std::string message = slurp(err);
  ASSERT_EQ(status, 130) << message;
  EXPECT_NE(message.find(dest.string() + ": interrupted after "), std::string::npos) << message;
  EXPECT_NE(message.find(" of 64 photographs; the same command resumes from " + work.string()),
            std::string::npos)
      << message;
  EXPECT_FALSE(fs::exists(dest));
  EXPECT_TRUE(fs::exists(work));
  CliRun resumed = vlight("capture ingest " + photos.string() + " --lp " +
                          (photos / "dirs.lp").string() + " --json -q -o " + dest.string());
  ASSERT_EQ(resumed.status, 0) << resumed.err;
  auto report = nlohmann::json::parse(resumed.out);
  EXPECT_GT(report["reused"].get<int>(), 0) << resumed.out;
  EXPECT_EQ(report["images"].get<int>(), 64);
  EXPECT_EQ(vlight("check " + dest.string()).status, 0);
  EXPECT_FALSE(fs::exists(work));  // a finished ingest removes its staging folder
  // A SIGINT that the caller ignores (a background job of a script) stays ignored.
  fs::remove_all(dest);
  const pid_t background =
      spawn_vlight({"import", photos.string(), "-q", "-o", dest.string()}, err, true);
  for (int i = 0; i < 20000 && count_with_extension(work, ".key") == 0; ++i) ::usleep(500);
  ::kill(background, SIGINT);
  EXPECT_EQ(wait_status(background), 0) << slurp(err);
  EXPECT_EQ(vlight("check " + dest.string()).status, 0);
}

// The staging folder is kept only when it holds converted photographs (and the message says
// where); a failure with nothing converted leaves none, and a destination that is not a
// package is refused before any photograph is converted.
TEST_F(Reliability, AStagingFolderIsKeptOnlyWhenItCanBeUsed) {
  const fs::path photos = path("photos-stage");
  write_capture(photos, 3);
  // Nothing usable: every photograph damaged, --skip-bad: "no usable photographs".
  const fs::path broken = path("photos-broken");
  write_capture(broken, 2);
  for (const char* f : {"image00.jpg", "image01.jpg"}) {
    const std::string d = slurp(broken / f);
    std::ofstream(broken / f, std::ios::binary | std::ios::trunc) << d.substr(0, d.size() / 2);
  }
  CliRun none =
      vlight("capture ingest " + broken.string() + " --lp " + (broken / "dirs.lp").string() +
             " --skip-bad -q -o " + path("none.vlight").string());
  EXPECT_EQ(none.status, 1) << none.err;
  EXPECT_NE(none.err.find("no usable photographs"), std::string::npos) << none.err;
  EXPECT_FALSE(fs::exists(path(".none.vlight.ingest")));
  EXPECT_FALSE(fs::exists(path("none.vlight")));
  // A late failure with two converted: kept, and the message says so.
  const std::string good = slurp(photos / "image01.jpg");
  std::ofstream(photos / "image01.jpg", std::ios::binary | std::ios::trunc)
      << good.substr(0, good.size() / 2);
  CliRun late = vlight("import " + photos.string() + " -q -o " + path("late.vlight").string());
  EXPECT_EQ(late.status, 1) << late.err;
  EXPECT_NE(late.err.find("(2 converted photographs kept in " +
                          path(".late.vlight.ingest").string() + " for a rerun"),
            std::string::npos)
      << late.err;
  EXPECT_EQ(count_with_extension(path(".late.vlight.ingest"), ".exr"), 2);
  std::ofstream(photos / "image01.jpg", std::ios::binary | std::ios::trunc) << good;
  // A destination that is not a package: refused before converting, nothing staged.
  fs::create_directories(path("not-a-package"));
  std::ofstream(path("not-a-package") / "notes.txt") << "mine\n";
  CliRun refused = vlight("import " + photos.string() + " -q -o " + path("not-a-package").string());
  EXPECT_EQ(refused.status, 1) << refused.err;
  EXPECT_NE(refused.err.find("exists and is not a vlight package"), std::string::npos)
      << refused.err;
  EXPECT_FALSE(fs::exists(path(".not-a-package.ingest")));
  EXPECT_EQ(slurp(path("not-a-package") / "notes.txt"), "mine\n");
}

// Files of a package, by relative path, and their bytes; manifest.json left out when
// `manifest` is false (it records when the package was written).
std::map<std::string, std::string> package_files(const fs::path& dir, bool manifest) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) {
      const std::string rel = fs::relative(e.path(), dir).string();
      if (manifest || rel != "manifest.json") files[rel] = slurp(e.path());
    }
  return files;
}

// Leftovers of killed writers in `dir`: temporaries, lock files.
std::vector<std::string> leftovers(const fs::path& dir) {
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.find(".vlight-tmp-") != std::string::npos ||
        (name.size() > 5 && name.compare(name.size() - 5, 5, ".lock") == 0))
      found.push_back(name);
  }
  return found;
}

// kill -9 at random points of synth, ingest and export (seeded: VLIGHT_TEST_SEED): the
// destination is never half written (absent, the old file, or whole), and the same command run
// again gives the result of an uninterrupted run, byte for byte, and leaves no temporary.
TEST_F(Reliability, KilledAtRandomPointsTheRerunGivesTheSameResult) {
  std::mt19937 rng(seed());
  const fs::path photos = path("photos-kill");
  write_capture(photos, 24);
  struct Command {
    std::string name;
    std::vector<std::string> args;
    fs::path output;
    bool package;
  };
  const fs::path kdir = path("kill");
  fs::create_directories(kdir);
  const std::vector<Command> commands = {
      {"synth",
       {"capture", "synth", "--plan", path("plan.json").string(), "--size", "160x120", "-q", "-o",
        (kdir / "synth.vlight").string()},
       kdir / "synth.vlight",
       true},
      {"ingest",
       {"capture", "ingest", photos.string(), "--lp", (photos / "dirs.lp").string(), "-q", "-o",
        (kdir / "ingest.vlight").string()},
       kdir / "ingest.vlight",
       true},
      {"export",
       {"export", pkg(), "--model", (kdir / "model.exr").string(), "--method", "ptm"},
       kdir / "model.exr",
       false},
  };
  int killed = 0, trials = 0, mid_write = 0;  // mid_write: a killed run's leftovers seen
  for (const Command& c : commands) {
    // The uninterrupted result, and how long it takes.
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_EQ(wait_status(spawn_vlight(c.args, path("kill.err"))), 0) << slurp(path("kill.err"));
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto reference = c.package ? package_files(c.output, false)
                                     : std::map<std::string, std::string>{{"", slurp(c.output)}};
    const fs::path ref = kdir / ("ref-" + c.output.filename().string());
    fs::rename(c.output, ref);
    const fs::path staging = kdir / ("." + c.output.filename().string() + ".ingest");
    for (int trial = 0; trial < 4; ++trial, ++trials) {
      // Even trials: killed anywhere in [0, 1.2 x its time], from start-up to after it is
      // done. Odd trials: once it has begun writing (a temporary, a lock or a staging folder
      // appears), then anywhere in the next 0.3 x its time.
      const bool writing = trial % 2 == 1;
      std::uniform_real_distribution<double> at(0.0, (writing ? 0.3 : 1.2) * seconds);
      const double delay = at(rng);
      const pid_t child = spawn_vlight(c.args, path("kill.err"));
      if (writing)
        for (int i = 0; i < 20000 && leftovers(kdir).empty() && !fs::exists(staging); ++i)
          ::usleep(250);
      ::usleep(useconds_t(delay * 1e6));
      ::kill(child, SIGKILL);
      if (wait_status(child) == 128 + SIGKILL) ++killed;  // else it had finished
      if (!leftovers(kdir).empty() || fs::exists(staging)) ++mid_write;
      const std::string where = c.name + (writing ? " writing, killed " : " killed after ") +
                                std::to_string(delay) + " s";
      // Never half written: absent, or whole.
      if (fs::exists(c.output)) {
        if (c.package)
          EXPECT_EQ(vlight("check " + c.output.string()).status, 0) << where;
        else
          EXPECT_EQ(slurp(c.output), reference.at("")) << where;
      }
      const int again = wait_status(spawn_vlight(c.args, path("kill.err")));
      ASSERT_EQ(again, 0) << where << ": " << slurp(path("kill.err"));
      if (c.package) {
        EXPECT_EQ(package_files(c.output, false), reference) << where;
        EXPECT_EQ(vlight("check " + c.output.string()).status, 0) << where;
      } else {
        EXPECT_EQ(slurp(c.output), reference.at("")) << where;
      }
      EXPECT_EQ(leftovers(kdir), std::vector<std::string>{}) << where;
      EXPECT_FALSE(fs::exists(kdir / ("." + c.output.filename().string() + ".ingest"))) << where;
      if (c.package)
        fs::remove_all(c.output);
      else
        fs::remove(c.output);
    }
  }
  EXPECT_EQ(trials, 12);
  EXPECT_GT(killed, 0);
  EXPECT_GT(mid_write, 0);  // some runs were killed half-way through writing
  std::printf("kill -9: %d runs, %d killed, %d of them while writing (seed %u)\n", trials, killed,
              mid_write, seed());
}

// A real full disk (a 4 MB ext2 image, loop-mounted; root only): ENOSPC says "No space left on
// device", and the previous frame and package are kept.
class RealFullDisk : public SmallPackageSuite {
 protected:
  void SetUp() override {
    if (::geteuid() != 0) GTEST_SKIP() << "needs root to loop-mount a file system";
    image_ = path("disk.img");
    mount_ = path("disk");
    fs::create_directories(mount_);
    const std::string make = "truncate -s 4M " + image_.string() + " && mkfs.ext2 -q -F " +
                             image_.string() + " >/dev/null 2>&1 && mount -o loop " +
                             image_.string() + " " + mount_.string() + " 2>/dev/null";
    if (std::system(make.c_str()) != 0) GTEST_SKIP() << "cannot loop-mount here: " << make;
    mounted_ = true;
  }
  void TearDown() override {
    if (!mounted_) return;
    // Lazily when busy: a mount must not outlive the test.
    const std::string umount =
        "umount " + mount_.string() + " 2>/dev/null || umount -l " + mount_.string();
    EXPECT_EQ(std::system(umount.c_str()), 0) << umount;
  }
  // Fills the file system: a file written until the write fails.
  void fill() {
    const int fd = ::open((mount_ / "filler").c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    ASSERT_GE(fd, 0);
    std::vector<char> block(1 << 16, 'x');
    while (::write(fd, block.data(), block.size()) > 0) {
    }
    while (::write(fd, block.data(), 1) > 0) {
    }
    EXPECT_EQ(errno, ENOSPC);
    ::close(fd);
  }
  fs::path image_, mount_;
  bool mounted_ = false;
};

TEST_F(RealFullDisk, FramesAndPackagesSayNoSpaceAndKeepTheOldOnes) {
  const fs::path frame = mount_ / "f.png", package = mount_ / "p.vlight";
  ASSERT_EQ(vlight("render " + pkg() + " --pos 0.05,0,0 -q -o " + frame.string()).status, 0);
  const std::string synth = "capture synth --plan " + path("plan.json").string() +
                            " --size 16x12 -q -o " + package.string();
  ASSERT_EQ(vlight(synth).status, 0);
  const std::string old_frame = slurp(frame);
  const auto old_package = package_files(package, true);
  fill();
  CliRun r = vlight("render " + pkg() + " --pos -0.05,0,0 -q -o " + frame.string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find(frame.string() + ": write failed: No space left on device"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(slurp(frame), old_frame);
  CliRun p = vlight("capture synth --plan " + path("plan.json").string() + " --size 32x24 -q -o " +
                    package.string());
  EXPECT_EQ(p.status, 1) << p.err;
  EXPECT_NE(p.err.find(package.string() + ": "), std::string::npos) << p.err;
  EXPECT_NE(p.err.find("No space left on device"), std::string::npos) << p.err;
  EXPECT_EQ(package_files(package, true), old_package);
  EXPECT_EQ(vlight("check " + package.string()).status, 0);
  EXPECT_EQ(leftovers(mount_), std::vector<std::string>{});
}

}  // namespace
}  // namespace vlight::test
