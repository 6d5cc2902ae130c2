// vlight export PKG --lp OUT.lp; vlight import FOLDER --lp DIRS.lp -o PKG (an RTI capture).
// (.ptm / .rti models join these with the PTM and HSH fits.)
#include <cstdio>
#include <filesystem>

#include "cli_common.h"
#include "vlight/capture/ingest.h"
#include "vlight/interop/lp.h"
#include "vlight/lightfield/package.h"

namespace vlight::cli {
namespace fs = std::filesystem;

void add_export(CLI::App& root, std::vector<Subcommand>* out) {
  struct Options {
    std::string package, lp;
    bool json = false;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* app = root.add_subcommand("export", "Export a package's lights for other tools (RTI .lp)");
  app->add_option("package", opt->package, "Package directory (NAME.vlight)")->required();
  app->add_option("--lp", opt->lp, "Write the lights as an RTI .lp file (directions, RTI convention)")
      ->required();
  app->add_flag("--json", opt->json, "Print a JSON report on stdout");
  out->push_back({app, [opt]() {
    auto pkg = lightfield::Package::open(opt->package);
    if (!pkg) return fail(pkg.error());
    const auto& m = pkg->manifest();
    std::vector<interop::LpEntry> entries;
    for (const auto& l : m.lights) {
      // Planar packages: the direction from the object centre to the light.
      glm::dvec3 d = m.domain.kind == lightfield::DomainKind::kDirectional
                         ? l.direction
                         : l.position - m.domain.object_center;
      if (!(glm::length(d) > 0)) return fail(opt->package + ": a light stands at the object centre");
      // Image paths relative to the .lp's folder, as RTI tools expect.
      fs::path image = fs::absolute(fs::path(opt->package) / l.file);
      fs::path rel = image.lexically_relative(fs::absolute(fs::path(opt->lp)).parent_path());
      entries.push_back({rel.empty() ? image.string() : rel.string(),
                         interop::rig_to_rti(glm::normalize(d)), 0});
    }
    if (Status s = interop::write_lp(opt->lp, entries); !s) return fail(s.error());
    if (opt->json) print_json({{"lp", opt->lp}, {"lights", entries.size()}});
    else std::printf("wrote %s: %zu lights\n", opt->lp.c_str(), entries.size());
    return kExitOk;
  }});
}

void add_import(CLI::App& root, std::vector<Subcommand>* out) {
  struct Options {
    std::string folder, lp, output;
    bool json = false, quiet = false;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* app = root.add_subcommand(
      "import", "Import an RTI capture (a folder of photographs with its .lp) as a package");
  app->add_option("folder", opt->folder, "Folder of the photographs")->required();
  app->add_option("--lp", opt->lp, "The capture's .lp file (default: FOLDER/*.lp when there is one)");
  app->add_option("-o,--output", opt->output, "PKG.vlight")->required();
  app->add_flag("--json", opt->json, "Print a JSON report on stdout");
  app->add_flag("-q,--quiet", opt->quiet, "No progress on stderr");
  out->push_back({app, [opt]() {
    capture::IngestOptions o;
    o.folder = opt->folder;
    o.progress = !opt->quiet;
    if (!opt->lp.empty()) {
      o.lp = opt->lp;
    } else {
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(opt->folder, ec))
        if (e.path().extension() == ".lp") {
          if (!o.lp.empty()) throw UsageError{opt->folder + ": several .lp files; name one with --lp"};
          o.lp = e.path();
        }
      if (o.lp.empty()) return fail(opt->folder + ": no .lp file (name one with --lp)");
    }
    auto r = capture::ingest(o, opt->output);
    if (!r) return fail(r.error());
    for (const auto& w : r->warnings) std::fprintf(stderr, "vlight: warning: %s\n", w.c_str());
    if (opt->json) print_json({{"package", opt->output}, {"images", r->images}, {"lp", o.lp.string()}});
    else std::printf("wrote %s: %d images from %s\n", opt->output.c_str(), r->images, o.lp.string().c_str());
    return kExitOk;
  }});
}

}  // namespace vlight::cli
