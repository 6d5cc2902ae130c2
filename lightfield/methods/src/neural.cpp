// neural and neural-student: the NeuralRTI family (issue 18). Per-pixel codes and a small decoder
// network, trained per package on the CPU by vlight-neural-train (libtorch; apps/neural_train),
// which writes a model file; rendering that file needs no libtorch (FittedModel::neural,
// neural_model.cpp). neural-student renders the same codes with the smaller decoder distilled
// from the teacher (DisK-NeuralRTI's idea), when the file has one. Training takes minutes, so a
// package is not trained at start-up: `vlight export PKG --model M.exr --method neural` trains
// it; `render M.exr`, `render PKG --model M.exr`, `eval PKG --truth T --model M.exr` and a
// package's recommendation (eval --auto --save) use it.
#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

Expected<std::unique_ptr<FrameProducer>> load(const MethodContext& c, bool student) {
  const std::string name = student ? "neural-student" : "neural";
  if (c.model_file.empty())
    return Error{c.package.path().string() + ": " + name +
                 " is trained once, not at start-up (minutes on the CPU): vlight export PKG "
                 "--model M.exr --method neural, then --model M.exr (or vlight render M.exr)"};
  auto model = read_model_exr(c.model_file);
  if (!model) return model.error();
  const std::string f = c.model_file.string();
  if (model->spec.basis != ModelSpec::Basis::kNeural)
    return Error{f + ": " + name + ": the model is " + model->spec.name() + ", not neural"};
  const Camera& cam = c.package.manifest().camera;
  if (model->width != cam.width || model->height != cam.height)
    return Error{f + ": " + std::to_string(model->width) + "x" + std::to_string(model->height) +
                 ", the package's images are " + std::to_string(cam.width) + "x" +
                 std::to_string(cam.height) + " (a model of another package?)"};
  if (student)
    if (Status s = use_student(&*model); !s) return s.error();
  return model_producer(c, std::move(*model));
}

Expected<std::unique_ptr<FrameProducer>> make(const MethodContext& c) { return load(c, false); }
Expected<std::unique_ptr<FrameProducer>> make_student(const MethodContext& c) {
  return load(c, true);
}

int bytes_per_pixel(int) { return 9; }  // nine 8-bit codes (the decoders are shared)

constexpr MethodTraits kTraits{.exact_at_samples = false,
                               .continuous = true,
                               .fitted = true,
                               .per_pixel = true,
                               .reads_all_images = true,
                               .trained = true,
                               .default_space = FitSpace::kDisplay,
                               .display_space = true,
                               .bytes_per_pixel = bytes_per_pixel};

}  // namespace

extern constinit const MethodEntry kNeural{
    .name = "neural",
    .description =
        "learned per-pixel codes and a shared decoder network (NeuralRTI), trained per package "
        "by vlight export --model (libtorch), rendered from its file (--model); for smooth "
        "glossy objects",
    .traits = kTraits,
    .in_default_set = false,
    .make = make,
};

extern constinit const MethodEntry kNeuralStudent{
    .name = "neural-student",
    .description = "neural's codes with its smaller distilled decoder (3 x 32; about 2x faster)",
    .traits = kTraits,
    .in_default_set = false,
    .make = make_student,
};

}  // namespace vlight::lightfield::methods
