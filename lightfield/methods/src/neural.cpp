// neural: the NeuralRTI family (issue 18). Per-pixel codes and a small decoder network, trained
// per package on the CPU by vlight-neural-train (libtorch; apps/neural_train), which writes a
// model file; rendering that file needs no libtorch (FittedModel::neural, neural_model.cpp).
// Training takes minutes, so a package is not trained at start-up: `vlight export PKG --model
// M.exr --method neural` trains it, `vlight render M.exr` renders it.
#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

Expected<std::unique_ptr<FrameProducer>> make(const MethodContext& c) {
  return Error{c.package.path().string() +
               ": neural is trained once, not at start-up (minutes on the CPU): vlight export " +
               "PKG --model M.exr --method neural, then vlight render M.exr"};
}

int bytes_per_pixel(int) { return 9; }  // nine 8-bit codes (the decoder is shared)

}  // namespace

extern constinit const MethodEntry kNeural{
    .name = "neural",
    .description =
        "learned per-pixel codes and a shared decoder network (NeuralRTI), trained per package "
        "by vlight export --model (libtorch); for smooth glossy objects",
    .traits = {.exact_at_samples = false,
               .continuous = true,
               .fitted = true,
               .per_pixel = true,
               .reads_all_images = true,
               .default_space = FitSpace::kDisplay,
               .display_space = true,
               .bytes_per_pixel = bytes_per_pixel},
    .in_default_set = false,
    .make = make,
};

}  // namespace vlight::lightfield::methods
