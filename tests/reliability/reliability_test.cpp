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

#include <cmath>
#include <fstream>
#include <functional>
#include <string>

#include "cli_support.h"
#include "vlight/interop/lp.h"

namespace vlight::test {
namespace {
namespace fs = std::filesystem;

// A full disk, as far as the child can tell: every write past 512 bytes fails with EFBIG (the
// signal that would kill it is ignored, as a disk-full write returns ENOSPC instead of killing).
const char* kFull = "trap \"\" XFSZ; ulimit -f 1;";

// Temporaries left in `dir` (".NAME.tmp-PID-N.EXT").
int temporaries(const fs::path& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) ++n;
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
  const fs::path dead = path(".clean.tmp-" + std::to_string(child) + "-0.vlight"),
                 live = path(".clean.tmp-" + std::to_string(::getpid()) + "-7.vlight");
  fs::create_directories(dead / "images");
  fs::create_directories(live);
  ASSERT_EQ(vlight("capture synth --plan " + path("plan.json").string() + " --size 16x12 -q -o " +
                   path("clean.vlight").string())
                .status,
            0);
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(live));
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

}  // namespace
}  // namespace vlight::test
