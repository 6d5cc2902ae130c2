// vlight: the single command line. Each subcommand is a thin call into a library.
#include <cstdio>
#include <exception>

#include "cli_common.h"

int main(int argc, char** argv) {
  using namespace vlight::cli;
  CLI::App app{"vlight: image-based light-field relighting with a virtual flashlight", "vlight"};
  app.set_version_flag("--version", std::string("vlight 0.1.0"));
  app.require_subcommand(1);
  std::vector<Subcommand> subs;
  add_capture(app, &subs);
  add_check(app, &subs);
  add_info(app, &subs);
  add_prepare(app, &subs);
  add_render(app, &subs);
  add_import(app, &subs);
  add_export(app, &subs);
  add_eval(app, &subs);
  add_rv(app, &subs);
  add_vr(app, &subs);
#ifdef VLIGHT_HAVE_VIEWER
  add_view(app, &subs);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0)
      return app.exit(e);  // --help (of the selected subcommand), --version
    return usage(std::string(e.what()) + " (see --help)");
  } catch (const UsageError& e) {
    return usage(e.message);
  }
  try {
    for (auto& s : subs)
      if (s.app->parsed()) return s.run();
    return usage("no subcommand (see vlight --help)");
  } catch (const UsageError& e) {
    return usage(e.message);
  } catch (const std::exception& e) {
    return fail(std::string("internal error: ") + e.what());
  } catch (...) {
    return fail("internal error");
  }
}
