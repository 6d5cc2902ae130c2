// The method registry (DESIGN.md "Selection and interpolation"): every relighting method, by its
// stable name, with its parameter, traits, one-line description and factory. Help texts,
// default lists, the viewer's method keys, eval's default set and the tests' method matrix all
// come from here. A method is one file in lightfield/methods/src/ plus one line in
// lightfield/methods/src/methods.def (README "Adding a method").
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/reflectance_model.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

class Package;
class Interpolant;
class FrameProducer;

// What a method is, as the user and the evaluation need to know it.
struct MethodTraits {
  bool exact_at_samples = false;  // reproduces a captured image at its light
  bool continuous = false;        // the frame changes continuously with the light
  bool planar = true;             // works on packages of light positions (the paper's plane)
  bool directional = true;        // works on packages of light directions (RTI domes)
  bool fitted = false;            // fits a per-pixel model from every image at start-up
  bool per_pixel = false;         // weights differ per pixel (FrameInfo::weights stays empty)
  bool signed_weights = false;    // weights may be negative (they still sum to 1)
  bool reads_all_images = false;  // reads every image at start-up (as fitted methods do)
  bool trained = false;           // rendered from a trained model file (RelightOptions::model_file)
  // The working space of its blend or fit when none is asked for (the one measured better,
  // README "Working space"), and whether it can blend display-referred values at all.
  FitSpace default_space = FitSpace::kLinear;
  bool display_space = true;
  // Bytes the method holds per image pixel beyond the package's images (fitted planes), for
  // the entry's parameter.
  int (*bytes_per_pixel)(int parameter) = nullptr;
};

// What a factory is given. Everything referenced outlives the producer.
struct MethodContext {
  const Package& package;
  const LightGrid& grid;               // the lights in use (a subset with options.lights)
  const std::vector<int>& to_package;  // grid sample -> package light
  int parameter = 0;                   // the entry's parameter (K, the HSH order), else 0
  FitSpace space = FitSpace::kLinear;  // the working space of the blend or fit
  // kernel: the width (> 0) and lambda (>= 0) to use; 0 = chosen by leave-one-out.
  double kernel_width = 0, kernel_lambda = 0;
  bool progress = false;             // progress of a fit on stderr
  bool nearfield_depth = true;       // use the package's depth map when it has one
  bool stand_ins = false;            // never read an image in a frame (RelightOptions)
  std::filesystem::path model_file;  // neural: the trained model (RelightOptions)
};

// What a method chose for the package at start-up that a recommendation keeps (so a later
// start-up need not choose again): kernel's width and lambda; 0 = nothing chosen.
struct MethodTuning {
  double kernel_width = 0, kernel_lambda = 0;
};

using MethodFactory = Expected<std::unique_ptr<FrameProducer>> (*)(const MethodContext&);
// Weighted methods (one set of weights for the whole image): their interpolant on its own, for
// the light-grid benchmarks, nearfield's lattice and the weight tests. Null for the others.
using InterpolantFactory = std::unique_ptr<Interpolant> (*)(const LightGrid&, int parameter);
// Methods that are a per-pixel model of the light direction (the fits; kernel, its planes and
// basis): the model a model file keeps (vlight export --model). Null for the others.
using ModelFactory = Expected<FittedModel> (*)(const MethodContext&);

struct MethodEntry {
  std::string_view name{};       // "knn"; the stable name is name or name:parameter
  std::string_view parameter{};  // the parameter's letter in help ("K"), empty = none
  int default_parameter = 0, min_parameter = 0, max_parameter = 0;
  std::string_view description{};  // one line, for --help
  MethodTraits traits{};
  bool in_default_set = true;  // eval's default methods and the viewer's method keys
  MethodFactory make = nullptr;
  InterpolantFactory make_interpolant = nullptr;
  ModelFactory make_model = nullptr;
};

// Every method, in the order help texts and default lists show them.
std::span<const MethodEntry* const> method_registry();
const MethodEntry* find_method(std::string_view name);  // by entry name; null = none

// A method chosen by name: its entry and parameter.
struct MethodSpec {
  const MethodEntry* entry = nullptr;  // null = the default method
  int parameter = 0;
  std::optional<FitSpace> space;  // "@display" / "@linear" in the name; none = the default
  MethodSpec();                   // the default method
  // The stable name: "nearest", "knn:4", "delaunay", "hsh:3", "kernel:24@linear".
  std::string name() const;
  const MethodTraits& traits() const { return entry->traits; }
  bool fitted() const { return entry->traits.fitted; }
  bool supports(DomainKind domain) const {
    return domain == DomainKind::kPlanar ? traits().planar : traits().directional;
  }
};

// Parses a stable name: "NAME" (the entry's default parameter) or "NAME:P" for an entry with a
// parameter, P an integer in its range, either followed by "@linear" or "@display" for a
// working space other than the method's default.
Expected<MethodSpec> parse_method(const std::string& text);

// The one default of every command (render, view, rv, vr, eval): delaunay, measured the most
// accurate of the whole-image blends and cheaper per frame than knn:4 (README "Defaults").
inline constexpr std::string_view kDefaultMethod = "delaunay";
// Eq. 1's t, the paper's 0.25, for every command that composites a frame.
inline constexpr double kDefaultAmbientT = 0.25;

// The default set's names (each entry's default parameter) that support `domain`, in registry
// order. For eval and the viewer.
std::vector<std::string> default_method_names(DomainKind domain);
std::vector<std::string> default_method_names();  // both domains, for help texts
// The registry as help text: one "  name[:P]  description" line per method.
std::string methods_help();
// "nearest, knn:K, delaunay, ...", for messages.
std::string method_name_list();

}  // namespace vlight::lightfield
