#include "cli_common.h"

#include <signal.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "vlight/lightfield/package.h"

namespace vlight::cli {

int fail(const std::string& message) {
  std::string line = message;
  for (char& c : line)
    if (c == '\n') c = ' ';
  std::fprintf(stderr, "vlight: error: %s\n", line.c_str());
  return kExitFailed;
}

int fail(const Error& error) { return fail(error.message); }

int usage(const std::string& message) {
  fail(message);
  return kExitUsage;
}

void add_space_option(CLI::App* app, std::string* space) {
  app->add_option("--space,--fit-space", *space,
                  "Working space of the blend or fit: linear (scene-linear) or display "
                  "(sRGB-encoded, as RTI tools); default: the method's own (README \"Working "
                  "space\")");
}

void add_cache_option(CLI::App* app, double* cache_mb) {
  app->add_option("--cache-mb", *cache_mb,
                  "Memory for the package's images, MB: the least recently used are dropped "
                  "beyond it (default: a quarter of this machine's memory; vlight info says how "
                  "much)")
      ->check(finite_number())
      ->check(CLI::Range(0.001, 1e9));
}

uint64_t cache_budget_bytes(double cache_mb) {
  return cache_mb < 0 ? lightfield::default_cache_budget() : uint64_t(cache_mb * 1e6);
}

CLI::Validator outside_packages(bool not_a_package) {
  return CLI::Validator(
      [not_a_package](std::string& path) -> std::string {
        const Status s = lightfield::check_outside_packages(path, not_a_package);
        return s ? std::string() : s.message();
      },
      "PATH", "outside_packages");
}

std::optional<lightfield::FitSpace> parse_space_option(const std::string& space) {
  if (space.empty()) return std::nullopt;
  auto s = lightfield::parse_fit_space(space);
  if (!s) throw UsageError{"--space: " + s.message()};
  return *s;
}

std::vector<double> parse_numbers(const std::string& option, const std::string& text,
                                  const char* expect) {
  std::vector<double> v;
  const char* p = text.c_str();
  while (true) {
    char* end = nullptr;
    const double x = std::strtod(p, &end);
    if (end == p || !std::isfinite(x)) break;
    v.push_back(x);
    p = end;
    if (*p != ',') break;
    ++p;
  }
  if (*p != '\0' || v.empty())
    throw UsageError{option + ": expected " + expect + ", got '" + text + "'"};
  return v;
}

glm::dvec3 parse_vec3(const std::string& option, const std::string& text) {
  const char* expect = "X,Y,Z (three finite numbers)";
  const std::vector<double> v = parse_numbers(option, text, expect);
  if (v.size() != 3) throw UsageError{option + ": expected " + expect + ", got '" + text + "'"};
  return {v[0], v[1], v[2]};
}

std::vector<double> parse_object_pose(const std::string& option, const std::string& text) {
  const char* expect = "px,py,pz or px,py,pz,rx,ry,rz (finite numbers)";
  std::vector<double> v = parse_numbers(option, text, expect);
  if (v.size() != 3 && v.size() != 6)
    throw UsageError{option + ": expected " + expect + ", got '" + text + "'"};
  return v;
}

void PoseOptions::add(CLI::App* app, const std::string& pos_help, const std::string& dir_help,
                      const std::string& cone_help, const std::string& path_help) {
  pos_opt = app->add_option("--pos", pos, pos_help);
  app->add_option("--dir", dir, dir_help)->needs(pos_opt);
  cone_opt = app->add_option("--cone", cone_deg, cone_help)
                 ->check(finite_number())
                 ->check(CLI::Range(1e-6, 89.999));
  path_opt = app->add_option("--path", path, path_help)->excludes(pos_opt);
}

void PoseOptions::check(bool required) const {
  if (required && pos.empty() && path.empty())
    throw UsageError{"give either --pos (one light pose) or --path (a pose CSV)"};
}

std::optional<glm::dvec3> PoseOptions::position() const {
  if (pos.empty()) return std::nullopt;
  return parse_vec3("--pos", pos);
}

std::optional<glm::dvec3> PoseOptions::direction() const {
  if (dir.empty()) return std::nullopt;
  const glm::dvec3 d = parse_vec3("--dir", dir);
  if (!(glm::length(d) > 0)) throw UsageError{"--dir: zero-length direction"};
  return d;
}

void FrameOutputOptions::add(CLI::App* app, const std::string& output_help) {
  app->add_option("-o,--output", output, output_help)
      ->required()
      ->check(outside_packages(/*not_a_package=*/true));
  format_opt = app->add_option("--format", format,
                               "Frame format when the frames go to a directory: png or exr")
                   ->capture_default_str()
                   ->check(CLI::IsMember({"png", "exr"}));
}

void ReportOptions::add(CLI::App* app, const std::string& json_help, bool with_quiet) {
  app->add_flag("--json", json, json_help);
  if (with_quiet) app->add_flag("-q,--quiet", quiet, "No progress on stderr");
}

void print_json(const nlohmann::json& j) {
  // Invalid UTF-8 (a Latin-1 file name, say) is replaced, never thrown.
  std::cout << j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << std::endl;
}

CLI::Validator finite_number() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        char* end = nullptr;
        double v = std::strtod(s.c_str(), &end);
        if (end == s.c_str() || *end != '\0' || !std::isfinite(v))
          return "not a finite number: " + s;
        return "";
      },
      "FINITE");
}

nlohmann::json to_json(const glm::dvec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); }

namespace {
std::atomic<int> g_signal{0};  // the signal that interrupted, 0 = none (lock-free: signal-safe)
static_assert(std::atomic<int>::is_always_lock_free);
extern "C" void on_interrupt(int sig) {
  g_signal.store(sig);
  struct sigaction dfl {};
  dfl.sa_handler = SIG_DFL;
  ::sigaction(sig, &dfl, nullptr);  // a second Ctrl-C ends the process at once
}
}  // namespace

InterruptGuard::InterruptGuard() {
  g_signal.store(0);
  struct sigaction on {};
  on.sa_handler = on_interrupt;
  sigemptyset(&on.sa_mask);
  const int signals[2] = {SIGINT, SIGTERM};
  for (int i = 0; i < 2; ++i) {
    ::sigaction(signals[i], nullptr, &previous_[i]);
    // An ignored signal stays ignored (a background job of a non-interactive shell).
    if (previous_[i].sa_handler != SIG_IGN) ::sigaction(signals[i], &on, nullptr);
  }
}
InterruptGuard::~InterruptGuard() {
  ::sigaction(SIGINT, &previous_[0], nullptr);
  ::sigaction(SIGTERM, &previous_[1], nullptr);
}
int interrupting_signal() { return g_signal.load(); }

}  // namespace vlight::cli
