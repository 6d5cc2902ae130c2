// vlight-neural-train PKG -o MODEL.exr: trains the neural method (issue 18) on a package, on the
// CPU with libtorch, and writes its model file (codes and decoder; README "neural"). The only
// program that links libtorch: rendering the model file needs none (NeuralNet::decode).
//
// The network is NeuralRTI's (Dulecha et al. 2020): an encoder maps a pixel's light profile
// (its N captured display-referred RGB values) to `code_size` values; a decoder shared by all
// pixels maps (code, light terms) to RGB. Both are trained together as an autoencoder on a random
// subset of `samples` pixels each epoch (so the time follows the samples, not the image size);
// held-out pixels (never trained on) measure it after each epoch. Then every pixel is encoded
// once, the codes quantised to 8 bits per code channel.
#include <torch/torch.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "vlight/lightfield/package.h"
#include "vlight/lightfield/reflectance_model.h"

namespace {

namespace lf = vlight::lightfield;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string package, output, truth;
  int epochs = 30, samples = 20000, code_size = 9, hidden = 50, encoder_hidden = 150;
  int batch = 64, threads = 2;
  int lights_per_step = 16;  // lights decoded per optimiser step (all: 0), a random subset
  unsigned seed = 1;
  double time_budget_s = 0;  // 0 = none
  double learning_rate = 3e-3;
  std::string light_input = "cubic";  // or "uv"
  int student_hidden = 32;            // the width of the student's hidden layers (0: none)
  int student_layers = 3;             // its hidden layers
  int student_steps = 8000;           // its optimiser steps
  // Measured on a tuning stone (README "neural"): 3 x 32 at 1e-2 within 0.5 dB of its
  // teacher where 2 x 32 at 3e-2 (the first choice) lost 17 dB and at 1e-2 2.5 dB.
  double student_learning_rate = 1e-2;
  bool resume = false;     // continue from OUTPUT.checkpoint
  std::string student_of;  // distil a student for this trained model only
  bool json = false, quiet = false;
  lf::NeuralLightInput input() const {
    return light_input == "uv" ? lf::NeuralLightInput::kUv : lf::NeuralLightInput::kCubic;
  }
};

// Linear layers with ELU between them and the last one linear, as NeuralNet::decode.
torch::Tensor forward_layers(std::vector<torch::nn::Linear>& layers, torch::Tensor x) {
  for (size_t i = 0; i < layers.size(); ++i) {
    x = layers[i]->forward(x);
    if (i + 1 < layers.size()) x = torch::elu(x);
  }
  return x;
}

std::vector<lf::NeuralLayer> export_layers(const std::vector<torch::nn::Linear>& layers) {
  std::vector<lf::NeuralLayer> out;
  for (const torch::nn::Linear& l : layers) {
    lf::NeuralLayer layer;
    layer.in = int(l->weight.size(1));
    layer.out = int(l->weight.size(0));
    const torch::Tensor w = l->weight.detach().contiguous(), b = l->bias.detach().contiguous();
    layer.weights.assign(w.data_ptr<float>(), w.data_ptr<float>() + w.numel());
    layer.bias.assign(b.data_ptr<float>(), b.data_ptr<float>() + b.numel());
    out.push_back(std::move(layer));
  }
  return out;
}

struct Autoencoder : torch::nn::Module {
  torch::nn::Sequential encoder{nullptr};
  std::vector<torch::nn::Linear> decoder;
  Autoencoder(int lights, const Options& o) {
    encoder = register_module(
        "encoder", torch::nn::Sequential(
                       torch::nn::Linear(3 * lights, o.encoder_hidden), torch::nn::ELU(),
                       torch::nn::Linear(o.encoder_hidden, o.encoder_hidden), torch::nn::ELU(),
                       torch::nn::Linear(o.encoder_hidden, o.encoder_hidden), torch::nn::ELU(),
                       torch::nn::Linear(o.encoder_hidden, o.code_size)));
    const int widths[] = {o.code_size + lf::neural_light_terms(o.input()), o.hidden, o.hidden,
                          o.hidden, 3};
    for (int i = 0; i < 4; ++i)
      decoder.push_back(register_module("decoder" + std::to_string(i),
                                        torch::nn::Linear(widths[i], widths[i + 1])));
  }
  // (code, light terms) rows -> RGB: ELU between the layers, the last linear (as
  // NeuralNet::decode).
  torch::Tensor decode(torch::Tensor x) { return forward_layers(decoder, x); }
};

// The student (DisK-NeuralRTI's idea): a smaller decoder of the same inputs, `depth` hidden
// layers of `hidden`.
struct Student : torch::nn::Module {
  std::vector<torch::nn::Linear> layers;
  Student(int inputs, int hidden, int depth) {
    for (int i = 0; i <= depth; ++i)
      layers.push_back(
          register_module("student" + std::to_string(i),
                          torch::nn::Linear(i == 0 ? inputs : hidden, i == depth ? 3 : hidden)));
  }
};

// OUTPUT.checkpoint: the training state after an epoch, so that --resume continues where a
// stopped run left off and ends with the model the uninterrupted run gives (same seed, same
// machine). `settings`: what must not change between the runs.
std::string checkpoint_path(const Options& o) { return o.output + ".checkpoint"; }

torch::Tensor bytes_tensor(const std::string& s) {
  torch::Tensor t = torch::empty({int64_t(s.size())}, torch::kUInt8);
  std::copy(s.begin(), s.end(), t.data_ptr<uint8_t>());
  return t;
}
std::string tensor_bytes(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  return std::string(reinterpret_cast<const char*>(c.data_ptr<uint8_t>()), size_t(c.numel()));
}

// The package as display-referred light profiles, read on demand from its half-float images.
struct Profiles {
  std::vector<const lf::HalfImage*> images;
  std::vector<glm::dvec3> scales;
  torch::Tensor lights;  // N x terms: neural_light_features of each light
  int width = 0, height = 0, n = 0;

  // rows x 3N for `pixels`: light-major (light l's RGB at 3l).
  torch::Tensor of(const std::vector<int64_t>& pixels) const {
    torch::Tensor t = torch::empty({int64_t(pixels.size()), 3 * n});
    float* p = t.data_ptr<float>();
    for (size_t r = 0; r < pixels.size(); ++r)
      for (int l = 0; l < n; ++l)
        for (int c = 0; c < 3; ++c) {
          const float v = lf::half_to_float(images[size_t(l)]->pixels[size_t(pixels[r]) * 3 + c]);
          const float s = lf::srgb_encode(float(v * scales[size_t(l)][c]));
          p[r * size_t(3 * n) + size_t(3 * l + c)] = std::isfinite(s) ? s : 0.0f;
        }
    return t;
  }
};

// The decoder's input for every (pixel, light) pair: codes (B x k), lights (N x T) -> B x N x
// (k+T).
torch::Tensor pairs(const torch::Tensor& codes, const torch::Tensor& lights) {
  const int64_t b = codes.size(0), n = lights.size(0), k = codes.size(1), t = lights.size(1);
  return torch::cat({codes.unsqueeze(1).expand({b, n, k}), lights.unsqueeze(0).expand({b, n, t})},
                    2);
}

// PSNR for values in [0, 1]; NaN (no samples) stays NaN, a perfect fit is 99 dB.
double psnr(double mse) {
  return std::isnan(mse) ? mse : mse > 0 ? 10.0 * std::log10(1.0 / mse) : 99.0;
}

int fail(const std::string& m) {
  std::fprintf(stderr, "vlight-neural-train: error: %s\n", m.c_str());
  return 1;
}

int run(const Options& o) {
  const auto start = Clock::now();
  const std::string ext = std::filesystem::path(o.output).extension().string();
  if (ext != ".exr" && ext != ".EXR") return fail("-o: '" + o.output + "' must end in .exr");
  if (vlight::Status s = lf::check_outside_packages(o.output, true); !s) return fail(s.message());
  torch::manual_seed(o.seed);
  torch::set_num_threads(o.threads);
  auto pkg = lf::Package::open(o.package);
  if (!pkg) return fail(pkg.message());
  auto in = lf::fit_input(*pkg);
  if (!in) return fail(in.message());
  Profiles prof;
  prof.images = in->images;
  prof.scales = in->scales;
  prof.n = int(in->images.size());
  prof.width = in->images[0]->width;
  prof.height = in->images[0]->height;
  // --student-of: the trained model whose student is distilled (its teacher kept as it is).
  std::optional<lf::FittedModel> loaded;
  if (!o.student_of.empty()) {
    auto m = lf::read_model_exr(o.student_of);
    if (!m) return fail(m.message());
    if (m->spec.basis != lf::ModelSpec::Basis::kNeural)
      return fail(o.student_of + ": not a neural model (" + m->spec.name() + ")");
    if (m->width != prof.width || m->height != prof.height)
      return fail(o.student_of + ": " + std::to_string(m->width) + "x" + std::to_string(m->height) +
                  ", the package's images are " + std::to_string(prof.width) + "x" +
                  std::to_string(prof.height));
    if (o.student_hidden <= 0)
      return fail("--student-of: --student-hidden 0 would only remove the model's student");
    loaded = std::move(*m);
  }
  const lf::NeuralLightInput light_input = loaded ? loaded->neural.light_input : o.input();
  const int terms = lf::neural_light_terms(light_input);
  prof.lights = torch::empty({prof.n, terms});
  std::vector<glm::dvec2> light_uv(size_t(prof.n));
  for (int l = 0; l < prof.n; ++l) {
    const glm::dvec3 d = glm::normalize(in->directions_rti[size_t(l)]);
    light_uv[size_t(l)] = {d.x, d.y};
    lf::neural_light_features(light_input, d.x, d.y, prof.lights[l].data_ptr<float>());
  }
  const int64_t pixels = int64_t(prof.width) * prof.height;
  if (pixels < 16)
    return fail(o.package + ": " + std::to_string(prof.width) + "x" + std::to_string(prof.height) +
                " is too small to train on (16 pixels at least: some are held out)");
  // Held-out pixels: 2 % (at most 4096, at least 64 where there are), never trained on.
  // (--student-of: the model's own seed, so that its held-out pixels are the ones its teacher
  // never trained on.)
  std::mt19937_64 rng(loaded ? loaded->neural.training.seed : o.seed);
  std::vector<int64_t> order(static_cast<size_t>(pixels));
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  const int64_t held = std::min<int64_t>(
      std::clamp<int64_t>(pixels / 50, std::min<int64_t>(64, pixels / 2), 4096), pixels - 1);
  const std::vector<int64_t> heldout(order.begin(), order.begin() + held);
  std::vector<int64_t> train(order.begin() + held, order.end());
  const torch::Tensor heldout_profiles = prof.of(heldout);
  if (!o.quiet)
    std::fprintf(stderr,
                 "vlight-neural-train: %d lights, %dx%d; held-out values mean %.3f, max %.3f\n",
                 prof.n, prof.width, prof.height, heldout_profiles.mean().item<double>(),
                 heldout_profiles.max().item<double>());

  Autoencoder net(prof.n, o);
  torch::optim::Adam adam(net.parameters(), torch::optim::AdamOptions(o.learning_rate));
  const int samples = int(std::min<int64_t>(o.samples, int64_t(train.size())));
  auto evaluate = [&](const torch::Tensor& profiles) {
    torch::NoGradGuard no_grad;
    const torch::Tensor out = net.decode(pairs(net.encoder->forward(profiles), prof.lights));
    return torch::mse_loss(out, profiles.view({profiles.size(0), prof.n, 3})).item<double>();
  };
  int epochs = 0;
  double last_epoch_s = 0;    // an epoch's whole time, its held-out figures included
  double trained_before = 0;  // seconds of training in the runs this one resumes
  std::error_code canonical_error;
  std::string package_id = std::filesystem::canonical(o.package, canonical_error).string();
  if (canonical_error)
    package_id = std::filesystem::absolute(o.package).lexically_normal().string();
  const nlohmann::json settings = {
      {"package", package_id},
      {"epochs", o.epochs},  // the learning-rate steps follow them
      {"time_budget", o.time_budget_s},
      {"student_hidden", o.student_hidden},
      {"student_layers", o.student_layers},
      {"encoder_hidden", o.encoder_hidden},
      {"threads", o.threads},  // another count may sum in another order
      {"width", prof.width},
      {"height", prof.height},
      {"lights", prof.n},
      {"samples", o.samples},
      {"code_size", o.code_size},
      {"hidden", o.hidden},
      {"batch", o.batch},
      {"lights_per_step", o.lights_per_step},
      {"seed", o.seed},
      {"learning_rate", o.learning_rate},
      {"light_input", o.light_input}};
  const std::string checkpoint = checkpoint_path(o);
  if (o.resume && !loaded && std::filesystem::exists(checkpoint)) try {
      torch::serialize::InputArchive ar;
      ar.load_from(checkpoint);
      auto read = [&](const char* key) {
        torch::Tensor t;
        ar.read(key, t);
        return t;
      };
      const auto saved = nlohmann::json::parse(tensor_bytes(read("settings")), nullptr, false);
      for (const auto& [key, value] : settings.items())
        if (saved.is_discarded() || !saved.contains(key) || saved[key] != value)
          return fail(checkpoint + ": " + key + ": the checkpoint was made with " +
                      (saved.is_discarded() || !saved.contains(key) ? std::string("another value")
                                                                    : saved[key].dump()) +
                      ", this run has " + value.dump() + " (start afresh without --resume)");
      net.load(ar);
      torch::serialize::InputArchive opt_ar;
      ar.read("adam", opt_ar);
      adam.load(opt_ar);
      epochs = int(read("epochs").item<int64_t>());
      trained_before = read("seconds").item<double>();
      last_epoch_s = read("last_epoch_seconds").item<double>();
      std::istringstream state(tensor_bytes(read("rng")));
      state >> rng;
      const torch::Tensor order_now = read("train").contiguous();
      bool same_pixels = state && order_now.scalar_type() == torch::kLong &&
                         order_now.numel() == int64_t(train.size()) && epochs >= 0;
      std::vector<int64_t> saved_order;
      if (same_pixels) {  // the same training pixels, in the order the run had reached
        saved_order.assign(order_now.data_ptr<int64_t>(),
                           order_now.data_ptr<int64_t>() + order_now.numel());
        std::vector<int64_t> a = saved_order, b = train;
        std::sort(a.begin(), a.end());
        std::sort(b.begin(), b.end());
        same_pixels = a == b;
      }
      if (!same_pixels)
        return fail(checkpoint +
                    ": not a checkpoint of this training (start afresh without --resume)");
      train = std::move(saved_order);
      if (!o.quiet)
        std::fprintf(stderr, "vlight-neural-train: resumed %s after epoch %d (%.1f s trained)\n",
                     checkpoint.c_str(), epochs, trained_before);
    } catch (const std::exception& e) {
      const std::string what = e.what();
      return fail(checkpoint + ": cannot be resumed (" + what.substr(0, what.find('\n')) +
                  "); start afresh without --resume");
    }
  auto save_checkpoint = [&](double trained) {
    torch::serialize::OutputArchive ar, opt_ar;
    net.save(ar);
    adam.save(opt_ar);
    ar.write("adam", opt_ar);
    ar.write("settings", bytes_tensor(settings.dump()));
    ar.write("epochs", torch::tensor(int64_t(epochs)));
    ar.write("seconds", torch::tensor(trained, torch::kDouble));
    ar.write("last_epoch_seconds", torch::tensor(last_epoch_s, torch::kDouble));
    std::ostringstream state;
    state << rng;
    ar.write("rng", bytes_tensor(state.str()));
    ar.write("train", torch::from_blob(train.data(), {int64_t(train.size())}, torch::kLong));
    // Whole or not at all: a temporary beside it, renamed over it.
    const std::string tmp = checkpoint + ".partial";
    ar.save_to(tmp);
    std::filesystem::rename(tmp, checkpoint);
  };
  const auto training_start = Clock::now();
  auto trained_seconds = [&] {
    return trained_before + std::chrono::duration<double>(Clock::now() - training_start).count();
  };
  // With a time budget and a student, the teacher has 85 % of it and the student the rest.
  const double teacher_budget = o.time_budget_s * (o.student_hidden > 0 ? 0.85 : 1.0);
  for (int e = epochs; e < o.epochs && !loaded; ++e) {
    // The budget counts from the first epoch (not the package's loading): an epoch that would
    // end past it is not started.
    const double elapsed = trained_seconds();
    if (o.time_budget_s > 0 && e > 0 && elapsed + last_epoch_s > teacher_budget) break;
    const auto t0 = Clock::now();
    // Learning rate: full, then x0.3 after 60 % and again after 85 % of the run (epochs, or the
    // time budget when that ends it first).
    const double done =
        std::max(double(e) / o.epochs, o.time_budget_s > 0 ? elapsed / teacher_budget : 0.0);
    const double lr = o.learning_rate * (done >= 0.85 ? 0.09 : done >= 0.6 ? 0.3 : 1);
    for (auto& g : adam.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
    std::shuffle(train.begin(), train.end(), rng);
    const std::vector<int64_t> subset(train.begin(), train.begin() + samples);
    const torch::Tensor x = prof.of(subset);
    double sum = 0;
    int batches = 0;
    for (int b = 0; b < samples; b += o.batch) {
      const torch::Tensor xb = x.slice(0, b, std::min(b + o.batch, samples));
      // The decoder on a random subset of the lights (the encoder sees them all): most of a
      // step's cost is the decoder, once per pixel and light.
      torch::Tensor target = xb.view({xb.size(0), prof.n, 3}), lights = prof.lights;
      if (o.lights_per_step > 0 && o.lights_per_step < prof.n) {
        std::vector<int64_t> pick(size_t(prof.n));
        std::iota(pick.begin(), pick.end(), 0);
        std::shuffle(pick.begin(), pick.end(), rng);
        const torch::Tensor idx = torch::tensor(
            std::vector<int64_t>(pick.begin(), pick.begin() + o.lights_per_step), torch::kLong);
        target = target.index_select(1, idx);
        lights = lights.index_select(0, idx);
      }
      const torch::Tensor out = net.decode(pairs(net.encoder->forward(xb), lights));
      torch::Tensor loss = torch::mse_loss(out, target);
      adam.zero_grad();
      loss.backward();
      adam.step();
      sum += loss.item<double>();
      ++batches;
    }
    ++epochs;
    const double epoch_db = psnr(evaluate(heldout_profiles));
    last_epoch_s = std::chrono::duration<double>(Clock::now() - t0).count();
    save_checkpoint(trained_seconds());
    if (!o.quiet)
      std::fprintf(stderr,
                   "vlight-neural-train: epoch %d/%d: train %.2f dB, held-out %.2f dB, %.1f s\n",
                   e + 1, o.epochs, psnr(sum / std::max(batches, 1)), epoch_db, last_epoch_s);
  }

  // Every pixel encoded once, then quantised to 8 bits per code channel over its range.
  lf::FittedModel model;
  lf::NeuralNet& nn = model.neural;
  const bool distil_only = loaded.has_value();
  const int k = loaded ? loaded->neural.code_size : o.code_size;
  if (loaded) {
    model = std::move(*loaded);
    model.neural.student.clear();
    epochs = model.neural.training.epochs;
  } else {
    std::vector<float> codes(size_t(pixels) * k);
    {
      torch::NoGradGuard no_grad;
      std::vector<int64_t> chunk;
      for (int64_t p0 = 0; p0 < pixels; p0 += 4096) {
        chunk.clear();
        for (int64_t p = p0; p < std::min(pixels, p0 + 4096); ++p) chunk.push_back(p);
        const torch::Tensor c = net.encoder->forward(prof.of(chunk)).contiguous();
        std::copy(c.data_ptr<float>(), c.data_ptr<float>() + c.numel(), codes.begin() + p0 * k);
      }
    }
    model.spec = *lf::parse_model_spec("neural");
    model.space = lf::FitSpace::kDisplay;
    model.width = prof.width;
    model.height = prof.height;
    model.source = o.package;
    nn.code_size = k;
    nn.light_input = o.input();
    nn.code_scale.assign(size_t(k), 0.0f);
    nn.code_bias.assign(size_t(k), 0.0f);
    nn.codes.resize(codes.size());
    for (int j = 0; j < k; ++j) {
      float lo = HUGE_VALF, hi = -HUGE_VALF;
      for (int64_t p = 0; p < pixels; ++p) {
        lo = std::min(lo, codes[size_t(p * k + j)]);
        hi = std::max(hi, codes[size_t(p * k + j)]);
      }
      if (!(hi >= lo) || !std::isfinite(lo) || !std::isfinite(hi)) lo = hi = 0.0f;
      const float scale = (hi - lo) / 255.0f;
      nn.code_scale[size_t(j)] = scale;
      nn.code_bias[size_t(j)] = lo;
      for (int64_t p = 0; p < pixels; ++p) {
        const float q = scale > 0 ? (codes[size_t(p * k + j)] - lo) / scale : 0.0f;
        nn.codes[size_t(p * k + j)] = uint8_t(std::clamp(std::lround(q), 0L, 255L));
      }
    }
    nn.decoder = export_layers(net.decoder);
  }
  // The teacher as libtorch layers: the one just trained, or the loaded model's.
  std::vector<torch::nn::Linear> loaded_teacher;
  for (const lf::NeuralLayer& l : distil_only ? nn.decoder : std::vector<lf::NeuralLayer>{}) {
    torch::nn::Linear t(l.in, l.out);
    torch::NoGradGuard no_grad;
    t->weight.copy_(torch::from_blob(const_cast<float*>(l.weights.data()), {l.out, l.in}));
    t->bias.copy_(torch::from_blob(const_cast<float*>(l.bias.data()), {l.out}));
    loaded_teacher.push_back(t);
  }
  std::vector<torch::nn::Linear>& teacher = distil_only ? loaded_teacher : net.decoder;
  // The stored codes as the decoders see them, for pixels `rows`.
  auto stored_codes = [&](const std::vector<int64_t>& rows) {
    torch::Tensor q = torch::empty({int64_t(rows.size()), k});
    float* qp = q.data_ptr<float>();
    for (size_t r = 0; r < rows.size(); ++r)
      for (int j = 0; j < k; ++j)
        qp[r * size_t(k) + size_t(j)] =
            nn.code_scale[size_t(j)] * float(nn.codes[size_t(rows[r] * k + j)]) +
            nn.code_bias[size_t(j)];
    return q;
  };

  // The student: trained to give the teacher's output for the stored codes, at the captured
  // lights and at random directions over the hemisphere (the teacher answers anywhere).
  const auto student_start = Clock::now();
  double student_seconds = 0;
  if (o.student_hidden > 0) {
    Student student(k + terms, o.student_hidden, o.student_layers);
    torch::optim::Adam sadam(student.parameters(),
                             torch::optim::AdamOptions(o.student_learning_rate));
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::uniform_int_distribution<int64_t> any_pixel(0, int64_t(train.size()) - 1);
    const int64_t batch = 128, lights_per_step = 16;
    // Its share of a time budget: what the teacher left of it (at least a tenth).
    const double budget = o.time_budget_s > 0
                              ? std::max(o.time_budget_s - trained_seconds(), 0.1 * o.time_budget_s)
                              : 0;
    for (int step = 0; step < o.student_steps; ++step) {
      // Learning rate: full, x0.3 after 60 % and again after 85 % (of the steps, or the budget).
      const double spent = std::chrono::duration<double>(Clock::now() - student_start).count();
      if (budget > 0 && spent > budget) break;
      const double done = std::max(double(step) / o.student_steps, budget > 0 ? spent / budget : 0);
      const double lr = o.student_learning_rate * (done >= 0.85 ? 0.09 : done >= 0.6 ? 0.3 : 1);
      for (auto& g : sadam.param_groups())
        static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
      std::vector<int64_t> rows(static_cast<size_t>(batch));
      for (int64_t& r : rows) r = train[size_t(any_pixel(rng))];
      // Half the lights captured ones, half uniform over the hemisphere's solid angle.
      torch::Tensor lights = torch::empty({lights_per_step, terms});
      for (int64_t l = 0; l < lights_per_step; ++l) {
        double u, v;
        if (l % 2 == 0) {
          const size_t i = size_t(std::uniform_int_distribution<int>(0, prof.n - 1)(rng));
          u = light_uv[i].x, v = light_uv[i].y;
        } else {
          const double z = unit(rng), phi = 2 * M_PI * unit(rng), r = std::sqrt(1 - z * z);
          u = r * std::cos(phi), v = r * std::sin(phi);
        }
        lf::neural_light_features(light_input, u, v, lights[l].data_ptr<float>());
      }
      const torch::Tensor in = pairs(stored_codes(rows), lights);
      torch::Tensor target;
      {
        torch::NoGradGuard no_grad;
        target = forward_layers(teacher, in);
      }
      torch::Tensor loss = torch::mse_loss(forward_layers(student.layers, in), target);
      sadam.zero_grad();
      loss.backward();
      sadam.step();
    }
    nn.student = export_layers(student.layers);
    // A student that diverged (its learning rate too high) is dropped, not the teacher with it.
    auto all_finite = [](const std::vector<lf::NeuralLayer>& layers) {
      for (const lf::NeuralLayer& l : layers)
        for (const std::vector<float>* v : {&l.weights, &l.bias})
          for (float x : *v)
            if (!std::isfinite(x)) return false;
      return true;
    };
    if (!all_finite(nn.student)) {
      std::fprintf(stderr,
                   "vlight-neural-train: warning: the student diverged (non-finite weights; lower "
                   "--student-learning-rate); the model is written without one\n");
      nn.student.clear();
    }
    student_seconds = std::chrono::duration<double>(Clock::now() - student_start).count();
  }

  // The stored model on the held-out pixels (quantised codes, vlight's own decoder), and that
  // decoder against libtorch's forward pass on the same inputs.
  double sq = 0, student_sq = 0, max_difference = 0;
  {
    torch::NoGradGuard no_grad;
    const torch::Tensor q = stored_codes(heldout);
    const torch::Tensor reference =
        forward_layers(teacher, pairs(q, prof.lights)).contiguous();  // H x N x 3
    const float* ref = reference.data_ptr<float>();
    const float* truth = heldout_profiles.data_ptr<float>();
    lf::NeuralNet one = nn;  // a one-pixel model per held-out pixel: its code, the same decoder
    std::vector<float> rgb(3);
    for (int64_t r = 0; r < held; ++r) {
      one.codes.assign(nn.codes.begin() + heldout[size_t(r)] * k,
                       nn.codes.begin() + (heldout[size_t(r)] + 1) * k);
      for (int l = 0; l < prof.n; ++l) {
        one.decode(light_uv[size_t(l)].x, light_uv[size_t(l)].y, 0, 1, rgb.data());
        for (int c = 0; c < 3; ++c) {
          const size_t at = (size_t(r) * prof.n + size_t(l)) * 3 + size_t(c);
          max_difference = std::max(max_difference, double(std::abs(rgb[size_t(c)] - ref[at])));
          const double d = double(std::max(rgb[size_t(c)], 0.0f)) - truth[at];
          sq += d * d;
        }
        if (one.student.empty()) continue;
        one.decode(light_uv[size_t(l)].x, light_uv[size_t(l)].y, 0, 1, rgb.data(), true);
        for (int c = 0; c < 3; ++c) {
          const size_t at = (size_t(r) * prof.n + size_t(l)) * 3 + size_t(c);
          const double d = double(std::max(rgb[size_t(c)], 0.0f)) - truth[at];
          student_sq += d * d;
        }
      }
    }
  }
  const double heldout_db = psnr(sq / (double(held) * prof.n * 3));
  const double student_db = nn.student.empty() ? 0 : psnr(student_sq / (double(held) * prof.n * 3));
  // Held-out lights (--truth: a package of the same view lit from other directions): 8-bit sRGB
  // PSNR pooled over every image, as the stored model renders them.
  double truth_db = 0, student_truth_db = 0;
  int truth_images = 0;
  if (!o.truth.empty()) {
    auto tp = lf::Package::open(o.truth);
    if (!tp) return fail(tp.message());
    auto ti = lf::fit_input(*tp);
    if (!ti) return fail(ti.message());
    if (ti->images[0]->width != prof.width || ti->images[0]->height != prof.height)
      return fail(o.truth + ": its images are not " + std::to_string(prof.width) + "x" +
                  std::to_string(prof.height));
    truth_images = int(ti->images.size());
    auto truth_psnr = [&](bool student) {
      double tsq = 0;
      std::vector<float> rgb(size_t(pixels) * 3);
      auto byte = [](float v) { return std::round(std::clamp(v, 0.0f, 1.0f) * 255.0f); };
      for (size_t l = 0; l < ti->images.size(); ++l) {
        const glm::dvec3 d = glm::normalize(ti->directions_rti[l]);
        nn.decode(d.x, d.y, 0, size_t(pixels), rgb.data(), student);
        for (size_t e = 0; e < rgb.size(); ++e) {
          const float t = lf::srgb_encode(
              float(lf::half_to_float(ti->images[l]->pixels[e]) * ti->scales[l][int(e % 3)]));
          const double diff = (byte(rgb[e]) - byte(std::isfinite(t) ? t : 0.0f)) / 255.0;
          tsq += diff * diff;
        }
      }
      return psnr(tsq / (double(truth_images) * double(rgb.size())));
    };
    truth_db = truth_psnr(false);
    if (!nn.student.empty()) student_truth_db = truth_psnr(true);
  }
  // This run's time and that of the runs it resumed.
  const double seconds =
      trained_before + std::chrono::duration<double>(Clock::now() - start).count();
  if (distil_only) {  // the teacher's training as it was; the figures measured again
    nn.training.heldout_psnr_db = heldout_db;
    nn.training.student_heldout_psnr_db = student_db;
  } else {
    nn.training = {epochs, samples, o.seed, seconds, heldout_db, student_db};
  }
  if (vlight::Status s = lf::write_model_exr(o.output, model); !s) return fail(s.message());
  if (!distil_only) {  // finished: nothing to resume (--student-of leaves another run's alone)
    std::error_code ec;
    std::filesystem::remove(checkpoint, ec);
    std::filesystem::remove(checkpoint + ".partial", ec);
  }
  if (o.json) {
    std::printf("%s\n",
                nlohmann::json{
                    {"model", o.output},
                    {"method", "neural"},
                    {"code_size", k},
                    {"width", prof.width},
                    {"height", prof.height},
                    {"lights", prof.n},
                    {"epochs", epochs},
                    {"samples", samples},
                    {"seed", o.seed},
                    {"heldout_psnr_db", heldout_db},
                    {"decoder_max_difference", max_difference},
                    {"truth_images", truth_images},
                    {"truth_psnr_db", truth_db},
                    {"student_hidden", o.student_hidden},
                    {"student_layers", o.student_layers},
                    {"student_heldout_psnr_db", student_db},
                    {"student_truth_psnr_db", student_truth_db},
                    {"student_seconds", student_seconds},
                    {"light_input", light_input == lf::NeuralLightInput::kCubic ? "cubic" : "uv"},
                    {"train_seconds", seconds},
                    {"bytes", model.bytes()}}
                    .dump(2)
                    .c_str());
  } else {
    std::printf(
        "wrote %s (neural, %d codes, %dx%d, %d epochs of %d pixels, held-out %.2f dB, trained "
        "in %.1f s; decoder within %.1e of libtorch)\n",
        o.output.c_str(), k, prof.width, prof.height, epochs, samples, heldout_db, seconds,
        max_difference);
    if (!nn.student.empty())
      std::printf("student (%d x %d): held-out %.2f dB, distilled in %.1f s\n", o.student_layers,
                  o.student_hidden, student_db, student_seconds);
    if (truth_images > 0)
      std::printf(
          "held-out lights (%s, %d images): %.2f dB (8-bit sRGB)%s\n", o.truth.c_str(),
          truth_images, truth_db,
          nn.student.empty()
              ? ""
              : (", student " + std::to_string(student_truth_db).substr(0, 5) + " dB").c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "Train vlight's neural method on a package (libtorch, CPU) and write its model file"};
  app.add_option("package", o.package, "Package directory (NAME.vlight)")->required();
  app.add_option("-o,--output", o.output, "Model file to write (.exr)")->required();
  app.add_option("--epochs", o.epochs, "Epochs")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--samples", o.samples, "Pixels trained on per epoch (a fresh random subset)")
      ->check(CLI::Range(16, 1 << 26))
      ->capture_default_str();
  app.add_option("--truth", o.truth,
                 "A package of the same view under held-out lights: report the model's 8-bit "
                 "sRGB PSNR on it");
  app.add_option("--time-budget", o.time_budget_s,
                 "Seconds of training, the student's included (85 % for the teacher: an epoch "
                 "that would end past it is not started; 0: none)")
      ->check(CLI::Range(0.0, 1e7));
  app.add_option("--seed", o.seed, "Random seed (same seed, same machine: same model)")
      ->capture_default_str();
  app.add_option("--code-size", o.code_size, "Values per pixel code")
      ->check(CLI::Range(1, lf::kMaxNeuralWidth))
      ->capture_default_str();
  app.add_option("--hidden", o.hidden, "Decoder layer width")
      ->check(CLI::Range(4, lf::kMaxNeuralWidth))
      ->capture_default_str();
  app.add_option("--lights-per-step", o.lights_per_step,
                 "Lights decoded per optimiser step, a random subset (0: all)")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  app.add_option("--light-input", o.light_input,
                 "The decoder's light terms: cubic (16 monomials of the direction) or uv "
                 "(NeuralRTI's two)")
      ->check(CLI::IsMember({"cubic", "uv"}))
      ->capture_default_str();
  app.add_option("--student-hidden", o.student_hidden,
                 "Width of the student decoder's hidden layers (0: no student)")
      ->check(CLI::Range(0, lf::kMaxNeuralWidth))
      ->capture_default_str();
  app.add_option("--student-layers", o.student_layers, "The student decoder's hidden layers")
      ->check(CLI::Range(1, lf::kMaxNeuralLayers - 1))
      ->capture_default_str();
  app.add_option("--student-steps", o.student_steps, "The student's optimiser steps")
      ->check(CLI::Range(1, 10000000))
      ->capture_default_str();
  app.add_option("--student-learning-rate", o.student_learning_rate,
                 "The student's initial learning rate (Adam)")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  app.add_option("--student-of", o.student_of,
                 "Only distil a student for this trained model of the package (its teacher, codes "
                 "and light terms kept), written to -o");
  app.add_flag("--resume", o.resume,
               "Continue from OUTPUT.checkpoint (written after every epoch) when it exists");
  app.add_option("--learning-rate", o.learning_rate, "Adam's initial learning rate")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  app.add_option("--batch", o.batch, "Pixels per optimiser step")
      ->check(CLI::Range(1, 65536))
      ->capture_default_str();
  app.add_option("--threads", o.threads, "CPU threads")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_flag("--json", o.json, "Print a JSON report on stdout");
  app.add_flag("-q,--quiet", o.quiet, "No per-epoch lines on stderr");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return run(o);
  } catch (const std::exception& e) {   // libtorch reports by exception
    const std::string what = e.what();  // libtorch's own: its first line, not its backtrace
    return fail("libtorch: " + what.substr(0, what.find('\n')));
  }
}
