// Shared pieces of the `vlight` command line: exit codes, error printing, value parsing.
// Each subcommand parses options into a struct and calls one library function.
#pragma once

#include <signal.h>

#include <CLI/CLI.hpp>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/reflectance_model.h"

namespace vlight::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;  // bad data or failed work
inline constexpr int kExitUsage = 2;   // bad command line

// Thrown by option parsers for a bad command-line value; main turns it into exit 2.
struct UsageError {
  std::string message;
};

// Prints "vlight: error: MESSAGE" (one line) to stderr and returns kExitFailed.
int fail(const std::string& message);
int fail(const Error& error);
int usage(const std::string& message);  // same, returns kExitUsage

// While one lives, Ctrl-C (SIGINT) and SIGTERM (unless inherited as ignored) are recorded
// instead of ending the process, so that long work can stop at a point it can resume from; the
// first signal restores the default action, so a second one ends the process at once. The
// previous actions come back when it dies.
class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;

 private:
  struct sigaction previous_[2];
};
// The signal that arrived while an InterruptGuard lived (SIGINT, SIGTERM), or 0.
int interrupting_signal();
inline bool interrupted() { return interrupting_signal() != 0; }

// "A,B,..." -> finite numbers (the command line's one comma parser), or UsageError naming the
// option and `expect`.
std::vector<double> parse_numbers(const std::string& option, const std::string& text,
                                  const char* expect);
// "X,Y,Z" -> three finite numbers, or UsageError naming the option.
glm::dvec3 parse_vec3(const std::string& option, const std::string& text);
// "px,py,pz[,rx,ry,rz]" (an object pose, rotation in degrees) -> 3 or 6 finite numbers, or
// UsageError naming the option.
std::vector<double> parse_object_pose(const std::string& option, const std::string& text);

// Option groups shared by several subcommands, declared once (as COLMAP's OptionManager).
// The virtual light's pose: one (--pos, --dir, --cone) or a path of them (--path); --dir needs
// --pos, --pos and --path exclude each other (CLI11 constraints).
struct PoseOptions {
  std::string pos, dir, path;
  std::optional<double> cone_deg;
  CLI::Option *pos_opt = nullptr, *path_opt = nullptr;  // for other options' needs()
  CLI::Option* cone_opt = nullptr;
  // `*_help`: the subcommand's wording of what they mean.
  void add(CLI::App* app, const std::string& pos_help, const std::string& dir_help,
           const std::string& cone_help,
           const std::string& path_help = "Light pose CSV: px,py,pz,dx,dy,dz[,cone_deg] per row");
  // Usage checks CLI11 cannot state: one of --pos or --path when `required`.
  void check(bool required) const;
  std::optional<glm::dvec3> position() const;   // parsed --pos
  std::optional<glm::dvec3> direction() const;  // parsed --dir (non-zero)
};
// -o and --format: where a command's frames go, one file (its extension gives the format) or a
// directory of frame_NNNN files in --format (lightfield::FrameSink).
struct FrameOutputOptions {
  std::string output, format = "png";
  CLI::Option* format_opt = nullptr;  // for needs()
  void add(CLI::App* app, const std::string& output_help);
};
// --json (one document on stdout, nothing else there) and -q (no progress on stderr).
struct ReportOptions {
  bool json = false, quiet = false;
  void add(CLI::App* app, const std::string& json_help = "Print a JSON report on stdout",
           bool with_quiet = true);
};
// --space (alias --fit-space): the working space of every method's blend or fit, "linear" or
// "display"; empty = each method's own (parse_space_option gives none, or UsageError).
void add_space_option(CLI::App* app, std::string* space);
std::optional<lightfield::FitSpace> parse_space_option(const std::string& space);
// --cache-mb: the image cache's budget (lightfield::Package::set_cache_budget); negative (the
// default) = lightfield::default_cache_budget().
void add_cache_option(CLI::App* app, double* cache_mb);
uint64_t cache_budget_bytes(double cache_mb);
// CLI11's Range lets NaN through: this validator refuses NaN and infinities.
CLI::Validator finite_number();
// An output path: refused inside an existing package (lightfield::check_outside_packages), and
// with `not_a_package`, also when it is one.
CLI::Validator outside_packages(bool not_a_package = false);
// Prints a JSON document on stdout (the only thing on stdout with --json).
void print_json(const nlohmann::json& j);
nlohmann::json to_json(const glm::dvec3& v);

// Each subcommand: add_* registers it; run_* executes it once parsed.
struct Subcommand {
  CLI::App* app = nullptr;
  std::function<int()> run;
};
void add_capture(CLI::App& root, std::vector<Subcommand>* out);
void add_check(CLI::App& root, std::vector<Subcommand>* out);
void add_info(CLI::App& root, std::vector<Subcommand>* out);
void add_prepare(CLI::App& root, std::vector<Subcommand>* out);
void add_render(CLI::App& root, std::vector<Subcommand>* out);
void add_export(CLI::App& root, std::vector<Subcommand>* out);
void add_import(CLI::App& root, std::vector<Subcommand>* out);
void add_eval(CLI::App& root, std::vector<Subcommand>* out);
void add_rv(CLI::App& root, std::vector<Subcommand>* out);    // cmd_modes.cpp
void add_vr(CLI::App& root, std::vector<Subcommand>* out);    // cmd_modes.cpp
void add_view(CLI::App& root, std::vector<Subcommand>* out);  // VLIGHT_BUILD_VIEWER only

}  // namespace vlight::cli
