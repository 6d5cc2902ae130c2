// Image-based relighting (the VV mode) with any method: virtual light -> query -> the method's
// producer (frame.h) fills S -> spot mask K -> Eq. 1 with the ambient view (M = 1), all run by
// the one frame driver (FrameDriver) that also runs the geometry-based modes.
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/frame.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/methods.h"
#include "vlight/lightfield/package.h"

namespace vlight::lightfield {

struct RelightOptions {
  MethodSpec method;  // the registry's default unless set (methods.h)
  // t of Eq. 1, in [0, 1]. 0 here (the method's S alone, as evaluation compares it); the
  // commands default to kDefaultAmbientT.
  double ambient_t = 0.0;
  // The working space of the blend or fit; none = the method's default (MethodTraits). A
  // display-space blend reads every image at create().
  std::optional<FitSpace> space;
  // kernel: a width (> 0) and lambda (>= 0) instead of the leave-one-out choice (a package's
  // recommendation keeps them).
  double kernel_width = 0, kernel_lambda = 0;
  bool progress = false;        // progress of a model fit on stderr
  bool nearfield_depth = true;  // nearfield: the package's depth map when it has one
  // neural, neural-student: the trained model file (vlight export --model --method neural).
  std::filesystem::path model_file;
  // The package's lights to use, by index (repeats allowed: duplicate lights); empty = all.
  // Evaluation protocols use it for leave-one-out, sparse regions and degenerate databases.
  std::vector<int> lights;
  // Never wait for an image (the viewer, while images load in the background): a weighted image
  // not loaded yet is replaced by the nearest loaded one (index space), and the ambient term
  // waits for the ambient view. Fitted methods still read every image at create().
  bool stand_ins = false;
  Status check() const;  // first invalid field
};

// The package's recommendation (Manifest::recommendation, from `vlight eval --auto --save`) as
// `options`' method, working space and kernel width: what render and view use when no
// --method is given. No change when the package has none; an error naming the manifest's field
// when its method is not one of this build's.
Status apply_recommendation(const Package& package, RelightOptions* options);

// The method of `options` built on `package` as a model file keeps it (reflectance_model.h:
// the fits ptm and hsh:N; kernel and kernel:K, their planes and basis). An error naming the
// method for the others (MethodEntry::make_model).
Expected<FittedModel> build_model(const Package& package, const RelightOptions& options);

// Holds the light grid, the method's producer and every per-frame buffer: render() allocates
// nothing after the first frame at a given size. The package must outlive the relighter.
class Relighter {
 public:
  // The method's producer is built here (fitted methods fit their model from every image).
  // Fails when the package cannot have the method (its domain), with the reason.
  static Expected<Relighter> create(const Package& package, const RelightOptions& options);
  Relighter(Relighter&&) noexcept;
  Relighter& operator=(Relighter&&) noexcept;
  ~Relighter();

  const LightGrid& grid() const;
  const RelightOptions& options() const;
  // Eq. 1's t for the frames that follow (the viewer's ambient keys); clamped to [0, 1].
  void set_ambient_t(double t);
  const FittedModel* model() const;  // fitted methods only, else null
  MethodTuning tuning() const;       // what the method chose at start-up (kernel's width)
  // The package index of the grid's sample `grid_index` (they differ with options.lights).
  int package_index(int grid_index) const;
  // Bytes this relighter holds beyond the package: model planes, per-frame buffers.
  size_t bytes_held() const;
  // Renders one frame, scene-linear RGB, into `out` (resized on first use). Fails only when a
  // needed image cannot be read.
  Expected<FrameInfo> render(const VirtualLight& light, Image* out);
  // The same frame into caller memory (the Python module's numpy arrays): `out` holds the
  // camera's width x height x 3 floats; another size is an error.
  Expected<FrameInfo> render(const VirtualLight& light, std::span<float> out);
  // The same frame as separate layers into `out`, reusing its buffers. I equals render()'s.
  Expected<FrameInfo> render_layers(const VirtualLight& light, FrameLayers* out);
  // Reads into the package's cache the images a frame for `light` will likely need: the
  // kPrefetchImages captured lights nearest its query (issue 14's read-ahead: a path's next
  // poses while this one renders). Thread-safe with render(); an unreadable image is left for
  // the frame that needs it to report.
  static constexpr int kPrefetchImages = 6;
  void prefetch(const VirtualLight& light) const;

 private:
  struct Impl;
  explicit Relighter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// A model file on its own (an imported .ptm / .rti, or a model EXR) has no package: the object
// stands at the rig origin, and the light's position gives its direction (rig frame). A light
// behind the object (z >= 0) lights nothing. Renders scene-linear RGB of the model's size;
// cones and the ambient term need a package's camera and ambient view.
FrameInfo render_model(const FittedModel& model, const VirtualLight& light, Image* out);

}  // namespace vlight::lightfield
