// One frame: what its producer reports about it (FrameInfo), the compositor's layers
// (FrameLayers), the one producer interface every method and every mode implements
// (FrameProducer: prepare for a light, then fill rows of the layers), and the one driver that
// runs a producer in bands of rows and applies Eq. 1 (FrameDriver). The VV mode's producer wraps
// the method's (relighter.cpp); the geometry-based modes' are in modes/producers.h.
#pragma once

#include <glm/glm.hpp>
#include <memory>
#include <span>
#include <vector>

#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/methods.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

struct FittedModel;

// With RelightOptions::stand_ins: a selected light whose image was not loaded, and the loaded
// light that stood in for it (-1: none was loaded yet, the light was left out). Grid indices.
struct StandIn {
  int sample = -1;
  int stand_in = -1;
};

// The layers a prepared frame has, set by the producer of the whole frame (the VV frame, a
// mode): its size, whether M and K vary (false: 1 everywhere), and the ambient view A
// (interleaved RGB, binary16 or float, at the frame's size; both null: 0). A's pixels must not
// change while the pointer stays the same (render_layers converts or copies A once per pointer).
struct FrameLayout {
  int width = 0, height = 0;
  bool M = false, K = false;
  const uint16_t* A_half = nullptr;
  const float* A = nullptr;
};

struct FrameInfo {
  FrameLayout layout;
  LightQuery query;
  Weights weights;                  // whole-image weights; empty for fitted and per-pixel methods
  glm::dvec3 model_direction{0.0};  // fitted methods: the light direction evaluated (RTI frame)
  std::vector<StandIn> stand_ins;   // empty unless RelightOptions::stand_ins
  bool ambient_pending = false;     // stand_ins: the ambient term was left out, not loaded yet
};

// The compositor's layers of one frame, kept apart (for compositing applications): S the
// method's image, K the spot mask, M the shadow factor (1 in the VV mode), A the ambient view,
// and I = (1 - t) M K S + t A (Eq. 1). S, A, I RGB; M, K one channel.
struct FrameLayers {
  Image S, M, K, A, I;
  // The ambient view A was written from (FrameDriver::render_layers' cache: A is written again
  // when the frame's source differs); reset it to null after changing A by hand.
  const void* A_source = nullptr;
};

// The one producer interface. A method is one (it fills S; its info->query is the whole-image
// query, set by the VV frame that wraps it and adds K and A); so is each mode (modes/producers.h:
// S, M, K and A of a world lit by the light, or a projector's frame).
class FrameProducer {
 public:
  virtual ~FrameProducer() = default;
  // The per-frame work that is not split into rows (a method's selection and images; the
  // projector frame's silhouette), for `light`; fills the rest of `info` (the whole-frame
  // producer: its layout). Not thread-safe; allocates nothing after the first frame. Fails only
  // when an input cannot be read.
  virtual Status prepare(const VirtualLight& light, FrameInfo* info) = 0;
  // M and K of the prepared frame for rows [y0, y1), one float per pixel, each pointer at row
  // y0's first pixel; null for a layer the layout does not have. Thread-safe; allocates nothing.
  virtual void fill_masks(int y0, int y1, float* M, float* K) const {
    (void)y0, (void)y1, (void)M, (void)K;
  }
  // S of the prepared frame for rows [y0, y1), into `S` (the whole image's base pointer,
  // interleaved RGB float). Thread-safe; allocates nothing.
  virtual void fill_rows(int y0, int y1, float* S) const = 0;
  // The same rows with the rest of Eq. 1 applied as S is written (`eq1`'s layers at row y0's
  // first pixel), into `I` (the whole image's base pointer): one pass over the rows instead of
  // two. False when the producer does not fuse; the driver then fills S and composites.
  virtual bool fill_rows_composited(int y0, int y1, const Eq1Layers& eq1, float* I) const {
    (void)y0, (void)y1, (void)eq1, (void)I;
    return false;
  }
  // Bytes held beyond the package's images (model planes, lattices, per-frame buffers).
  virtual size_t bytes_held() const { return 0; }
  virtual const FittedModel* model() const { return nullptr; }  // fitted methods only
  virtual MethodTuning tuning() const { return {}; }            // what it chose at start-up
};

// The one driver of every frame of a package or a mode (render, rv, vr, view, eval, their
// benchmarks; a model file on its own is render_model's, relighter.h): prepares the
// producer, then per band of 8 rows, in parallel, fills M and K, then S with Eq. 1 applied
// (fused into the producer's pass where it can). Holds per-thread mask rows; allocates nothing
// after the first frame at a size.
class FrameDriver {
 public:
  FrameDriver();
  FrameDriver(FrameDriver&&) noexcept;
  FrameDriver& operator=(FrameDriver&&) noexcept;
  ~FrameDriver();
  // I = (1 - t) M K S + t A (Eq. 1), t in [0, 1], into `I` (resized on first use).
  Expected<FrameInfo> render(FrameProducer& producer, const VirtualLight& light, double t,
                             Image* I);
  // The same into caller memory (a numpy array): `I` holds the frame's width x height x 3 floats
  // (interleaved RGB, rows top first); a frame of another size is an error, and `I` untouched.
  Expected<FrameInfo> render(FrameProducer& producer, const VirtualLight& light, double t,
                             std::span<float> I);
  // The same frame as its separate layers into `out` (its buffers reused: the driver's own
  // while it runs; M and K 1 where the layout has none); out->I equals render()'s I.
  Expected<FrameInfo> render_layers(FrameProducer& producer, const VirtualLight& light, double t,
                                    FrameLayers* out);
  size_t bytes_held() const;  // the per-thread mask rows

 private:
  void fill(FrameProducer& producer, const FrameLayout& layout, double t, float* I);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vlight::lightfield
