// `vlight eval`: every method on one dataset, accuracy against speed, and where each breaks.
// Protocols: against ground truth rendered from the synthetic scene at any set of virtual
// lights, against a ground-truth package (its lights are the queries), or leave-one-out on any
// package (each captured image predicted from the others).
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "vlight/capture/scene.h"
#include "vlight/eval/metrics.h"
#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/methods.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/reflectance_model.h"
#include "vlight/lightfield/types.h"

namespace vlight::eval {

// Built-in query sets. midpoints: halfway between each light and its nearest neighbour (on the
// plane); random: uniform on the plane inside the lights' hull; off_plane: flashlights between
// the plane and the object at 1/6, 1/3 and 1/2 of its distance, cone 30 degrees, aimed at the
// object; path: a smooth flashlight path (a Lissajous figure at 1/3 of the distance, cone 30).
// Directional packages: midpoints and random are directions, off_plane and path are refused.
enum class QuerySet { kMidpoints, kRandom, kOffPlane, kPath };
const char* to_string(QuerySet set);
Expected<QuerySet> parse_query_set(const std::string& text);

struct Query {
  lightfield::VirtualLight light;
  std::string set;    // the query set's name, or "custom", "leave_one_out", "truth_package"
  int held_out = -1;  // leave-one-out / truth package: the light whose image is the reference
};

Expected<std::vector<Query>> make_queries(const lightfield::Package& package, QuerySet set,
                                          int count, uint32_t seed = 1);

enum class Protocol { kTruthScene, kTruthPackage, kLeaveOneOut };
const char* to_string(Protocol protocol);

struct EvalOptions {
  // The registry's default set (methods.h); a method the package cannot have is reported so.
  std::vector<std::string> methods = lightfield::default_method_names();
  Protocol protocol = Protocol::kLeaveOneOut;
  std::optional<capture::Scene> truth_scene;  // kTruthScene
  std::filesystem::path truth_package;        // kTruthPackage
  std::vector<QuerySet> sets = {QuerySet::kMidpoints, QuerySet::kOffPlane, QuerySet::kPath};
  std::vector<lightfield::VirtualLight> custom_queries;  // kTruthScene: replaces `sets`
  int max_queries = 32;  // per set (leave-one-out: lights, evenly spaced)
  // Leave-one-out: the lights held out, by package index (instead of max_queries evenly
  // spaced): a choice made on some lights can be checked on others.
  std::vector<int> held_out;
  int timing_runs = 7;  // timed frames per method, after 2 warm-up frames
  double auto_tolerance_db = 0.25;
  // The auto choice only among methods at most this many ms per frame (at the package's
  // resolution, on this machine); 0 = no budget.
  double budget_ms = 0;
  // Every method's working space; none = each method's own (a name's @space, else its default).
  std::optional<lightfield::FitSpace> space;
  // neural, neural-student: the trained model file (vlight export --model M.exr --method
  // neural). A trained model has seen every light: it is measured against truth only.
  std::filesystem::path model_file;
  bool progress = true;
  Status check() const;
};

// One stability case, per method: a defined result and a status, never a crash.
struct CaseResult {
  std::string
      name;  // parallel, behind_plane, outside_hull, sparse_region, single_image, duplicate_lights
  std::string status;  // the query status, or "error: ..." when the method cannot be built
  bool finite = true;  // no NaN or infinity in the frame
  std::optional<double> psnr_srgb8_db;  // against a reference where one exists
  std::string note;
};

struct MethodResult {
  std::string method;
  std::string error;  // non-empty: the method could not be built here
  Quality mean;       // over all queries
  std::map<std::string, Quality> per_set;
  double worst_psnr_srgb8_db = 0;
  int worst_query = -1;
  double ms_per_frame = 0;          // median of timing_runs frames after warm-up
  double start_seconds = 0;         // building the method on the whole package (fits, Gram, planes)
  lightfield::MethodTuning tuning;  // what it chose on the whole package (kernel's width)
  uint64_t bytes_held = 0;          // the method's own buffers plus the images it loaded
  std::optional<double> pop;        // path: largest excess frame-to-frame change (0..255)
  // Mean ghost_share (metrics.h) over the queries, 0..1: half shadows where the truth has none.
  std::optional<double> ghost;
  std::vector<CaseResult> cases;
  bool pareto = false;
};

struct Report {
  std::string package;
  int width = 0, height = 0, lights = 0;
  std::string domain;
  Protocol protocol = Protocol::kLeaveOneOut;
  std::vector<Query> queries;
  std::vector<MethodResult> methods;
  // The cheapest within auto_tolerance_db of the best mean, among those within the budget.
  std::string auto_method;
  std::string auto_reason;
  double auto_tolerance_db = 0.25;
  double budget_ms = 0;
  std::filesystem::path model_file;  // EvalOptions::model_file, absolute
  double seconds = 0;                // the whole evaluation
};

// The candidates of `vlight eval --auto` without --methods: the default set that the
// package's domain supports, and kernel, kernel:24 (when the package has more than 25 lights),
// delaunay@display and knn:4@display; flow when the package has its flow fields (vlight
// prepare --flow); with a trained model file (`model_file`, may be empty),
// neural, and neural-student when the file has a student.
std::vector<std::string> auto_candidates(const lightfield::Package& package,
                                         const std::filesystem::path& model_file = {});

// The auto choice as a package recommendation (manifest.h's Recommendation); fails when the
// report has no auto choice.
Expected<lightfield::Recommendation> recommendation(const Report& report);

Expected<Report> evaluate(const lightfield::Package& package, const EvalOptions& options);

std::string report_json(const Report& report);  // every number
// The report as Markdown: the table, the auto choice, the stability cases; `chart_file` (may
// be empty) is linked as an image.
std::string report_markdown(const Report& report, const std::string& chart_file);

}  // namespace vlight::eval
