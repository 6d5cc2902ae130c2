// vlight.Package: an opened dataset package (lightfield/package.h), its manifest as Python
// values and its images as numpy arrays.
#include <cmath>

#include "bindings.h"

namespace vlight::python {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

namespace {

const Package& pkg(const PackageHandle& h) { return *h.package; }

// The package's cache budget from `cache_mb`, in MB (10^6 bytes) as the command line's
// --cache-mb: None = its default (a quarter of the memory), 0 = no budget, else 0.001 to 10^9.
uint64_t cache_budget(const py::object& cache_mb) {
  if (cache_mb.is_none()) return default_cache_budget();
  const double mb = cast_argument<double>(cache_mb, "cache_mb");
  if (mb == 0) return 0;
  if (!(mb >= 0.001 && mb <= 1e9))
    raise_value("cache_mb", "MB in [0.001, 1e9], or 0 for no budget (None: the default)");
  return uint64_t(mb * 1e6);
}

py::array_t<double> matrix(const glm::dmat4& m) {
  py::array_t<double> a({4, 4});
  auto r = a.mutable_unchecked<2>();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) r(i, j) = m[j][i];  // glm is column-major
  return a;
}

py::dict recommendation_dict(const Recommendation& r) {
  py::dict d;
  d["method"] = r.method;
  d["kernel_width"] = r.kernel_width;
  d["kernel_lambda"] = r.kernel_lambda;
  d["model"] = r.model.empty() ? py::object(py::none()) : py::object(py::str(r.model));
  d["psnr_srgb8_db"] = r.psnr_srgb8_db;
  d["psnr_linear_db"] = r.psnr_linear_db;
  d["ms_per_frame"] = r.ms_per_frame;
  d["protocol"] = r.protocol;
  d["queries"] = r.queries;
  d["budget_ms"] = r.budget_ms;
  d["reason"] = r.reason;
  d["created"] = r.created;
  return d;
}

int light_index(const PackageHandle& h, int index) {
  const int n = pkg(h).size();
  if (index < 0) index += n;  // Python's negative indices
  if (index < 0 || index >= n)
    throw py::index_error("light " + std::to_string(index) + ": the package has " +
                          std::to_string(n) + " lights");
  return index;
}

}  // namespace

void bind_package(py::module_& m) {
  py::class_<PackageHandle>(m, "Package",
                            "An opened dataset package (NAME.vlight): its manifest and its images, "
                            "read when first used and kept within a cache budget.")
      .def(py::init([](const fs::path& path, const py::object& cache_mb) {
             const uint64_t budget = cache_budget(cache_mb);
             Expected<Package> p = Error{};
             {
               py::gil_scoped_release nogil;
               p = Package::open(path);
             }
             PackageHandle h;
             h.package = std::make_shared<Package>(value_or_raise(std::move(p)));
             h.package->set_cache_budget(budget);
             return h;
           }),
           py::arg("path"), py::arg("cache_mb") = py::none(),
           "Opens the package at `path` (its manifest and every image's size are checked; the "
           "images are read when first used). cache_mb: the image cache's budget in MB, as "
           "--cache-mb (None: the command line's default, a quarter of the memory; 0: no "
           "budget, every image read is kept).")
      .def_property_readonly(
          "path", [](const PackageHandle& h) { return pkg(h).path().string(); },
          "The package's folder.")
      .def(
          "__len__", [](const PackageHandle& h) { return pkg(h).size(); }, "The number of lights.")
      .def_property_readonly(
          "size",
          [](const PackageHandle& h) {
            const Camera& c = pkg(h).manifest().camera;
            return py::make_tuple(c.width, c.height);
          },
          "The images' (width, height) in pixels.")
      .def_property_readonly(
          "lights",
          [](const PackageHandle& h) {
            py::list out;
            for (const LightSample& l : pkg(h).manifest().lights) {
              py::dict d;
              d["id"] = l.id;
              d["file"] = l.file;
              d["position"] = to_tuple(l.position);
              d["direction"] = to_tuple(l.direction);
              d["intensity"] = to_tuple(l.intensity);
              d["exposure"] = l.exposure;
              out.append(d);
            }
            return out;
          },
          "The captured lights, in package order: dicts of id, file, position (m, rig frame; "
          "planar packages), direction (unit, object -> light; directional packages), intensity "
          "(RGB) and exposure.")
      .def_property_readonly(
          "domain",
          [](const PackageHandle& h) {
            const LightDomain& d = pkg(h).manifest().domain;
            py::dict o;
            o["kind"] = to_string(d.kind);
            o["origin"] = to_tuple(d.origin);
            o["normal"] = to_tuple(d.normal);
            o["u_axis"] = to_tuple(d.u_axis);
            o["v_axis"] = to_tuple(d.v_axis);
            o["object_center"] = to_tuple(d.object_center);
            return o;
          },
          "The light domain: kind ('planar': light positions on a plane; 'directional': light "
          "directions, an RTI dome), the plane's origin, normal and axes, the object's centre.")
      .def_property_readonly(
          "camera",
          [](const PackageHandle& h) {
            const Camera& c = pkg(h).manifest().camera;
            py::dict o;
            o["width"] = c.width;
            o["height"] = c.height;
            o["fx"] = c.fx;
            o["fy"] = c.fy;
            o["cx"] = c.cx;
            o["cy"] = c.cy;
            o["rig_to_camera"] = matrix(c.rig_to_camera);
            return o;
          },
          "The pinhole camera: width, height, fx, fy, cx, cy (pixels) and rig_to_camera (4 x 4).")
      .def_property_readonly(
          "recommended_method",
          [](const PackageHandle& h) -> py::object {
            const auto& r = pkg(h).manifest().recommendation;
            return r ? py::str(r->method) : py::object(py::none());
          },
          "The method `vlight eval --auto --save` (vlight.auto(save=True)) chose for the package, "
          "which Relighter uses when no method is given; None when it has none.")
      .def_property_readonly(
          "recommendation",
          [](const PackageHandle& h) -> py::object {
            const auto& r = pkg(h).manifest().recommendation;
            return r ? py::object(recommendation_dict(*r)) : py::object(py::none());
          },
          "The whole recommendation (method, kernel width and lambda, figures, reason), or None.")
      .def_property_readonly(
          "has_flow", [](const PackageHandle& h) { return pkg(h).manifest().flow.has_value(); },
          "Whether the package has flow fields (vlight prepare --flow): the method flow needs "
          "them.")
      .def(
          "image",
          [](const PackageHandle& h, int index, const py::object& dtype) -> py::object {
            index = light_index(h, index);
            const bool half = py::dtype::from_args(dtype).is(py::dtype("float16"));
            if (!half && !py::dtype::from_args(dtype).is(py::dtype::of<float>()))
              raise_value("dtype", "float32 or float16");
            const Package& p = pkg(h);
            // A view only without a budget (decided, and the budget then refused, before the
            // GIL is let go: the cache_mb setter holds it).
            const bool as_view = half && p.cache_budget() == 0;
            if (as_view) *h.views_given = true;
            Expected<const HalfImage*> img = Error{};
            Image f;
            std::shared_ptr<HalfImage> copy;  // float16 under a budget: the image may be evicted
            std::vector<py::ssize_t> shape;
            {
              py::gil_scoped_release nogil;
              const Package::FrameScope scope(p);  // the image stays while it is read here
              img = p.image(index);
              if (img) shape = {(*img)->height, (*img)->width, (*img)->channels};
              if (img && !half) f = to_float(**img);
              if (img && half && !as_view) copy = std::make_shared<HalfImage>(**img);
            }
            const HalfImage* hi = value_or_raise(std::move(img));
            if (!half) return to_numpy(std::move(f));
            if (copy)
              return py::array(py::dtype("float16"), shape, copy->pixels.data(),
                               py::capsule(new std::shared_ptr<HalfImage>(copy), [](void* q) {
                                 delete static_cast<std::shared_ptr<HalfImage>*>(q);
                               }));
            // No budget: the package keeps the image for its life (and refuses a budget from now
            // on), so the array is a read-only view of it that keeps the package alive.
            py::array view(py::dtype("float16"), shape, hi->pixels.data(),
                           py::capsule(new std::shared_ptr<Package>(h.package), [](void* q) {
                             delete static_cast<std::shared_ptr<Package>*>(q);
                           }));
            py::detail::array_proxy(view.ptr())->flags &=
                ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
            return view;
          },
          py::arg("index"), py::arg("dtype") = py::dtype::of<float>(),
          "Light `index`'s photograph, (H, W, 3), scene-linear. dtype float32 (the default): "
          "converted from the package's half floats. dtype float16: the package's own values; "
          "with no cache budget (cache_mb=0) a read-only view of its cache (no copy), else a copy.")
      .def(
          "ambient",
          [](const PackageHandle& h) {
            Expected<const HalfImage*> img = Error{};
            Image f;
            {
              py::gil_scoped_release nogil;
              img = pkg(h).ambient();
              if (img) f = to_float(**img);
            }
            value_or_raise(std::move(img));
            return to_numpy(std::move(f));
          },
          "The ambient view A of Eq. 1, (H, W, 3): ambient.exr, else the mean of the images.")
      .def(
          "check",
          [](const PackageHandle& h) {
            std::vector<Problem> problems;
            {
              py::gil_scoped_release nogil;
              problems = check_package(pkg(h).path());
            }
            std::vector<std::string> out;
            for (const Problem& p : problems) out.push_back(p.to_string());
            return out;
          },
          "Verifies the whole package (manifest, every file's size, SHA-256, header, pixels): "
          "the problems found, one 'FILE: FIELD: what' line each; empty when it is good.")
      .def_property(
          "cache_mb", [](const PackageHandle& h) { return double(pkg(h).cache_budget()) / 1e6; },
          [](PackageHandle& h, const py::object& mb) {
            const uint64_t budget = cache_budget(mb);
            if (budget != 0 && *h.views_given)
              raise_value("cache_mb",
                          "float16 views of this package's images exist (image(i, "
                          "dtype='float16') without a budget): a budget could evict them");
            h.package->set_cache_budget(budget);
          },
          "The image cache's budget in MB (0: none); setting it trims the cache.")
      .def_property_readonly(
          "cache_bytes", [](const PackageHandle& h) { return pkg(h).cache_bytes(); },
          "Bytes of light images the cache holds now.")
      .def("__repr__", [](const PackageHandle& h) {
        const Manifest& mf = pkg(h).manifest();
        return "<vlight.Package '" + pkg(h).path().string() +
               "': " + std::to_string(mf.lights.size()) + " lights, " + to_string(mf.domain.kind) +
               ", " + std::to_string(mf.camera.width) + "x" + std::to_string(mf.camera.height) +
               ">";
      });
}

}  // namespace vlight::python
