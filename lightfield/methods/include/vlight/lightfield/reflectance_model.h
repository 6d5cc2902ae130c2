// Fitted per-pixel reflectance models (DESIGN.md "Selection and interpolation": `ptm`, `hsh:N`):
// each pixel's response to a light direction l is sum_m c_m * b_m(l), the c_m fitted by least
// squares to the captured images. PTM (Malzbender et al. 2001) uses the biquadratic basis in
// (lu, lv); HSH (Gautron et al. 2004) the hemispherical harmonics of order N (N*N terms), as
// RTIViewer evaluates them. Because the design matrix depends only on the lights, the fit is
// one pseudo-inverse applied to every pixel, and evaluation is a blend of the coefficient planes
// with the basis values as weights: the same kernel as the image blend.
//
// Directions here are in the RTI convention (x right, y up, z towards the camera), unit length,
// from the surface towards the light; the rig frame has y down and z forward.
#pragma once

#include <filesystem>
#include <functional>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/limits.h"

namespace vlight::lightfield {

class Package;

struct ModelSpec {
  // kKernel: the kernel method's light-space planes (kernel.cpp), built by the method, not by
  // fit_model; its basis functions are FittedModel::kernel's. kNeural: per-pixel codes and a
  // decoder network (FittedModel::neural), trained by vlight-neural-train; no planes.
  enum class Basis { kPtm, kHsh, kKernel, kNeural };
  Basis basis = Basis::kHsh;
  int order = 3;      // HSH: 2..4 (4, 9 or 16 terms); kernel: K (the mean and K planes); neural: 0
  int terms() const;  // 6 for PTM, N^2 for HSH, K + 1 for kernel, 0 for neural
  std::string name() const;  // "ptm", "hsh:2", "hsh:3", "hsh:4", "kernel:24", "neural"
};
inline constexpr int kMaxModelTerms = 16;            // PTM and HSH
inline constexpr int kMaxModelPlanes = kMaxWeights;  // any model (kernel:K: K + 1 <= 256)

// Parses "ptm", "hsh" (= hsh:3), "hsh:N", "kernel:K" (1 <= K < kMaxModelPlanes), "neural".
Expected<ModelSpec> parse_model_spec(const std::string& text);

// What the fit approximates: scene-linear values, or display-referred sRGB-encoded values
// (the IEC 61966-2-1 curve, extended above 1), which is what RTI tools fit and store.
enum class FitSpace { kLinear, kDisplay };
const char* to_string(FitSpace space);
Expected<FitSpace> parse_fit_space(const std::string& text);
// Measured on rti-icon leave-one-out (README): display fits are better for every basis.
inline constexpr FitSpace kDefaultFitSpace = FitSpace::kDisplay;

// HSH's polar angle is limited as in RTIViewer (theta <= pi/2 - 0.04): grazing lights. PTM and
// HSH only (a kernel model's basis is its own: FittedModel::basis_values).
void basis_values(const ModelSpec& spec, const glm::dvec3& direction_rti, double* out);

glm::dvec3 rig_to_rti_direction(const glm::dvec3& rig);
glm::dvec3 rti_to_rig_direction(const glm::dvec3& rti);

// The sRGB curve, extended: linear -> display (x < 0 -> 0) and display -> linear.
float srgb_encode(float linear);
float srgb_decode(float display);
// p[j] = scale[j % 3] * srgb_decode(p[j]) for j in [0, count), p at a red value, NaN -> 0: the
// per-frame decode of every display-space blend (a 4096-segment table, error < 1e-6; AVX2
// where the CPU has it). Allocates nothing.
void srgb_decode_span(float* p, size_t count, const float scale[3]);
// That table: `*segments` + 2 values of srgb_decode at i / segments (blend.h's BlendEpilogue).
const float* srgb_decode_table(int* segments);

// A kernel model's basis functions: the kernel interpolant's weights (kernel.cpp) composed with
// the light-space compression, beta_m(l) = sum_j projection[m][j] phi_j(l) + offset[m], with
// phi_j(l) = exp(-|l - directions[j]|^2 / (2 width^2)) over the unique captured directions.
struct KernelBasis {
  std::vector<glm::dvec3> directions;  // unit, RTI convention
  double width = 0, lambda = 0;    // lambda: the ridge the weights were solved with (provenance)
  std::vector<double> projection;  // terms x directions, row-major
  std::vector<double> offset;      // terms
};

// A neural model (the NeuralRTI family, Dulecha et al. 2020): each pixel's light profile
// encoded as `code_size` values, stored as 8-bit codes (value = code_scale[j] * q + code_bias[j]),
// and a dense decoder shared by all pixels mapping (code, light terms) to display-referred RGB;
// ELU between the layers, the last one linear. The light terms are NeuralRTI's (lu, lv), the RTI
// direction's x and y, or (vlight's default) the 16 monomials of (lu, lv, lz) up to degree 3:
// a frame folds them into the first layer's bias, so they cost nothing per pixel, and they let
// the decoder learn a moving highlight several times faster (README "neural").
enum class NeuralLightInput { kUv, kCubic };
int neural_light_terms(NeuralLightInput input);  // 2 or 16
// The terms for the RTI direction (lu, lv, lz = sqrt(1 - lu^2 - lv^2), 0 below the horizon).
void neural_light_features(NeuralLightInput input, double lu, double lv, float* out);
struct NeuralLayer {
  int in = 0, out = 0;
  std::vector<float> weights;  // out x in, row-major
  std::vector<float> bias;     // out
};
struct NeuralTraining {  // how it was trained (provenance, info)
  int epochs = 0, samples = 0;
  unsigned seed = 0;
  double seconds = 0;
  double heldout_psnr_db = 0;          // on held-out pixels, display values, over every light
  double student_heldout_psnr_db = 0;  // the student's, the same way (0: no student)
};
struct NeuralNet {
  int code_size = 0;
  NeuralLightInput light_input = NeuralLightInput::kUv;
  std::vector<uint8_t> codes;  // width x height x code_size, pixel-major
  std::vector<float> code_scale, code_bias;
  std::vector<NeuralLayer> decoder;  // input code_size + light terms, output 3
  // Optional: a smaller decoder of the same inputs distilled from `decoder` (DisK-NeuralRTI's
  // idea), the method neural-student.
  std::vector<NeuralLayer> student;
  NeuralTraining training;
  // Display RGB of pixels [p0, p1) for the light (lu, lv), 3 floats a pixel at out[3 * p0]:
  // the decoder (or the student), batched over pixels (AVX2 + FMA where the CPU has them).
  // Allocates only its scratch, once per thread.
  void decode(double lu, double lv, size_t p0, size_t p1, float* out,
              bool use_student = false) const;
  // Empty when well formed (sizes agree, values finite, at most kMaxNeuralWidth wide), else the
  // first problem, naming the field.
  std::string problem(size_t pixels) const;
};
inline constexpr int kMaxNeuralWidth = 256;  // codes and layer widths
inline constexpr int kMaxNeuralLayers = 8;

struct FittedModel {
  ModelSpec spec;
  FitSpace space = kDefaultFitSpace;
  int width = 0, height = 0;
  // One RGB half-float plane per basis term, in fit-space units (display: 1 = white).
  std::vector<HalfImage> planes;
  // From a fit (empty for an imported model): the lights' directions and the inverse of the
  // normal matrix (A^T A)^-1, terms x terms row-major, for leave-one-out predictions.
  std::vector<glm::dvec3> fit_directions;
  std::vector<double> normal_inverse;
  std::string source;  // where it came from, for messages and provenance
  KernelBasis kernel;  // spec.basis == kKernel only
  NeuralNet neural;    // spec.basis == kNeural only

  // The basis values (spec.terms() of them) for a light from `direction_rti`.
  void basis_values(const glm::dvec3& direction_rti, double* out) const;
  size_t bytes() const;  // the planes (neural: the codes and the decoder)

  // Evaluates the model for a light from `direction_rti`, times `intensity` (linear RGB), into
  // scene-linear RGB (resized on first use): blend, then decode from the fit space, clamped at 0.
  void evaluate(const glm::dvec3& direction_rti, const glm::dvec3& intensity, Image* out) const;
  // The same on rows [row_begin, row_end) of an image of the model's size: the per-frame path
  // (no allocation).
  void evaluate_rows(const glm::dvec3& direction_rti, const glm::dvec3& intensity, int row_begin,
                     int row_end, float* out) const;
};

struct FitOptions {
  ModelSpec spec;
  FitSpace space = kDefaultFitSpace;
  std::vector<int> exclude;  // lights left out of the fit (leave-one-out protocols)
  bool progress = false;     // progress on stderr
  Status check() const;
};

// Inputs of a fit: images (scene-linear half RGB, all the same size), each light's direction
// (RTI convention, unit) and the linear RGB scale that normalises its image to unit intensity
// and exposure. Fails when there are fewer lights than terms or the lights do not determine
// the terms (rank deficient).
struct FitInput {
  std::vector<const HalfImage*> images;
  std::vector<glm::dvec3> directions_rti;
  std::vector<glm::dvec3> scales;
};
Expected<FittedModel> fit_model(const FitInput& input, const FitOptions& options);

// The package's lights as fit input (loads every image): planar lights give the direction from
// the object centre to the light, directional ones their direction.
Expected<FitInput> fit_input(const Package& package, const std::vector<int>& exclude = {});
// The same without the images (fit_input's directions and scales; `images` empty).
Expected<FitInput> fit_geometry(const Package& package);
// The fit of the package's lights `lights` (package indices; options.exclude indexes into
// `lights`), their images streamed through the package's cache: with a budget, in chunks of
// half of it (at least one image), each chunk held only while it is folded into the sums (then
// the cache is trimmed, as after a frame); without one, every image at once. With more than one
// chunk the sums are float planes (terms x the image), beside the model's half planes.
Expected<FittedModel> fit_package_lights(const Package& package, const std::vector<int>& lights,
                                         const FitOptions& options);
Expected<FittedModel> fit_model(const Package& package, const FitOptions& options);  // every light

// Light `index`'s image as predicted by the fit of all the other lights, computed in closed
// form from the fit of all lights (`model`, fitted on `package` with nothing excluded):
// y_loo = y - (y - y_fit) / (1 - h), h the leverage of the light. Scene-linear RGB.
Expected<Image> predict_left_out(const FittedModel& model, const Package& package, int index);

// vlight's own lossless model file: one OpenEXR with channels c00.R, c00.G, c00.B, c01.R, ...
// (half) and string attributes vlight:model (the spec's name) and vlight:fit_space; a kernel
// model also vlight:kernel, its KernelBasis as JSON ({"width", "lambda", "directions": [[x, y,
// z], ...], "projection": [[...] per term], "offset": [...]}). A neural model has channels
// q00, q01, ... (the 8-bit codes, as half floats holding 0..255) and vlight:neural, its
// decoder, code scales and training as JSON ({"code_size", "light_input" ("uv" when absent, or
// "cubic"), "code_scale", "code_bias", "decoder": [{"in", "out", "weights", "bias"}, ...],
// "student": [...] (optional), "training": {...}}).
Status write_model_exr(const std::filesystem::path& file, const FittedModel& model);
Expected<FittedModel> read_model_exr(const std::filesystem::path& file);
bool is_model_exr(const std::filesystem::path& file);
// A neural model evaluated with its student decoder (spec "neural-student"); an error naming
// the model when it is not neural or has no student.
Status use_student(FittedModel* model);

}  // namespace vlight::lightfield
