#include "vlight/lightfield/nearfield.h"

#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

// nearfield.h: per-pixel delaunay weights through the object's surface points (proxy plane or
// depth map), on a lattice of nodes.
class Nearfield final : public FrameProducer {
 public:
  Nearfield(const MethodContext& c)
      : source_(c),
        base_(kDelaunay.make_interpolant(c.grid, 0)),
        selector_(c.grid, *base_, c.package.manifest().camera),
        size_(c.grid.size()),
        scale_(size_t(size_), glm::dvec3(0.0)),
        pixels_(size_t(size_), nullptr) {}

  Status set_depth(const Package& package) {
    auto depth = package.depth();
    if (!depth) return depth.error();
    selector_.set_depth(*depth);
    return {};
  }

  Status prepare(const VirtualLight& light, FrameInfo* info) override {
    for (int i = 0; i < size_; ++i) scale_[i] = source_.scale(i, light);
    selector_.prepare(light, info->query, scale_);
    // A stand-in is normalised by its own capture: the lattice is prepared again with its scale.
    // The selector's list is copied: a second prepare() below rebuilds it. Both buffers are
    // members, so a frame allocates nothing once they have grown.
    used_.assign(selector_.used_samples().begin(), selector_.used_samples().end());
    const std::vector<int>& used = used_;
    std::vector<int>& use = use_;
    use.resize(used.size());
    bool rescaled = false;
    for (size_t k = 0; k < used.size(); ++k) {
      use[k] = source_.image_sample(used[k], info);
      if (use[k] >= 0 && use[k] != used[k]) {
        scale_[used[k]] = source_.scale(use[k], light);
        rescaled = true;
      }
    }
    if (rescaled) selector_.prepare(light, info->query, scale_);
    for (size_t k = 0; k < used.size(); ++k) {
      if (use[k] < 0) {  // nothing loaded yet: black
        const Camera& c = source_.camera();
        zero_image_.resize(size_t(c.width) * c.height * 3, 0);
        pixels_[used[k]] = zero_image_.data();
        continue;
      }
      auto px = source_.pixels(use[k]);
      if (!px) return px.error();
      pixels_[used[k]] = *px;
    }
    return {};
  }

  void fill_rows(int y0, int y1, float* S) const override {
    selector_.blend_rows(y0, y1, pixels_, S);
  }
  bool fill_rows_composited(int y0, int y1, const Eq1Layers& eq1, float* I) const override {
    selector_.blend_rows(y0, y1, pixels_, I, &eq1);
    return true;
  }

  size_t bytes_held() const override {
    return scale_.size() * (sizeof(glm::dvec3) + sizeof(void*)) +
           zero_image_.size() * sizeof(uint16_t);
  }

 private:
  ImageSource source_;
  std::unique_ptr<Interpolant> base_;
  NearfieldSelector selector_;
  int size_;
  std::vector<glm::dvec3> scale_;        // per light, this frame
  std::vector<const uint16_t*> pixels_;  // the used lights' images
  std::vector<int> used_, use_;          // this frame's lights and the images used for them
  std::vector<uint16_t> zero_image_;     // stand-ins: a light with nothing loaded yet
};

Expected<std::unique_ptr<FrameProducer>> make(const MethodContext& c) {
  auto p = std::make_unique<Nearfield>(c);
  if (c.nearfield_depth)
    if (Status s = p->set_depth(c.package); !s) return s.error();
  return std::unique_ptr<FrameProducer>(std::move(p));
}

}  // namespace

extern constinit const MethodEntry kNearfield{
    .name = "nearfield",
    .description =
        "per pixel: the images around where the line from its surface point through the light "
        "meets the plane",
    .traits = {.exact_at_samples = true,
               .continuous = true,
               .directional = false,
               .per_pixel = true,
               .display_space = false},  // its per-pixel blend is scene-linear only
    .make = make,
};

}  // namespace vlight::lightfield::methods
