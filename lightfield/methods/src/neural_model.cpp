// The neural model's decoder, evaluated without libtorch (issue 18, part 3): per frame, the
// light's terms are folded into the first layer's bias, so a pixel costs its code's layer and
// the hidden layers; pixels go through in batches of kBatch, each layer an outer product of a
// weight column with a batch row, which the compiler vectorises over the batch (AVX2 + FMA in
// the clone chosen at run time). ELU's exp is a polynomial, within 2e-7 of std::expm1.
#include "neural_model.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <nlohmann/json.hpp>
#include <vector>

#include "vlight/lightfield/detail/cpu_features.h"

namespace vlight::lightfield {
namespace {

using nlohmann::json;
constexpr int kBatch = 32;  // pixels a pass: 4 AVX2 registers an output

// exp(x) - 1 for x <= 0 (ELU's negative side): 2^(x log2 e) as 2^i * 2^f, f in [-0.5, 0.5],
// 2^f by its degree-6 Taylor polynomial in f ln 2 (error < 2e-8 relative); x < -87 gives -1.
// Branch-free and without library calls, so that a loop over a batch vectorises: i is rounded
// by adding and subtracting 1.5 * 2^23 (exact for |t| < 2^22).
inline __attribute__((always_inline)) float expm1_negative(float x) {
  x = x > -87.0f ? x : -87.0f;  // also NaN -> -87: no undefined conversion below
  const float t = x * 1.44269504f;
  const float i = (t + 12582912.0f) - 12582912.0f;
  const float f = (t - i) * 0.693147181f;
  float p = 1.0f / 720;
  p = p * f + 1.0f / 120;
  p = p * f + 1.0f / 24;
  p = p * f + 1.0f / 6;
  p = p * f + 0.5f;
  p = p * f + 1.0f;
  p = p * f + 1.0f;
  return std::bit_cast<float>(std::bit_cast<int32_t>(p) + (int32_t(i) << 23)) - 1.0f;
}

// y[o][p] = act(b[o] + sum_{i < inputs} W[o][i] x[i][p]) for a batch of kBatch pixels
// (feature-major); `inputs` <= l.in (the first layer's light columns are in its bias).
// kBlock outputs at a time, so that each input row loaded serves kBlock accumulators.
constexpr int kBlock = 3;
template <int kOutputs>
inline __attribute__((always_inline)) void dense_block(const NeuralLayer& l, int o, int inputs,
                                                       const float* bias, const float* x,
                                                       float* y) {
  float acc[kOutputs][kBatch];
  const float* w[kOutputs];
  for (int b = 0; b < kOutputs; ++b) {
    for (int p = 0; p < kBatch; ++p) acc[b][p] = bias[o + b];
    w[b] = &l.weights[size_t(o + b) * l.in];
  }
  for (int i = 0; i < inputs; ++i) {
    const float* xi = x + size_t(i) * kBatch;
    for (int b = 0; b < kOutputs; ++b) {
      const float wi = w[b][i];
      for (int p = 0; p < kBatch; ++p) acc[b][p] += wi * xi[p];
    }
  }
  for (int b = 0; b < kOutputs; ++b)
    for (int p = 0; p < kBatch; ++p) y[size_t(o + b) * kBatch + p] = acc[b][p];
}
inline __attribute__((always_inline)) void dense(const NeuralLayer& l, int inputs,
                                                 const float* bias, const float* x, float* y,
                                                 bool elu) {
  int o = 0;
  for (; o + kBlock <= l.out; o += kBlock) dense_block<kBlock>(l, o, inputs, bias, x, y);
  for (; o < l.out; ++o) dense_block<1>(l, o, inputs, bias, x, y);
  if (!elu) return;
  for (int e = 0; e < l.out * kBatch; ++e) {  // both sides, then a select: no branch
    const float v = y[e];
    const float n = expm1_negative(v < 0.0f ? v : 0.0f);
    y[e] = v > 0.0f ? v : n;
  }
}

// Pixels [p0, p1) (any count; the last batch padded).
// `a` and `b`: scratch of the widest layer x kBatch floats each.
inline __attribute__((always_inline)) void decode_body(const NeuralNet& net,
                                                       const std::vector<NeuralLayer>& decoder,
                                                       const float* bias0, size_t p0, size_t p1,
                                                       float* out, float* a, float* b) {
  const int k = net.code_size;
  for (size_t base = p0; base < p1; base += kBatch) {
    const int n = int(std::min<size_t>(kBatch, p1 - base));
    for (int j = 0; j < k; ++j) {
      const float s = net.code_scale[size_t(j)], o = net.code_bias[size_t(j)];
      float* row = a + size_t(j) * kBatch;
      for (int p = 0; p < n; ++p) row[p] = s * float(net.codes[(base + p) * k + j]) + o;
      for (int p = n; p < kBatch; ++p) row[p] = 0.0f;
    }
    float *x = a, *y = b;
    const size_t layers = decoder.size();
    for (size_t li = 0; li < layers; ++li) {
      const NeuralLayer& l = decoder[li];
      // The first layer: its code columns (the first k); the light's are in bias0.
      dense(l, li == 0 ? k : l.in, li == 0 ? bias0 : l.bias.data(), x, y, li + 1 < layers);
      std::swap(x, y);
    }
    for (int p = 0; p < n; ++p)
      for (int c = 0; c < 3; ++c) out[(base - p0 + p) * 3 + c] = x[size_t(c) * kBatch + p];
  }
}

#if VLIGHT_X86_SIMD
__attribute__((target("avx2,fma"))) void decode_avx2(const NeuralNet& net,
                                                     const std::vector<NeuralLayer>& decoder,
                                                     const float* bias0, size_t p0, size_t p1,
                                                     float* out, float* a, float* b) {
  decode_body(net, decoder, bias0, p0, p1, out, a, b);
}
#endif
void decode_portable(const NeuralNet& net, const std::vector<NeuralLayer>& decoder,
                     const float* bias0, size_t p0, size_t p1, float* out, float* a, float* b) {
  decode_body(net, decoder, bias0, p0, p1, out, a, b);
}

}  // namespace

int neural_light_terms(NeuralLightInput input) {
  return input == NeuralLightInput::kCubic ? 16 : 2;
}

void neural_light_features(NeuralLightInput input, double lu, double lv, float* out) {
  if (input == NeuralLightInput::kUv) {
    out[0] = float(lu);
    out[1] = float(lv);
    return;
  }
  const double x = lu, y = lv, z = std::sqrt(std::max(0.0, 1.0 - lu * lu - lv * lv));
  const double t[16] = {x,         y,         z,         x * x,     y * y,     x * y,
                        x * z,     y * z,     x * x * x, y * y * y, x * x * y, x * y * y,
                        x * x * z, y * y * z, x * y * z, z * z};
  for (int i = 0; i < 16; ++i) out[i] = float(t[i]);
}

// Precondition: problem(pixels) is empty (read_model_exr and the trainer see to it).
void NeuralNet::decode(double lu, double lv, size_t p0, size_t p1, float* out,
                       bool use_student) const {
  const std::vector<NeuralLayer>& layers = use_student ? student : decoder;
  if (layers.empty() || p1 <= p0) return;
  // The first layer over (code, light terms): the light's columns folded into its bias.
  const NeuralLayer& first = layers[0];
  const int terms = neural_light_terms(light_input);
  float light[16];
  neural_light_features(light_input, lu, lv, light);
  float bias0[kMaxNeuralWidth];
  for (int o = 0; o < first.out; ++o) {
    const float* w = &first.weights[size_t(o) * first.in];
    float b = first.bias[size_t(o)];
    for (int t = 0; t < terms; ++t) b += w[code_size + t] * light[t];
    bias0[o] = b;
  }
  // Scratch per thread, allocated on its first frame (two layers of the widest x kBatch).
  int widest = code_size;
  for (const NeuralLayer& l : layers) widest = std::max(widest, l.out);
  static thread_local std::vector<float> scratch;
  const size_t need = 2 * size_t(widest) * kBatch;
  if (scratch.size() < need) scratch.resize(need);
  float* a = scratch.data();
  float* b = a + size_t(widest) * kBatch;
#if VLIGHT_X86_SIMD
  if (detail::have_avx2_fma_f16c()) return decode_avx2(*this, layers, bias0, p0, p1, out, a, b);
#endif
  decode_portable(*this, layers, bias0, p0, p1, out, a, b);
}

std::string NeuralNet::problem(size_t pixels) const {
  auto finite = [](const std::vector<float>& v) {
    return std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); });
  };
  if (code_size < 1 || code_size > kMaxNeuralWidth)
    return "code_size: 1 to " + std::to_string(kMaxNeuralWidth) + " is needed";
  if (code_scale.size() != size_t(code_size) || code_bias.size() != size_t(code_size))
    return "code_scale, code_bias: one value per code is needed";
  if (!finite(code_scale)) return "code_scale: finite values are needed";
  if (!finite(code_bias)) return "code_bias: finite values are needed";
  auto check = [&](const std::vector<NeuralLayer>& layers, const std::string& name) {
    if (layers.empty() || layers.size() > size_t(kMaxNeuralLayers))
      return name + ": 1 to " + std::to_string(kMaxNeuralLayers) + " layers are needed";
    int in = code_size + neural_light_terms(light_input);
    for (size_t i = 0; i < layers.size(); ++i) {
      const NeuralLayer& l = layers[i];
      const std::string at = name + "[" + std::to_string(i) + "]";
      if (l.in != in) return at + ".in: " + std::to_string(in) + " is needed";
      if (l.out < 1 || l.out > kMaxNeuralWidth)
        return at + ".out: 1 to " + std::to_string(kMaxNeuralWidth) + " is needed";
      if (l.weights.size() != size_t(l.in) * l.out) return at + ".weights: in x out values needed";
      if (l.bias.size() != size_t(l.out)) return at + ".bias: out values needed";
      if (!finite(l.weights) || !finite(l.bias)) return at + ": finite values are needed";
      in = l.out;
    }
    if (in != 3) return name + ": the last layer must have 3 outputs (RGB)";
    return std::string();
  };
  if (std::string p = check(decoder, "decoder"); !p.empty()) return p;
  if (!student.empty())
    if (std::string p = check(student, "student"); !p.empty()) return p;
  if (codes.size() != pixels * size_t(code_size)) return "codes: one code per pixel is needed";
  return "";
}

namespace {
json layers_json(const std::vector<NeuralLayer>& layers) {
  json out = json::array();
  for (const NeuralLayer& l : layers)
    out.push_back({{"in", l.in}, {"out", l.out}, {"weights", l.weights}, {"bias", l.bias}});
  return out;
}
}  // namespace

std::string neural_json(const NeuralNet& net) {
  const NeuralTraining& t = net.training;
  json j{{"code_size", net.code_size},
         {"light_input", net.light_input == NeuralLightInput::kCubic ? "cubic" : "uv"},
         {"code_scale", net.code_scale},
         {"code_bias", net.code_bias},
         {"decoder", layers_json(net.decoder)},
         {"training",
          {{"epochs", t.epochs},
           {"samples", t.samples},
           {"seed", t.seed},
           {"seconds", t.seconds},
           {"heldout_psnr_db", t.heldout_psnr_db}}}};
  if (!net.student.empty()) {
    j["student"] = layers_json(net.student);
    j["training"]["student_heldout_psnr_db"] = t.student_heldout_psnr_db;
  }
  return j.dump();
}

Expected<NeuralNet> parse_neural_json(const std::string& text) {
  if (text.empty()) return Error{"missing"};
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Error{"not valid JSON"};
  if (!j.is_object()) return Error{"not a JSON object"};
  NeuralNet net;
  auto number = [](const json& v, double* out) {
    if (!v.is_number()) return false;
    *out = v.get<double>();
    return std::isfinite(*out);
  };
  auto floats = [&](const json& v, std::vector<float>* out) {
    if (!v.is_array()) return false;
    out->clear();
    out->reserve(v.size());
    for (const json& e : v) {
      double d = 0;
      if (!number(e, &d) || std::abs(d) > 3.4e38) return false;  // a float's range
      out->push_back(float(d));
    }
    return true;
  };
  auto integer = [&](const json& v, int lo, int hi, int* out) {
    double d = 0;
    if (!number(v, &d) || d != std::floor(d) || d < lo || d > hi) return false;
    *out = int(d);
    return true;
  };
  if (!j.contains("code_size") || !integer(j["code_size"], 1, kMaxNeuralWidth, &net.code_size))
    return Error{"code_size: an integer from 1 to " + std::to_string(kMaxNeuralWidth) +
                 " is needed"};
  if (j.contains("light_input")) {  // absent: NeuralRTI's (lu, lv)
    const json& li = j["light_input"];
    if (li == "cubic")
      net.light_input = NeuralLightInput::kCubic;
    else if (li != "uv")
      return Error{"light_input: \"uv\" or \"cubic\" is needed"};
  }
  if (!j.contains("code_scale") || !floats(j["code_scale"], &net.code_scale))
    return Error{"code_scale: an array of finite numbers (float range) is needed"};
  if (!j.contains("code_bias") || !floats(j["code_bias"], &net.code_bias))
    return Error{"code_bias: an array of finite numbers (float range) is needed"};
  auto layers = [&](const std::string& name, std::vector<NeuralLayer>* out) -> Status {
    const json& a = j[name];
    if (!a.is_array() || a.empty() || a.size() > size_t(kMaxNeuralLayers))
      return Error{name + ": an array of 1 to " + std::to_string(kMaxNeuralLayers) +
                   " layers is needed"};
    for (size_t i = 0; i < a.size(); ++i) {
      const json& l = a[i];
      const std::string at = name + "[" + std::to_string(i) + "]";
      NeuralLayer layer;
      if (!l.is_object() || !l.contains("in") ||
          !integer(l["in"], 1, kMaxNeuralWidth + 16, &layer.in))
        return Error{at + ".in: an integer is needed"};
      if (!l.contains("out") || !integer(l["out"], 1, kMaxNeuralWidth, &layer.out))
        return Error{at + ".out: an integer from 1 to " + std::to_string(kMaxNeuralWidth) +
                     " is needed"};
      if (!l.contains("weights") || !floats(l["weights"], &layer.weights))
        return Error{at + ".weights: an array of finite numbers (float range) is needed"};
      if (!l.contains("bias") || !floats(l["bias"], &layer.bias))
        return Error{at + ".bias: an array of finite numbers (float range) is needed"};
      out->push_back(std::move(layer));
    }
    return {};
  };
  if (!j.contains("decoder"))
    return Error{"decoder: an array of 1 to " + std::to_string(kMaxNeuralLayers) +
                 " layers is needed"};
  if (Status s = layers("decoder", &net.decoder); !s) return s.error();
  if (j.contains("student"))
    if (Status s = layers("student", &net.student); !s) return s.error();
  if (j.contains("training")) {  // provenance: optional, but what is there must be in range
    const json& t = j["training"];
    if (!t.is_object()) return Error{"training: an object is needed"};
    int v = 0;
    if (t.contains("epochs")) {
      if (!integer(t["epochs"], 0, 1 << 30, &v))
        return Error{"training.epochs: an integer from 0 to 2^30 is needed"};
      net.training.epochs = v;
    }
    if (t.contains("samples")) {
      if (!integer(t["samples"], 0, 1 << 30, &v))
        return Error{"training.samples: an integer from 0 to 2^30 is needed"};
      net.training.samples = v;
    }
    if (t.contains("seed")) {
      double d = 0;
      if (!number(t["seed"], &d) || d != std::floor(d) || d < 0 || d > 4294967295.0)
        return Error{"training.seed: an integer from 0 to 2^32 - 1 is needed"};
      net.training.seed = unsigned(d);
    }
    double d = 0;
    if (t.contains("seconds")) {
      if (!number(t["seconds"], &d) || d < 0) return Error{"training.seconds: >= 0 is needed"};
      net.training.seconds = d;
    }
    if (t.contains("heldout_psnr_db")) {
      if (!number(t["heldout_psnr_db"], &d))
        return Error{"training.heldout_psnr_db: a number is needed"};
      net.training.heldout_psnr_db = d;
    }
    if (t.contains("student_heldout_psnr_db")) {
      if (!number(t["student_heldout_psnr_db"], &d))
        return Error{"training.student_heldout_psnr_db: a number is needed"};
      net.training.student_heldout_psnr_db = d;
    }
  }
  // Everything but the codes: problem() with the codes it will have.
  net.codes.clear();
  const std::string p = net.problem(0);
  if (!p.empty() && p.rfind("codes:", 0) != 0) return Error{p};
  return net;
}

}  // namespace vlight::lightfield
