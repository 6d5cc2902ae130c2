// One frame: what a method reports about it (FrameInfo), the compositor's layers (FrameLayers),
// and the producer interface every method implements (MethodProducer): prepare for a light,
// then fill rows of S. The relighter (relighter.h) drives it and applies Eq. 1.
#pragma once

#include <glm/glm.hpp>
#include <vector>

#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

struct FittedModel;

// With RelightOptions::stand_ins: a selected light whose image was not loaded, and the loaded
// light that stood in for it (-1: none was loaded yet, the light was left out). Grid indices.
struct StandIn {
  int sample = -1;
  int stand_in = -1;
};

struct FrameInfo {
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
};

// A method's part of a frame: S, the object lit by the virtual light, scene-linear RGB at the
// package camera's size. Created by the method's registry entry (methods.h).
class MethodProducer {
 public:
  virtual ~MethodProducer() = default;
  // Selects for `light`, whose whole-image query is info->query (lit or not), reads the
  // images the frame needs and fills the rest of `info`. Not thread-safe; allocates nothing
  // after the first frame. Fails only when a needed image cannot be read.
  virtual Status prepare(const VirtualLight& light, FrameInfo* info) = 0;
  // S of the prepared, lit frame for rows [y0, y1), into `S` (the whole image's base pointer,
  // interleaved RGB float). Thread-safe; allocates nothing.
  virtual void fill_rows(int y0, int y1, float* S) const = 0;
  // The same rows with the rest of Eq. 1 applied as S is written (`eq1`'s layers at row y0's
  // first pixel), into `I` (the whole image's base pointer): one pass over the rows instead of
  // two. False when the producer does not fuse; the relighter then fills S and composites.
  virtual bool fill_rows_composited(int y0, int y1, const Eq1Layers& eq1, float* I) const {
    (void)y0, (void)y1, (void)eq1, (void)I;
    return false;
  }
  // Bytes held beyond the package's images (model planes, lattices).
  virtual size_t bytes_held() const { return 0; }
  virtual const FittedModel* model() const { return nullptr; }  // fitted methods only
};

}  // namespace vlight::lightfield
