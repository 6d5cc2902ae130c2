#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_support.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/package.h"

namespace vlight::test {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

int count_lines(const std::string& s) { return int(std::count(s.begin(), s.end(), '\n')); }

// One synthesised package shared by the tests (small: 3x3 lights, 48x36 pixels).
class Cli : public SmallPackageSuite {};

TEST_F(Cli, HelpEverywhere) {
  for (const char* sub : {"", "capture", "capture plan", "capture synth", "capture ingest", "check",
                          "info", "render", "import", "export", "eval"}) {
    CliRun r = vlight(std::string(sub) + " --help");
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << sub << ": " << r.out;
  }
  EXPECT_NE(vlight("render --help").out.find("--pos"), std::string::npos);
  EXPECT_EQ(vlight("--version").status, 0);
}

TEST_F(Cli, UsageErrorsExitTwoWithOneLine) {
  const std::string p = pkg(), o = path("u.png").string();
  const char* bad[] = {
      "",                                               // no subcommand
      "frobnicate",                                     // unknown subcommand
      "render",                                         // missing package
      "render PKG --pos 1,2 -o OUT",                    // malformed vector
      "render PKG --pos 0,0,nan -o OUT",                // non-finite
      "render PKG --pos 0,0,1 --method knn:0 -o OUT",   // bad method
      "render PKG --pos 0,0,1 --ambient 1.5 -o OUT",    // t out of range
      "render PKG --pos 0,0,1 --cone 95 -o OUT",        // cone out of range
      "render PKG --pos 0,0,1 -o out.jpg",              // unknown output type
      "render PKG -o OUT",                              // neither --pos nor --path
      "capture plan -o x.json",                         // neither preset nor levels
      "capture plan --preset nosuch -o x.json",         // unknown preset
      "capture plan --preset dome:95x8 -o x.json",      // a dome ring above the zenith
      "capture plan --preset dome:9x8,9x4 -o x.json",   // two rings at one elevation
      "capture plan --levels 8y8@0.1 -o x.json",        // malformed levels
      "capture synth -o x.vlight",                      // neither plan nor pos
      "capture synth --pos 0,0,1 --size 0x5 -o x.exr",  // bad size
      "render PKG --pos 0,0,1 --cone nan -o OUT",       // NaN slips through a plain range check
      "render PKG --pos 0,0,1 --intensity nan -o OUT",
      "render PKG --pos 0,0,1 --falloff inf -o OUT",
      "capture synth --pos 0,0,1 --falloff nan -o x.exr",
      "capture plan --levels 2x2@0.1 --z nan -o x.json",
  };
  for (std::string args : bad) {
    for (auto [from, to] : {std::pair<std::string, std::string>{"PKG", p}, {"OUT", o}}) {
      auto at = args.find(from);
      if (at != std::string::npos) args.replace(at, from.size(), to);
    }
    CliRun r = vlight(args);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("vlight: error: ", 0), 0u) << args << ": " << r.err;
    EXPECT_EQ(count_lines(r.err), 1) << args << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << args;
  }
  EXPECT_FALSE(fs::exists(o));
}

TEST_F(Cli, CapturePlanPresetAndDrawing) {
  CliRun r = vlight("capture plan --preset naemura2002 --json -o " + path("n.json").string() +
                    " --draw " + path("n.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["lights"], 128);
  EXPECT_GT(j["travel_m"].get<double>(), 0.0);
  json plan = json::parse(slurp(path("n.json")));
  EXPECT_EQ(plan["format"], "vlight.plan");
  EXPECT_EQ(plan["version"], 1);
  EXPECT_EQ(plan["lights"].size(), 128u);
  EXPECT_EQ(plan["lights"][0]["position"][2], 0.0);
  auto h = lightfield::read_image_header(path("n.png"));
  ASSERT_TRUE(h.ok()) << h.message();
  EXPECT_EQ(h->format, "png");
}

// capture calibrate on drawn photographs (a dark disc, a highlight at 0.4 of its radius on a
// ring): a .lp ingest reads, the drawing, --json; positions without their options are a usage
// error; a photograph without a highlight is named, or skipped.
TEST_F(Cli, CaptureCalibrateWritesLightsIngestReads) {
  fs::create_directories(path("cal"));
  for (int k = 0; k < 6; ++k) {
    lightfield::Image img(96, 80, 3);
    const double hx = 47.3 + 8 * std::cos(2 * M_PI * k / 6),
                 hy = 39.6 + 8 * std::sin(2 * M_PI * k / 6);
    for (int j = 0; j < 80; ++j)
      for (int i = 0; i < 96; ++i) {
        double inside = 0;
        for (int q = 0; q < 16; ++q) {
          const double x = i + (q % 4 + 0.5) / 4 - 47.3, y = j + (q / 4 + 0.5) / 4 - 39.6;
          inside += x * x + y * y < 400 ? 1.0 / 16 : 0.0;
        }
        const double dx = i + 0.5 - hx, dy = j + 0.5 - hy;
        const double v =
            0.5 * (1 - inside) + inside * (0.01 + 4.0 * std::exp(-(dx * dx + dy * dy) / 2.88));
        for (int c = 0; c < 3; ++c) img.at(i, j, c) = float(v);
      }
    ASSERT_TRUE(lightfield::write_exr(path("cal") / ("p" + std::to_string(k) + ".exr"), img).ok());
  }
  const std::string photos = path("cal").string();
  CliRun r = vlight("capture calibrate " + photos + " -o " + path("l.lp").string() + " --draw " +
                    path("check.png").string() + " --json -q");
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["lights"].size(), 6u);
  EXPECT_EQ(j["spheres"].size(), 1u);
  EXPECT_TRUE(fs::exists(path("check.png")));
  CliRun in = vlight("capture ingest " + photos + " --lp " + path("l.lp").string() +
                     " --colorspace linear -q -o " + path("cal.vlight").string());
  ASSERT_EQ(in.status, 0) << in.err;
  CliRun both = vlight("capture ingest " + photos + " --calibrate --colorspace linear -q -o " +
                       path("cal2.vlight").string());
  ASSERT_EQ(both.status, 0) << both.err;
  auto pkg = lightfield::Package::open(path("cal2.vlight"));
  ASSERT_TRUE(pkg.ok()) << pkg.message();
  EXPECT_EQ(pkg->manifest().domain.kind, lightfield::DomainKind::kDirectional);
  auto lp_pkg = lightfield::Package::open(path("cal.vlight"));  // the same lights as via the .lp
  ASSERT_TRUE(lp_pkg.ok()) << lp_pkg.message();
  ASSERT_EQ(pkg->size(), 6);
  for (int i = 0; i < 6; ++i)
    EXPECT_LT(glm::length(pkg->manifest().lights[size_t(i)].direction -
                          lp_pkg->manifest().lights[size_t(i)].direction),
              1e-9);
  // --sphere takes one value: the folder after it stays the folder.
  CliRun given = vlight("capture calibrate --sphere 47.3,39.6,20 " + photos + " -q -o " +
                        path("g.lp").string());
  EXPECT_EQ(given.status, 0) << given.err;
  // Positions need the sphere's radius, a camera and two spheres: said before any work.
  CliRun csv = vlight("capture calibrate " + photos + " -o " + path("l.csv").string());
  EXPECT_EQ(csv.status, 2);
  EXPECT_NE(csv.err.find("positions need --sphere-radius"), std::string::npos) << csv.err;
  CliRun bad =
      vlight("capture calibrate " + photos + " --sphere 47,40 -o " + path("x.lp").string());
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("--sphere"), std::string::npos) << bad.err;
  // A photograph without a highlight: named (exit 1), or with --skip-bad left out.
  lightfield::Image dark(96, 80, 3, 0.5f);
  for (int jj = 0; jj < 80; ++jj)
    for (int ii = 0; ii < 96; ++ii)
      if ((ii + 0.5 - 47.3) * (ii + 0.5 - 47.3) + (jj + 0.5 - 39.6) * (jj + 0.5 - 39.6) < 400)
        for (int c = 0; c < 3; ++c) dark.at(ii, jj, c) = 0.01f;
  ASSERT_TRUE(lightfield::write_exr(path("cal") / "p9.exr", dark).ok());
  CliRun missing = vlight("capture calibrate " + photos + " -q -o " + path("m.lp").string());
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.err.find("p9.exr: sphere 1: no highlight"), std::string::npos) << missing.err;
  EXPECT_FALSE(fs::exists(path("m.lp")));
  CliRun skip =
      vlight("capture calibrate " + photos + " --skip-bad -q -o " + path("m.lp").string());
  ASSERT_EQ(skip.status, 0) << skip.err;
  EXPECT_NE(skip.err.find("skipped: p9.exr"), std::string::npos) << skip.err;
}

TEST_F(Cli, CaptureDomePlanAndSynthMakeADirectionalPackage) {
  CliRun r = vlight("capture plan --preset dome --json -o " + path("dome.json").string() +
                    " --draw " + path("dome.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["lights"], 49);
  EXPECT_EQ(j["domain"], "directional");
  json plan = json::parse(slurp(path("dome.json")));
  EXPECT_EQ(plan["source"], "dome:10x18,30x12,50x10,70x8");
  EXPECT_EQ(plan["lights"][48]["direction"], json::parse("[0.0, 0.0, -1.0]"));  // the zenith
  EXPECT_FALSE(plan["lights"][0].contains("position"));
  CliRun s =
      vlight("capture synth --plan " + path("dome.json").string() +
             " --scene dome --size 24x24 --spp 1 -q --json -o " + path("dome.vlight").string());
  ASSERT_EQ(s.status, 0) << s.err;
  json sj = json::parse(s.out);
  EXPECT_EQ(sj["lights"], 49);
  EXPECT_EQ(sj["domain"], "directional");
  CliRun i = vlight("info --json " + path("dome.vlight").string());
  ASSERT_EQ(i.status, 0) << i.err;
  EXPECT_EQ(json::parse(i.out)["domain"], "directional");
  CliRun q = vlight("capture plan --preset dome-queries --json -o " + path("q.json").string());
  ASSERT_EQ(q.status, 0) << q.err;
  EXPECT_EQ(json::parse(q.out)["lights"], 38);
}

TEST_F(Cli, CheckAndInfoOnAGoodPackage) {
  CliRun c = vlight("check --json " + pkg());
  ASSERT_EQ(c.status, 0) << c.err;
  json j = json::parse(c.out);
  EXPECT_EQ(j["ok"], true);
  EXPECT_TRUE(j["problems"].empty());
  CliRun i = vlight("info --json " + pkg());
  ASSERT_EQ(i.status, 0) << i.err;
  json info = json::parse(i.out);
  EXPECT_EQ(info["lights"], 9);
  EXPECT_EQ(info["width"], 48);
  EXPECT_EQ(info["height"], 36);
  EXPECT_EQ(info["domain"], "planar");
  EXPECT_EQ(vlight("info " + pkg()).status, 0);
}

// Issue 14: a command on a package never loads OpenImageIO or OpenCV's videoio (the ~250
// shared libraries that made every start 0.5 s and 130 MB); reading a PNG loads the OpenImageIO
// module, and only then. LD_DEBUG=libs makes the loader name every object it maps, dlopen too.
TEST_F(Cli, CommandsOnPackagesNeverLoadOpenImageIO) {
  auto loads = [](const CliRun& r, const char* lib) {
    return r.err.find(lib) != std::string::npos;
  };
  const std::string png = path("frame.png").string();
  for (const std::string& args :
       {std::string("--help"), "info " + pkg(), "check " + pkg(),
        "render " + pkg() + " --pos 0.05,0.02,0 -o " + png,
        "render " + pkg() + " --pos 0.05,0.02,0 -o " + path("frame.exr").string()}) {
    CliRun r = vlight(args, "LD_DEBUG=libs");
    EXPECT_EQ(r.status, 0) << args;
    EXPECT_FALSE(loads(r, "libOpenImageIO")) << args;
    EXPECT_FALSE(loads(r, "libopencv_videoio")) << args;
    EXPECT_FALSE(loads(r, "libvlight-oiio")) << args;
  }
  // The frame written without OpenImageIO reads back through it (the PNG is a PNG).
  auto in = OIIO::ImageInput::open(png);
  ASSERT_TRUE(in) << png;
  EXPECT_EQ(in->spec().width, 48);
  EXPECT_EQ(in->spec().height, 36);
  EXPECT_EQ(in->spec().nchannels, 3);
  // An import of PNG photographs needs the module: loaded then.
  const fs::path photos = path("photos");
  fs::create_directories(photos);
  fs::copy_file(png, photos / "a.png");
  fs::copy_file(png, photos / "b.png");
  {
    std::ofstream csv(path("photos.csv"));
    csv << "file,x,y,z\na.png,0.1,0,0\nb.png,-0.1,0,0\n";
  }
  CliRun ingest = vlight("capture ingest " + photos.string() + " --csv " +
                             path("photos.csv").string() + " -o " + path("png.vlight").string(),
                         "LD_DEBUG=libs");
  EXPECT_EQ(ingest.status, 0) << ingest.err.substr(
      ingest.err.size() > 2000 ? ingest.err.size() - 2000 : 0);
  EXPECT_TRUE(loads(ingest, "libvlight-oiio")) << "the PNGs were read without the module?";
}

TEST_F(Cli, CheckReportsProblemsWithFileAndField) {
  fs::copy(pkg(), path("broken.vlight"), fs::copy_options::recursive);
  fs::remove(path("broken.vlight/images/0002.exr"));
  std::string img = slurp(path("broken.vlight/images/0005.exr"));
  std::ofstream(path("broken.vlight/images/0005.exr"), std::ios::binary) << img.substr(0, 100);
  CliRun r = vlight("check --json " + path("broken.vlight").string());
  EXPECT_EQ(r.status, 1);
  json j = json::parse(r.out);  // stdout holds only the JSON document
  EXPECT_EQ(j["ok"], false);
  bool missing = false, truncated = false;
  for (const auto& p : j["problems"]) {
    if (p["file"] == "images/0002.exr" && p["field"] == "lights[2].file" &&
        p["what"] == "missing file")
      missing = true;
    if (p["file"] == "images/0005.exr" && p["field"] == "lights[5].bytes") truncated = true;
  }
  EXPECT_TRUE(missing) << r.out;
  EXPECT_TRUE(truncated) << r.out;
  CliRun text = vlight("check " + path("broken.vlight").string());
  EXPECT_EQ(text.status, 1);
  EXPECT_NE(text.err.find("vlight: error: " + path("broken.vlight/images/0002.exr").string() +
                          ": lights[2].file: missing file"),
            std::string::npos)
      << text.err;
  // Rendering from it fails with the file named, and writes nothing.
  CliRun render = vlight("render " + path("broken.vlight").string() + " --pos 0,0,0.5 -o " +
                         path("never.png").string());
  EXPECT_EQ(render.status, 1);
  EXPECT_NE(render.err.find("images/0002.exr"), std::string::npos) << render.err;
  EXPECT_EQ(count_lines(render.err), 1);
  EXPECT_FALSE(fs::exists(path("never.png")));
  EXPECT_EQ(vlight("check " + path("nonexistent.vlight").string()).status, 1);
}

// Every validation problem, through the command line: check exits 1 naming file and field,
// render exits 1 with one line and writes nothing.
TEST_F(Cli, EveryValidationProblemThroughTheCommandLine) {
  struct Case {
    const char* name;
    const char* field;
    std::function<void(json&, const fs::path&)> spoil;
  };
  const Case cases[] = {
      {"missing", "lights[2].file",
       [](json&, const fs::path& p) { fs::remove(p / "images/0002.exr"); }},
      {"checksum", "lights[2].sha256",
       [](json& j, const fs::path&) { j["lights"][2]["sha256"] = std::string(64, 'a'); }},
      {"truncated", "lights[3].bytes",
       [](json&, const fs::path& p) {
         std::string b = slurp(p / "images/0003.exr");
         std::ofstream(p / "images/0003.exr", std::ios::binary) << b.substr(0, b.size() / 2);
       }},
      {"dimensions", "lights[5].file",
       [](json& j, const fs::path& p) {
         ASSERT_TRUE(
             lightfield::write_exr(p / "images/0005.exr", lightfield::Image(8, 8, 3, 0.5f)).ok());
         j["lights"][5]["bytes"] = fs::file_size(p / "images/0005.exr");
         j["lights"][5]["sha256"] = *lightfield::sha256_file(p / "images/0005.exr");
       }},
      {"nan", "lights[6].position[0]",
       [](json& j, const fs::path&) { j["lights"][6]["position"][0] = "NaN"; }},
      {"duplicate", "lights[7].position",
       [](json& j, const fs::path&) { j["lights"][7]["position"] = j["lights"][2]["position"]; }},
      {"zero", "lights", [](json& j, const fs::path&) { j["lights"] = json::array(); }},
      {"newer", "version", [](json& j, const fs::path&) { j["version"] = 2; }},
  };
  for (const auto& c : cases) {
    const fs::path p = path(std::string("bad-") + c.name + ".vlight");
    fs::copy(pkg(), p, fs::copy_options::recursive);
    json j = json::parse(slurp(p / "manifest.json"));
    c.spoil(j, p);
    std::ofstream(p / "manifest.json", std::ios::binary) << j.dump(2);
    CliRun check = vlight("check " + p.string());
    EXPECT_EQ(check.status, 1) << c.name;
    EXPECT_NE(check.err.find(std::string(": ") + c.field + ": "), std::string::npos)
        << c.name << ": " << check.err;
    std::istringstream lines(check.err);
    for (std::string line; std::getline(lines, line);)
      EXPECT_EQ(line.rfind("vlight: error: " + p.string(), 0), 0u) << c.name << ": " << line;
    CliRun js = vlight("check --json " + p.string());
    EXPECT_EQ(js.status, 1);
    EXPECT_EQ(json::parse(js.out)["ok"], false) << c.name;
    const fs::path out = path(std::string("bad-") + c.name + ".png");
    // The dimension and decode problems surface when the image is needed: at a light's own pose.
    CliRun render =
        vlight("render " + p.string() + " --pos 0,0,0.5 --method knn:9 -o " + out.string());
    EXPECT_EQ(render.status, 1) << c.name << ": " << render.err;
    EXPECT_EQ(count_lines(render.err), 1) << c.name << ": " << render.err;
    EXPECT_EQ(render.err.rfind("vlight: error: ", 0), 0u) << c.name;
    EXPECT_FALSE(fs::exists(out)) << c.name;
  }
}

TEST_F(Cli, RenderOneFrameAsPngAndExr) {
  CliRun r = vlight("render " + pkg() +
                    " --pos 0.05,0.02,0.6 --dir 0,0,1 --cone 20 --method delaunay "
                    "--ambient 0.25 --json -o " +
                    path("f.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["lit"], true);
  EXPECT_EQ(j["method"], "delaunay");
  double sum = 0;
  for (const auto& w : j["weights"]) sum += w["weight"].get<double>();
  EXPECT_NEAR(sum, 1.0, 1e-9);
  auto png = lightfield::read_image(path("f.png"));
  ASSERT_TRUE(png.ok());
  EXPECT_EQ(png->width, 48);
  EXPECT_EQ(png->channels, 3);
  // EXR is scene-linear: at a captured light with t = 0 it is the captured image.
  auto pkgo = lightfield::Package::open(pkg());
  ASSERT_TRUE(pkgo.ok());
  glm::dvec3 p = pkgo->manifest().lights[4].position;
  char pos[128];
  std::snprintf(pos, sizeof(pos), "%.17g,%.17g,%.17g", p.x, p.y, p.z);
  ASSERT_EQ(vlight("render " + pkg() + " --pos " + pos + " --dir 0,0,1 --ambient 0 -o " +
                   path("f.exr").string())
                .status,
            0);
  auto exr = lightfield::read_image(path("f.exr"));
  auto captured = lightfield::read_image(fs::path(pkg()) / "images/0004.exr");
  ASSERT_TRUE(exr.ok() && captured.ok());
  EXPECT_EQ(exr->pixels, captured->pixels);
}

TEST_F(Cli, LayersGoIntoOneMultiLayerExr) {
  const std::string args = " --pos 0.05,0.02,0.6 --dir 0,0,1 --cone 15 --ambient 0.25 -o ";
  ASSERT_EQ(vlight("render " + pkg() + args + path("plain.exr").string()).status, 0);
  CliRun r = vlight("render " + pkg() + args + path("layers.exr").string() + " --layers");
  ASSERT_EQ(r.status, 0) << r.err;
  auto layers = lightfield::read_image(path("layers.exr"));
  auto plain = lightfield::read_image(path("plain.exr"));
  ASSERT_TRUE(layers.ok() && plain.ok());
  ASSERT_EQ(layers->channels, 11);  // S.RGB M.Y K.Y A.RGB I.RGB, in the file's channel order
  auto in = OIIO::ImageInput::open(path("layers.exr").string());
  ASSERT_TRUE(in);
  auto channel = [&](const std::string& n) {
    const auto& names = in->spec().channelnames;
    return int(std::find(names.begin(), names.end(), n) - names.begin());
  };
  const int ir = channel("I.R"), ig = channel("I.G"), ib = channel("I.B"), k = channel("K.Y");
  ASSERT_TRUE(ir < 11 && ig < 11 && ib < 11 && k < 11);
  double max_diff = 0, k_min = 1, k_max = 0;
  for (size_t p = 0; p < size_t(layers->width) * layers->height; ++p) {
    const int rgb[3] = {ir, ig, ib};
    for (int c = 0; c < 3; ++c)
      max_diff = std::max(
          max_diff, double(std::abs(layers->pixels[p * 11 + rgb[c]] - plain->pixels[p * 3 + c])));
    k_min = std::min(k_min, double(layers->pixels[p * 11 + k]));
    k_max = std::max(k_max, double(layers->pixels[p * 11 + k]));
  }
  EXPECT_LT(max_diff, 2e-3);  // I is the frame render writes (both stored as half)
  EXPECT_EQ(k_max, 1.0);      // the spot is in the picture...
  EXPECT_EQ(k_min, 0.0);      // ...and so is its edge
  EXPECT_EQ(vlight("render " + pkg() + args + path("layers.png").string() + " --layers").status, 2);
}

TEST_F(Cli, FailureCasesRenderAmbientAndSayWhy) {
  CliRun r =
      vlight("render " + pkg() + " --pos 0,0,0.5 --dir 0,0,-1 --cone 20 --ambient 0.25 --json -o " +
             path("away.exr").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["status"], "pointing_away");
  CliRun behind = vlight("render " + pkg() + " --pos 0,0,2.5 --ambient 0 --json -o " +
                         path("behind.exr").string());
  ASSERT_EQ(behind.status, 0);
  EXPECT_EQ(json::parse(behind.out)["status"], "behind_object");
  CliRun far = vlight("render " + pkg() + " --pos 3,0,0.5 --dir 0,0,1 --json -o " +
                      path("far.exr").string());
  EXPECT_EQ(json::parse(far.out)["status"], "extrapolated");
  CliRun parallel = vlight("render " + pkg() + " --pos 0,0,0.5 --dir 1,0,0 --json -o " +
                           path("par.exr").string());
  EXPECT_EQ(json::parse(parallel.out)["status"], "parallel");
  EXPECT_EQ(far.status, 0);
  EXPECT_EQ(parallel.status, 0);
  EXPECT_EQ(json::parse(parallel.out)["lit"], true);
  auto ambient = lightfield::read_image(fs::path(pkg()) / "ambient.exr");
  ASSERT_TRUE(ambient.ok());
  for (const char* f : {"away.exr", "behind.exr", "far.exr", "par.exr"}) {
    auto img = lightfield::read_image(path(f));
    ASSERT_TRUE(img.ok());
    for (float v : img->pixels) ASSERT_TRUE(std::isfinite(v)) << f;
  }
  // Unlit: exactly t * A (to half precision); behind_object was rendered with t = 0: black.
  auto away = lightfield::read_image(path("away.exr"));
  for (size_t i = 0; i < away->pixels.size(); ++i)
    ASSERT_NEAR(away->pixels[i], 0.25f * ambient->pixels[i], 2e-3f * (1 + ambient->pixels[i]));
  auto behind_img = lightfield::read_image(path("behind.exr"));
  ASSERT_TRUE(behind_img.ok());
  for (float v : behind_img->pixels) ASSERT_EQ(v, 0.0f);
}

TEST_F(Cli, RenderPathWritesFramesAndContactSheet) {
  std::ofstream(path("p.csv")) << "px,py,pz,dx,dy,dz,cone_deg\n0,0,0.5,0,0,1,20\n0.1,0,0.5,0,0,1\n"
                                  "0.2,0.1,0.7,-0.1,0,1,15\n";
  CliRun r = vlight("render " + pkg() + " --path " + path("p.csv").string() +
                    " --cone 25 -q --json -o " + path("frames").string());
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  ASSERT_EQ(j["frames"].size(), 3u);
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%04d.png", i);
    EXPECT_TRUE(fs::exists(path("frames") / name)) << name;
  }
  auto sheet = lightfield::read_image_header(path("frames/contact_sheet.png"));
  ASSERT_TRUE(sheet.ok());
  EXPECT_GT(sheet->width, 48);
  // A bad row is reported with its line; nothing is written.
  std::ofstream(path("bad.csv")) << "0,0,0.5,0,0,1\n0,0,oops,0,0,1\n";
  CliRun bad = vlight("render " + pkg() + " --path " + path("bad.csv").string() + " -o " +
                      path("bad_frames").string());
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("bad.csv:2: pz: not a finite number"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(path("bad_frames")));
}

// --cache-mb: a path rendered within a budget of about one image (of 9) gives the frames a path
// with every image kept gives (images dropped between frames are read again); a bad value is a
// usage error naming the option.
TEST_F(Cli, ACacheBudgetChangesNoFrame) {
  std::ofstream csv(path("walk.csv"));
  csv << "px,py,pz,dx,dy,dz\n";
  for (int i = 0; i < 12; ++i)
    csv << -0.1 + 0.02 * i << "," << 0.08 * std::sin(0.7 * i) << ",0.4,0,0,1\n";
  csv.close();
  for (const char* budget : {"", " --cache-mb 0.015"}) {  // 48x36: 10 KB an image
    CliRun r = vlight("render " + pkg() + " --path " + path("walk.csv").string() + budget +
                      " -q --format exr -o " + path(*budget ? "small" : "all").string());
    ASSERT_EQ(r.status, 0) << r.err;
  }
  for (int i = 0; i < 12; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%04d.exr", i);
    auto a = lightfield::read_image(path("all") / name),
         b = lightfield::read_image(path("small") / name);
    ASSERT_TRUE(a.ok() && b.ok()) << name;
    EXPECT_EQ(a->pixels, b->pixels) << name;
  }
  for (const char* bad : {"0", "-3", "nan", "x"}) {
    CliRun r = vlight("render " + pkg() + " --pos 0,0,0.4 --cache-mb " + bad + " -o " +
                      path("c.png").string());
    EXPECT_EQ(r.status, 2) << bad;
    EXPECT_NE(r.err.find("--cache-mb"), std::string::npos) << r.err;
  }
  CliRun info = vlight("info --json " + pkg());
  ASSERT_EQ(info.status, 0);
  EXPECT_GT(json::parse(info.out)["memory"]["cache_budget_bytes"].get<double>(), 2.5e8);
}

TEST_F(Cli, PathThatFailsMidwayWritesNoFrames) {
  // Light 8's image decodes badly (size and checksum "fixed" in the manifest): the second pose
  // needs it.
  const fs::path p = path("midway.vlight");
  fs::copy(pkg(), p, fs::copy_options::recursive);
  std::string b = slurp(p / "images/0008.exr");
  std::ofstream(p / "images/0008.exr", std::ios::binary) << b.substr(0, b.size() / 2);
  json j = json::parse(slurp(p / "manifest.json"));
  j["lights"][8]["bytes"] = fs::file_size(p / "images/0008.exr");
  std::ofstream(p / "manifest.json", std::ios::binary) << j.dump(2);
  glm::dvec3 p0(j["lights"][0]["position"][0], j["lights"][0]["position"][1], 0.0);
  glm::dvec3 p8(j["lights"][8]["position"][0], j["lights"][8]["position"][1], 0.0);
  std::ofstream(path("midway.csv")) << p0.x << "," << p0.y << ",0.3,0,0,1\n"
                                    << p8.x << "," << p8.y << ",0.3,0,0,1\n";
  fs::create_directories(path("midway_frames"));
  std::ofstream(path("midway_frames/keep.txt")) << "keep";
  CliRun r = vlight("render " + p.string() + " --path " + path("midway.csv").string() +
                    " --method nearest -q -o " + path("midway_frames").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("images/0008.exr"), std::string::npos) << r.err;
  int entries = 0;
  for (auto& e : fs::directory_iterator(path("midway_frames"))) (void)e, ++entries;
  EXPECT_EQ(entries, 1);  // only keep.txt: no frame_0000.png
  for (auto& e : fs::directory_iterator(dir_->path()))
    EXPECT_EQ(e.path().filename().string().find(".midway_frames.tmp"), std::string::npos);
}

TEST_F(Cli, SynthNeverReplacesADirectoryThatIsNotAPackage) {
  fs::create_directories(path("webapp"));
  std::ofstream(path("webapp/manifest.json")) << R"({"name": "app"})";
  std::ofstream(path("webapp/precious.txt")) << "precious";
  CliRun r = vlight("capture synth --plan " + path("plan.json").string() + " --size 16x12 -q -o " +
                    path("webapp").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("not a vlight package"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(path("webapp/precious.txt")), "precious");
}

TEST_F(Cli, FailedRenderLeavesExistingOutputUntouched) {
  std::ofstream(path("keep.png")) << "precious";
  CliRun r = vlight("render " + path("nonexistent.vlight").string() + " --pos 0,0,0.5 -o " +
                    path("keep.png").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("nonexistent.vlight"), std::string::npos);
  EXPECT_EQ(slurp(path("keep.png")), "precious");
}

// In a directional package (an RTI dome) --pos is the light's direction from the object.
TEST_F(Cli, DirectionalPackageTakesTheLightDirection) {
  lightfield::Manifest m;
  m.camera = lightfield::Camera::from_fov(8, 6, 20.0);
  m.domain.kind = lightfield::DomainKind::kDirectional;
  m.domain.object_center = glm::dvec3(0.0);
  const glm::dvec3 dirs[4] = {{0, 0, -1}, {0.6, 0, -0.8}, {0, 0.6, -0.8}, {-0.6, 0, -0.8}};
  for (const auto& d : dirs) {
    lightfield::LightSample s;
    s.direction = d;
    m.lights.push_back(s);
  }
  auto w = lightfield::PackageWriter::begin(path("dome.vlight"), m);
  ASSERT_TRUE(w.ok()) << w.message();
  for (int i = 0; i < 4; ++i)
    ASSERT_TRUE(w->add_image(i, lightfield::Image(8, 6, 3, 0.1f * (i + 1))).ok());
  ASSERT_TRUE(w->commit().ok());
  // Any distance along light 1's direction selects light 1 alone.
  CliRun r = vlight("render " + path("dome.vlight").string() +
                    " --pos 1.2,0,-1.6 --method delaunay --ambient 0 --json -o " +
                    path("dome.exr").string());
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  ASSERT_EQ(j["weights"].size(), 1u) << r.out;
  EXPECT_EQ(j["weights"][0]["light"], 1);
  auto img = lightfield::read_image(path("dome.exr"));
  ASSERT_TRUE(img.ok());
  EXPECT_NEAR(img->pixels[0], 0.2f, 1e-3);
  EXPECT_EQ(json::parse(vlight("info --json " + path("dome.vlight").string()).out)["domain"],
            "directional");
}

TEST_F(Cli, IngestReportsBadPhotographsByNameAndWritesNothing) {
  fs::create_directories(path("photos"));
  std::vector<uint8_t> px(16 * 12 * 3, 100), small(8 * 8 * 3, 100);
  ASSERT_TRUE(lightfield::write_png8(path("photos/a.png"), 16, 12, 3, px).ok());
  ASSERT_TRUE(lightfield::write_png8(path("photos/b.png"), 8, 8, 3, small).ok());
  std::ofstream(path("photos/c.jpg"), std::ios::binary) << "\xff\xd8\xff\xe0 broken";
  std::ofstream(path("photos/dirs.lp")) << "3\na.png 0 0 1\nb.png 0.6 0 0.8\nc.jpg 0 0.6 0.8\n";
  CliRun r = vlight("capture ingest " + path("photos").string() + " --lp " +
                    path("photos/dirs.lp").string() + " -q -o " + path("ingested.vlight").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(count_lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("b.png: 8x8x3"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("c.jpg: "), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("ingested.vlight")));
  CliRun skip = vlight("capture ingest " + path("photos").string() + " --lp " +
                       path("photos/dirs.lp").string() + " --skip-bad -q --json -o " +
                       path("ingested.vlight").string());
  ASSERT_EQ(skip.status, 0) << skip.err;
  json j = json::parse(skip.out);
  EXPECT_EQ(j["images"], 1);
  EXPECT_EQ(j["skipped"].size(), 2u);
  EXPECT_EQ(vlight("check " + path("ingested.vlight").string()).status, 0);
  EXPECT_EQ(vlight("capture ingest " + path("photos").string() + " -o x.vlight").status,
            2);  // no light file
}

TEST_F(Cli, ImportAnRtiFolderAndExportItsLights) {
  fs::create_directories(path("rti"));
  std::vector<uint8_t> px(16 * 12 * 3, 90);
  ASSERT_TRUE(lightfield::write_png8(path("rti/a.png"), 16, 12, 3, px).ok());
  ASSERT_TRUE(lightfield::write_png8(path("rti/b.png"), 16, 12, 3, px).ok());
  std::ofstream(path("rti/dirs.lp")) << "2\na.png 0 0 1\nb.png 0.6 0 0.8\n";
  CliRun imp = vlight("import " + path("rti").string() + " -q -o " + path("rti.vlight").string());
  ASSERT_EQ(imp.status, 0) << imp.err;
  CliRun exp = vlight("export " + path("rti.vlight").string() + " --lp " + path("out.lp").string());
  ASSERT_EQ(exp.status, 0) << exp.err;
  // The exported directions are the imported ones (RTI convention both ways).
  std::string lp = slurp(path("out.lp"));
  EXPECT_EQ(lp.rfind("2\n", 0), 0u) << lp;
  EXPECT_NE(lp.find("rti.vlight/images/0001.exr 0.6 0 0.8"), std::string::npos) << lp;
  EXPECT_EQ(
      vlight("import " + path("nonexistent").string() + " -o " + path("n.vlight").string()).status,
      1);
}

TEST_F(Cli, FittedModelsRenderExportImportAndRenderAgain) {
  const std::string P = pkg();
  // render --method ptm | hsh:N, in both fit spaces.
  CliRun r = vlight("render " + P + " --pos 0.05,0,0 --method ptm --json -q -o " +
                    path("ptm.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["method"], "ptm");
  EXPECT_EQ(j["weights"].size(), 0u);
  EXPECT_TRUE(j.contains("model_direction_rti"));
  r = vlight("render " + P +
             " --pos 0,0.05,0 --method hsh:2 --fit-space linear --cone 25 --ambient 0.2 -q -o " +
             path("hsh.exr").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(vlight("render " + P + " --pos 0,0,0 --method ptm --fit-space log -o x.png").status, 2);
  EXPECT_EQ(vlight("render " + P + " --pos 0,0,0 --method hsh:7 -o x.png").status, 2);
  // 9 lights cannot determine hsh:4's 16 terms: a clear failure, exit 1.
  r = vlight("render " + P + " --pos 0,0,0 --method hsh:4 -q -o " + path("x.png").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("at least 16 lights"), std::string::npos) << r.err;

  // export: .ptm (LRGB and RGB), .rti, a model EXR; then import and render those files.
  r = vlight("export " + P + " -q --ptm " + path("m.ptm").string() + " --hsh " +
             path("m.rti").string() + " --order 2 --model " + path("m.exr").string() +
             " --method ptm --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(path("m.ptm")).rfind("PTM_1.2\nPTM_FORMAT_LRGB\n48\n36\n", 0), 0u);
  EXPECT_EQ(slurp(path("m.rti")).rfind("#HSH1.2\n3\n48 36 3\n4 2 1\n", 0), 0u);
  ASSERT_EQ(
      vlight("export " + P + " -q --ptm " + path("rgb.ptm").string() + " --ptm-format rgb").status,
      0);
  EXPECT_EQ(slurp(path("rgb.ptm")).rfind("PTM_1.2\nPTM_FORMAT_RGB\n", 0), 0u);
  EXPECT_EQ(vlight("export " + P + " --model " + path("n.exr").string()).status, 2);  // no --method
  // kernel:K as a model file: its build time and bytes reported, described by info, rendered on
  // its own; a blend has no model file.
  r = vlight("export " + P + " -q --model " + path("k.exr").string() + " --method kernel:3 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  json kj = json::parse(r.out);
  EXPECT_EQ(kj["method"], "kernel:3");
  EXPECT_EQ(kj["fit_space"], "display");
  EXPECT_EQ(kj["terms"], 4);
  EXPECT_GT(kj["build_seconds"].get<double>(), 0.0);
  EXPECT_EQ(kj["bytes"], 4 * 48 * 36 * 3 * 2);
  r = vlight("info " + path("k.exr").string() + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["kernel_lights"], 9);
  r = vlight("render " + path("k.exr").string() + " --pos 0.1,-0.2,-1 -q -o " +
             path("k.png").string());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(
      vlight("export " + P + " --model " + path("d.exr").string() + " --method delaunay").status,
      2);
  EXPECT_EQ(vlight("export " + path("k.exr").string() + " --hsh " + path("k.rti").string()).status,
            1);                                // an RTI file holds HSH only
  EXPECT_EQ(vlight("export " + P).status, 2);  // nothing to export
  r = vlight("import " + path("m.ptm").string() + " --json -o " + path("imported.exr").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["method"], "ptm");
  r = vlight("info " + path("m.rti").string() + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["method"], "hsh:2");
  EXPECT_EQ(json::parse(r.out)["width"], 48);
  for (const char* f : {"imported.exr", "m.rti", "m.ptm", "rgb.ptm", "m.exr"}) {
    r = vlight("render " + path(f).string() + " --pos 0.1,-0.2,-1 -q -o " +
               path(std::string(f) + ".png").string());
    EXPECT_EQ(r.status, 0) << f << ": " << r.err;
    EXPECT_TRUE(fs::exists(path(std::string(f) + ".png"))) << f;
  }
  // A path of poses over a model file: frames and a contact sheet.
  std::ofstream(path("model_path.csv")) << "0.1,0,-1,0,0,1\n-0.1,0,-1,0,0,1\n0,0,1,0,0,1\n";
  r = vlight("render " + path("m.rti").string() + " --path " + path("model_path.csv").string() +
             " -q -o " + path("model_frames").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(path("model_frames/frame_0002.png")));
  // What a model file cannot do is a usage error; a model of the wrong kind, a failure.
  EXPECT_EQ(vlight("render " + path("m.ptm").string() + " --pos 0,0,-1 --cone 20 -o x.png").status,
            2);
  EXPECT_EQ(
      vlight("render " + path("m.ptm").string() + " --pos 0,0,-1 --method knn:4 -o x.png").status,
      2);
  EXPECT_EQ(
      vlight("render " + path("m.ptm").string() + " --pos 0,0,-1 --ambient 0.3 -o x.png").status,
      2);
  EXPECT_EQ(vlight("export " + path("m.ptm").string() + " --hsh " + path("w.rti").string()).status,
            1);
  EXPECT_FALSE(fs::exists(path("w.rti")));
  ASSERT_EQ(
      vlight("export " + path("m.exr").string() + " --ptm " + path("conv.ptm").string()).status, 0);
  EXPECT_EQ(
      vlight("import " + path("m.ptm").string() + " -o " + path("bad-ext.vlight").string()).status,
      2);
  // Options that would be ignored are refused.
  EXPECT_EQ(
      vlight("render " + path("m.rti").string() + " --pos 0,0,-1 --dir 0,0,1 -o x.png").status, 2);
  EXPECT_EQ(
      vlight("render " + P + " --pos 0,0,0 --method nearfield --space display -o x.png").status, 2);
  EXPECT_EQ(vlight("export " + P + " --lp " + path("y.lp").string() + " --ptm-format rgb").status,
            2);
  EXPECT_EQ(vlight("export " + P + " --lp " + path("y.lp").string() + " --method ptm").status, 2);
  EXPECT_EQ(
      vlight("export " + path("m.rti").string() + " --hsh " + path("z.rti").string() + " --order 2")
          .status,
      2);
  EXPECT_EQ(vlight("eval " + P + " --sets path").status, 2);
}

TEST_F(Cli, MalformedModelFilesFailWithOneLineNamingTheFile) {
  std::ofstream(path("bad.ptm"), std::ios::binary) << "PTM_1.2\nPTM_FORMAT_RGB\n9 9\n";
  CliRun r =
      vlight("render " + path("bad.ptm").string() + " --pos 0,0,-1 -o " + path("bad.png").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(count_lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("bad.ptm: scale 0"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("bad.png")));
  std::ofstream(path("bad.rti"), std::ios::binary) << "#HSH1.2\n3\n4 4 3\n9 2 1\n";
  r = vlight("import " + path("bad.rti").string() + " -o " + path("bad.exr").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("bad.rti: scale and bias: truncated"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("bad.exr")));
}

TEST_F(Cli, EvalWritesJsonChartReportAndPicksAMethod) {
  const std::string P = pkg();
  CliRun r =
      vlight("eval " + P +
             " --methods nearest,delaunay,nearfield --truth-scene sample --sets off_plane,path" +
             " --max-queries 4 --runs 2 --auto -q --json --chart " + path("eval.png").string() +
             " --report " + path("eval.md").string());
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);  // --json: one document on stdout, nothing else
  EXPECT_FALSE(j["auto"].is_null()) << r.out;
  EXPECT_EQ(j["protocol"], "truth_scene");
  EXPECT_EQ(j["methods"].size(), 3u);
  auto in = OIIO::ImageInput::open(path("eval.png").string());
  ASSERT_TRUE(in);
  EXPECT_EQ(in->spec().width, 960);
  EXPECT_EQ(in->spec().height, 640);
  in->close();
  const std::string md = slurp(path("eval.md"));
  EXPECT_NE(md.find("| nearfield |"), std::string::npos);
  EXPECT_NE(md.find("(eval.png)"), std::string::npos);
  // Leave-one-out is the default protocol.
  r = vlight("eval " + P + " --methods knn:4 --max-queries 3 --runs 1 -q");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("knn:4"), std::string::npos);
  // Bad command lines exit 2, bad data 1, each with one line.
  EXPECT_EQ(vlight("eval " + P + " --methods knn:0").status, 2);
  EXPECT_EQ(vlight("eval " + P + " --truth-scene sample --sets nowhere").status, 2);
  EXPECT_EQ(vlight("eval " + P + " --chart x.jpg").status, 2);
  EXPECT_EQ(vlight("eval " + P + " --queries q.csv").status, 2);
  r = vlight("eval " + P + " --truth " + path("absent.vlight").string() + " -q");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(count_lines(r.err), 1) << r.err;
}

// eval --auto --save: the package remembers its best method, render and info use it.
TEST_F(Cli, EvalAutoSaveRecordsTheMethodThatRenderThenUses) {
  const fs::path copy = path("rec.vlight");
  fs::remove_all(copy);
  fs::copy(pkg(), copy, fs::copy_options::recursive);
  const std::string P = copy.string();
  CliRun r = vlight("eval " + P + " --methods nearest,knn:4@display,kernel --max-queries 9 " +
                    "--runs 1 --auto --save -q --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json report = json::parse(r.out);
  const std::string chosen = report["auto"]["method"];
  r = vlight("info " + P + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const json info = json::parse(r.out);
  ASSERT_TRUE(info.contains("recommendation")) << r.out;
  EXPECT_EQ(info["recommendation"]["method"], chosen);
  EXPECT_EQ(info["recommendation"]["protocol"], "leave_one_out");
  EXPECT_EQ(info["recommendation"]["queries"], 9);
  EXPECT_GT(info["recommendation"]["psnr_srgb8_db"].get<double>(), 0.0);
  EXPECT_EQ(vlight("check " + P).status, 0);  // the package is still whole
  // render without --method uses it; with --method, the method given.
  r = vlight("render " + P + " --pos 0.05,0,0 -q --json -o " + path("rec.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["method"], chosen);
  r = vlight("render " + P + " --pos 0.05,0,0 --method nearest -q --json -o " +
             path("rec.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["method"], "nearest");
  // A budget no method meets saves nothing and says why, in one line.
  r = vlight("eval " + P + " --methods nearest --max-queries 2 --runs 1 --auto --save " +
             "--budget-ms 0.000001 -q");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(count_lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("budget"), std::string::npos) << r.err;
  EXPECT_EQ(vlight("eval " + P + " --save").status, 2);  // --save needs --auto
  // A recommendation this build does not know is an error naming the field.
  std::string manifest = slurp(copy / "manifest.json");
  const size_t at = manifest.find("\"method\": \"" + chosen + "\"");
  ASSERT_NE(at, std::string::npos);
  manifest.replace(at, 12 + chosen.size(), "\"method\": \"nosuch:3\"");
  { std::ofstream(copy / "manifest.json", std::ios::trunc) << manifest; }
  r = vlight("render " + P + " --pos 0.05,0,0 -q -o " + path("rec.png").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("recommendation.method"), std::string::npos) << r.err;
}

TEST_F(Cli, GroundTruthFrame) {
  CliRun r = vlight("capture synth --pos 0,0,0.5 --dir 0,0,1 --cone 20 --size 40x30 --json -o " +
                    path("gt.exr").string());
  ASSERT_EQ(r.status, 0) << r.err;
  auto img = lightfield::read_image(path("gt.exr"));
  ASSERT_TRUE(img.ok());
  EXPECT_EQ(img->width, 40);
  EXPECT_EQ(img->height, 30);
}

TEST_F(Cli, BadSceneAndPlanFilesNameTheirFields) {
  std::ofstream(path("bad_plan.json"))
      << R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [0, "x", 0]}]})";
  CliRun r = vlight("capture synth --plan " + path("bad_plan.json").string() + " -o " +
                    path("x.vlight").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("bad_plan.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("lights[0].position"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("x.vlight")));
  std::ofstream(path("bad_scene.json")) << "{not json";
  CliRun s = vlight("capture synth --scene " + path("bad_scene.json").string() +
                    " --pos 0,0,1 -o " + path("y.exr").string());
  EXPECT_EQ(s.status, 1);
  EXPECT_NE(s.err.find("bad_scene.json"), std::string::npos) << s.err;
  EXPECT_FALSE(fs::exists(path("y.exr")));
}

// The README's first command, in a reduced form: the demo script on a small image size, with the
// binary already built.
TEST(Demo, ReadmeFirstCommandProducesFramesAndContactSheet) {
  TempDir dir;
  std::string cmd = std::string("VLIGHT=") + VLIGHT_BINARY + " bash " + VLIGHT_SOURCE_DIR +
                    "/scripts/demo.sh --no-install --no-build --size 80x60 --out " +
                    dir.path().string() + " > " + (dir / "log.txt").string() + " 2>&1";
  int raw = std::system(cmd.c_str());
  ASSERT_EQ(WEXITSTATUS(raw), 0) << slurp(dir / "log.txt");
  std::string log = slurp(dir / "log.txt");
  EXPECT_NE(log.find("contact sheet: " + (dir / "frames/contact_sheet.png").string()),
            std::string::npos)
      << log;
  int frames = 0;
  for (auto& e : fs::directory_iterator(dir / "frames"))
    frames += e.path().filename().string().rfind("frame_", 0) == 0;
  EXPECT_EQ(frames, 48);
  auto sheet = lightfield::read_image_header(dir / "frames/contact_sheet.png");
  ASSERT_TRUE(sheet.ok());
  EXPECT_EQ(sheet->format, "png");
  EXPECT_TRUE(fs::exists(dir / "plan.png"));
  EXPECT_TRUE(lightfield::check_package(dir / "sample.vlight").empty());
}

}  // namespace
}  // namespace vlight::test
