// vlight eval's protocols on a tiny synthetic package: leave-one-out, ground truth from the scene
// (with the off-plane flashlight queries), a truth package; the report's JSON schema; every
// stability case per method; the auto choice.
#include "vlight/eval/evaluate.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "test_support.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/synth.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
using namespace vlight::eval;
using nlohmann::json;

class Eval : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    scene_ = new capture::Scene(capture::sample_scene(64, 48));
    auto plan = capture::make_grid_plan({{5, 5, 0.12}});
    ASSERT_TRUE(plan.ok()) << plan.message();
    capture::SynthOptions o;
    o.progress = false;
    ASSERT_TRUE(capture::synth_package(*scene_, *plan, *dir_ / "tiny.vlight", o).ok());
    auto p = Package::open(*dir_ / "tiny.vlight");
    ASSERT_TRUE(p.ok());
    pkg_ = new Package(std::move(*p));
  }
  static void TearDownTestSuite() {
    delete pkg_;
    delete scene_;
    delete dir_;
  }
  static EvalOptions options() {
    EvalOptions o;
    o.methods = {"nearest", "knn:4", "delaunay", "rbf", "nearfield", "ptm"};
    o.max_queries = 6;
    o.timing_runs = 2;
    o.progress = false;
    return o;
  }
  static TempDir* dir_;
  static capture::Scene* scene_;
  static Package* pkg_;
};
TempDir* Eval::dir_ = nullptr;
capture::Scene* Eval::scene_ = nullptr;
Package* Eval::pkg_ = nullptr;

TEST_F(Eval, QuerySets) {
  for (QuerySet s :
       {QuerySet::kMidpoints, QuerySet::kRandom, QuerySet::kOffPlane, QuerySet::kPath}) {
    auto q = make_queries(*pkg_, s, 10);
    ASSERT_TRUE(q.ok()) << q.message();
    EXPECT_GE(int(q->size()), 2) << to_string(s);
    EXPECT_LE(int(q->size()), 10) << to_string(s);
    for (const Query& x : *q) {
      EXPECT_EQ(x.set, to_string(s));
      const bool off = s == QuerySet::kOffPlane || s == QuerySet::kPath;
      EXPECT_EQ(x.light.position.z > 0.01, off) << to_string(s);
      EXPECT_EQ(x.light.cone_half_angle_deg.has_value(), off);
    }
  }
  EXPECT_EQ(*parse_query_set("off_plane"), QuerySet::kOffPlane);
  EXPECT_FALSE(parse_query_set("nowhere").ok());
}

TEST_F(Eval, LeaveOneOutReportsEveryMethodAndItsFailureCases) {
  auto r = evaluate(*pkg_, options());
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->protocol, Protocol::kLeaveOneOut);
  EXPECT_EQ(int(r->queries.size()), 6);
  ASSERT_EQ(r->methods.size(), 6u);
  for (const MethodResult& m : r->methods) {
    SCOPED_TRACE(m.method);
    EXPECT_TRUE(m.error.empty()) << m.error;
    EXPECT_TRUE(std::isfinite(m.mean.psnr_srgb8_db));
    EXPECT_GT(m.mean.psnr_srgb8_db, 10.0);
    EXPECT_GT(m.mean.ssim, 0.0);
    EXPECT_LE(m.mean.ssim, 1.0);
    EXPECT_GE(m.worst_query, 0);
    EXPECT_GT(m.ms_per_frame, 0.0);
    EXPECT_GT(m.bytes_held, 0u);
    std::set<std::string> names;
    for (const CaseResult& c : m.cases) {
      names.insert(c.name);
      EXPECT_TRUE(c.finite) << c.name;  // never NaN, whatever the case
    }
    EXPECT_EQ(names, (std::set<std::string>{"parallel", "behind_plane", "outside_hull",
                                            "sparse_region", "single_image", "duplicate_lights"}));
    for (const CaseResult& c : m.cases) {
      if (c.name == "parallel") {
        EXPECT_EQ(c.status, "parallel");
      }
      if (c.name == "outside_hull") {
        EXPECT_EQ(c.status, "extrapolated");
      }
      if (c.name == "single_image" && m.method == "ptm") {
        EXPECT_EQ(c.status.rfind("error: ", 0), 0u) << c.status;  // one light cannot fit six terms
      }
      if (c.name == "single_image" && m.method != "ptm") {
        EXPECT_TRUE(c.psnr_srgb8_db.has_value());
      }
      // Duplicates change nothing for the methods that take one light per position (knn and
      // rbf count a duplicate twice: a different, still finite, blend).
      if (c.name == "duplicate_lights" &&
          (m.method == "nearest" || m.method == "delaunay" || m.method == "nearfield")) {
        ASSERT_TRUE(c.psnr_srgb8_db.has_value());
        EXPECT_GT(*c.psnr_srgb8_db, 60.0);
      }
    }
  }
  // Auto: the cheapest within the tolerance of the best.
  double best = -1;
  for (const auto& m : r->methods) best = std::max(best, m.mean.psnr_srgb8_db);
  const MethodResult* pick = nullptr;
  for (const auto& m : r->methods)
    if (m.method == r->auto_method) pick = &m;
  ASSERT_NE(pick, nullptr);
  EXPECT_GE(pick->mean.psnr_srgb8_db, best - r->auto_tolerance_db);
  for (const auto& m : r->methods)
    if (m.mean.psnr_srgb8_db >= best - r->auto_tolerance_db) {
      EXPECT_LE(pick->ms_per_frame, m.ms_per_frame);
    }
  EXPECT_NE(r->auto_reason.find(pick->method), std::string::npos);
}

TEST_F(Eval, GroundTruthSceneOffThePlaneFavoursNearfield) {
  EvalOptions o = options();
  o.methods = {"knn:4", "nearfield"};
  o.protocol = Protocol::kTruthScene;
  o.truth_scene = *scene_;
  o.sets = {QuerySet::kOffPlane, QuerySet::kPath};
  o.max_queries = 9;
  auto r = evaluate(*pkg_, o);
  ASSERT_TRUE(r.ok()) << r.message();
  ASSERT_EQ(r->methods.size(), 2u);
  const auto& knn = r->methods[0].per_set.at("off_plane");
  const auto& nf = r->methods[1].per_set.at("off_plane");
  EXPECT_GT(nf.psnr_srgb8_db, knn.psnr_srgb8_db + 2.0);
  ASSERT_TRUE(r->methods[0].pop.has_value());  // the path gives the stability measure
  EXPECT_GE(*r->methods[0].pop, 0.0);
  // Custom queries replace the sets.
  o.custom_queries = {r->queries[0].light, r->queries[1].light};
  auto c = evaluate(*pkg_, o);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->queries.size(), 2u);
  EXPECT_EQ(c->queries[0].set, "custom");
}

TEST_F(Eval, TruthPackageAndItsSizeCheck) {
  EvalOptions o = options();
  o.methods = {"delaunay"};
  o.protocol = Protocol::kTruthPackage;
  o.truth_package = *dir_ / "tiny.vlight";  // itself: every query at a captured light, exact
  auto r = evaluate(*pkg_, o);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_GE(r->methods[0].mean.psnr_srgb8_db, 99.0);
  EXPECT_NEAR(r->methods[0].mean.ssim, 1.0, 1e-9);
  o.truth_package = *dir_ / "absent.vlight";
  EXPECT_FALSE(evaluate(*pkg_, o).ok());
}

TEST_F(Eval, ReportJsonSchemaAndMarkdown) {
  EvalOptions o = options();
  // hsh:4's 16 terms are not determined by 25 lights within 8 degrees of each other: that
  // method is reported as not available, with the reason, and the others go on.
  o.methods = {"nearest", "hsh:4"};
  auto r = evaluate(*pkg_, o);
  ASSERT_TRUE(r.ok()) << r.message();
  json j = json::parse(report_json(*r));
  EXPECT_EQ(j["format"], "vlight.eval");
  EXPECT_EQ(j["version"], 1);
  for (const char* key : {"package", "width", "height", "lights", "domain", "protocol", "seconds",
                          "queries", "methods", "auto"})
    EXPECT_TRUE(j.contains(key)) << key;
  ASSERT_EQ(j["methods"].size(), 2u);
  EXPECT_FALSE(j["methods"][0].contains("error"));
  ASSERT_TRUE(j["methods"][1].contains("error"));
  EXPECT_NE(j["methods"][1]["error"].get<std::string>().find("do not determine"),
            std::string::npos);
  for (const auto& m : j["methods"]) {
    if (m.contains("error")) continue;
    for (const char* key : {"method", "mean", "per_set", "worst", "ms_per_frame", "bytes_held",
                            "pareto", "cases", "pop"})
      EXPECT_TRUE(m.contains(key)) << key;
    for (const char* key : {"psnr_srgb8_db", "psnr_linear_db", "ssim"})
      EXPECT_TRUE(m["mean"][key].is_number()) << key;
    for (const auto& c : m["cases"])
      for (const char* key : {"name", "status", "finite", "psnr_srgb8_db", "note"})
        EXPECT_TRUE(c.contains(key));
  }
  EXPECT_TRUE(j["auto"]["method"].is_string());
  const std::string md = report_markdown(*r, "chart.png");
  EXPECT_NE(md.find("| nearest |"), std::string::npos);
  EXPECT_NE(md.find("| hsh:4 | not available"), std::string::npos);
  EXPECT_NE(md.find("![accuracy against speed](chart.png)"), std::string::npos);
  EXPECT_NE(md.find("single_image"), std::string::npos);
  o.methods = {"knn:0"};
  EXPECT_FALSE(evaluate(*pkg_, o).ok());
}

}  // namespace
}  // namespace vlight::test
