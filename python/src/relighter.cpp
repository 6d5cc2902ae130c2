// vlight.Relighter: a method built on a package (lightfield/relighter.h) rendering frames for
// virtual lights into numpy arrays, as `vlight render` does for the same arguments.
#include "vlight/lightfield/relighter.h"

#include <tbb/task_group.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>

#include "bindings.h"
#include "vlight/lightfield/pose_path.h"

namespace vlight::python {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

namespace {

struct RelighterHandle {
  std::shared_ptr<Package> package;
  std::optional<Relighter> relighter;
  std::string method;  // the stable name, as rendered
  double ambient = kDefaultAmbientT;
  std::mutex mutex;  // one frame at a time per relighter (its buffers are its own)
  FrameLayers layers;
};

// `vlight render`'s options for these arguments (apps/cmd_render.cpp): the same method, working
// space and recommendation rules. Bad values raise ValueError.
RelightOptions relight_options(const Package& package, const py::object& method, double ambient,
                               const py::object& space, double kernel_width, double kernel_lambda,
                               const py::object& model, const py::object& lights,
                               bool nearfield_depth, bool progress) {
  const bool method_given = !method.is_none();
  const std::string model_file =
      model.is_none() ? "" : cast_argument<fs::path>(model, "model").string();
  const std::string name = method_given          ? cast_argument<std::string>(method, "method")
                           : !model_file.empty() ? "neural"
                                                 : std::string(kDefaultMethod);
  auto spec = parse_method(name);
  if (!spec) raise_value("method", spec.message());
  RelightOptions o;
  o.method = *spec;
  o.ambient_t = ambient;
  o.kernel_width = kernel_width;
  o.kernel_lambda = kernel_lambda;
  o.nearfield_depth = nearfield_depth;
  o.progress = progress;
  o.model_file = model_file;
  if (!space.is_none()) {
    auto s = parse_fit_space(cast_argument<std::string>(space, "space"));
    if (!s) raise_value("space", s.message());
    o.space = *s;
  }
  if (!lights.is_none()) {
    for (const py::handle& i : cast_argument<py::iterable>(lights, "lights")) {
      if (o.lights.size() >= size_t(kMaxLights))
        raise_value("lights", "more than " + std::to_string(kMaxLights) + " lights");
      const int index = cast_argument<int>(i, "lights");
      if (index < 0 || index >= package.size())
        raise_value("lights", std::to_string(index) + " is not a light of the package (0.." +
                                  std::to_string(package.size() - 1) + ")");
      o.lights.push_back(index);
    }
    if (o.lights.empty()) raise_value("lights", "empty (None = every light)");
  }
  if (Status s = o.check(); !s) raise_value("options", s.message());
  if (o.space == FitSpace::kDisplay && !o.method.traits().display_space)
    raise_value("space", o.method.name() + " blends scene-linear values only");
  if (!model_file.empty() && !o.method.traits().trained)
    raise_value("model", "for a trained method (neural, neural-student), not " + o.method.name());
  return o;
}

VirtualLight light_argument(const RelighterHandle& r, const py::handle& pos, const py::object& dir,
                            const py::object& cone, double falloff, const py::object& intensity) {
  VirtualLight light;
  light.position = vec3_argument(pos, "pos");
  if (dir.is_none()) {
    light.direction = r.package->manifest().domain.object_center - light.position;
  } else {
    light.direction = vec3_argument(dir, "dir");
    if (!(glm::length(light.direction) > 0)) raise_value("dir", "zero-length direction");
  }
  if (!cone.is_none()) {
    const double c = cast_argument<double>(cone, "cone");
    if (!(c > 0 && c < 90)) raise_value("cone", "a half-angle in degrees, in (0, 90)");
    light.cone_half_angle_deg = c;
  }
  if (!(falloff >= 0 && falloff <= 1)) raise_value("falloff", "in [0, 1]");
  light.falloff = falloff;
  if (py::isinstance<py::sequence>(intensity))
    light.intensity = vec3_argument(intensity, "intensity");
  else  // a number (numpy's scalars too)
    light.intensity = glm::dvec3(cast_argument<double>(intensity, "intensity"));
  for (int c = 0; c < 3; ++c)
    if (!(light.intensity[c] >= 0 && light.intensity[c] <= 1e6))
      raise_value("intensity", "in [0, 1e6]");
  return light;
}

// The frame's info as `vlight render --json` prints it.
py::dict info_dict(const RelighterHandle& r, const FrameInfo& info) {
  py::list weights;
  for (const Weight& w : info.weights) {
    py::dict d;
    d["light"] = r.relighter->grid().sample(w.sample).id;
    d["weight"] = w.weight;
    weights.append(d);
  }
  py::dict d;
  d["status"] = to_string(info.query.status);
  d["lit"] = info.query.lit;
  d["fell_back"] = info.weights.fell_back;
  d["plane_point"] = to_tuple(info.query.plane_point);
  d["weights"] = weights;
  if (glm::length(info.model_direction) > 0)
    d["model_direction_rti"] = to_tuple(info.model_direction);
  return d;
}

py::array_t<float> output_array(const RelighterHandle& r, const py::object& out) {
  const Camera& c = r.package->manifest().camera;
  if (out.is_none())
    return py::array_t<float>({py::ssize_t(c.height), py::ssize_t(c.width), py::ssize_t(3)});
  if (!py::isinstance<py::array_t<float>>(out)) raise_value("out", "a float32 numpy array");
  auto a = py::reinterpret_borrow<py::array_t<float>>(out);
  if (a.ndim() != 3 || a.shape(0) != c.height || a.shape(1) != c.width || a.shape(2) != 3 ||
      !(a.flags() & py::array::c_style) || !(a.flags() & py::detail::npy_api::NPY_ARRAY_ALIGNED_) ||
      !a.writeable())
    raise_value("out", "a writable, aligned, C-contiguous float32 array of shape (" +
                           std::to_string(c.height) + ", " + std::to_string(c.width) + ", 3)");
  return a;
}

// Poses: a pose CSV (px,py,pz,dx,dy,dz[,cone_deg] rows, as vlight render --path reads) or an
// array-like of such rows; `cone` is the cone of rows without one.
std::vector<VirtualLight> poses_argument(const py::object& poses, std::optional<double> cone) {
  if (py::isinstance<py::str>(poses) || py::hasattr(poses, "__fspath__")) {
    Expected<std::vector<VirtualLight>> p = Error{};
    const fs::path file = cast_argument<fs::path>(poses, "poses");
    {
      py::gil_scoped_release nogil;
      p = read_pose_path(file, cone);
    }
    return value_or_raise(std::move(p));
  }
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(poses);
  if (!a || a.ndim() != 2 || (a.shape(1) != 6 && a.shape(1) != 7))
    raise_value("poses", "a pose CSV file, or rows of px, py, pz, dx, dy, dz[, cone_deg]");
  std::vector<VirtualLight> out;
  auto v = a.unchecked<2>();
  for (py::ssize_t i = 0; i < v.shape(0); ++i) {
    VirtualLight l;
    l.position = {v(i, 0), v(i, 1), v(i, 2)};
    l.direction = {v(i, 3), v(i, 4), v(i, 5)};
    l.cone_half_angle_deg = cone;
    if (v.shape(1) == 7) l.cone_half_angle_deg = v(i, 6);
    for (int k = 0; k < int(v.shape(1)); ++k)
      if (!std::isfinite(v(i, k)))
        raise_value("poses", "row " + std::to_string(i) + ": not a finite number");
    if (!(glm::length(l.direction) > 0))
      raise_value("poses", "row " + std::to_string(i) + ": zero-length direction");
    if (l.cone_half_angle_deg && !(*l.cone_half_angle_deg > 0 && *l.cone_half_angle_deg < 90))
      raise_value("poses", "row " + std::to_string(i) + ": cone_deg in (0, 90)");
    out.push_back(l);
  }
  return out;
}

}  // namespace

void bind_relighter(py::module_& m) {
  py::class_<RelighterHandle>(
      m, "Relighter",
      "A relighting method built on a package: renders the object lit by a virtual light "
      "(I = (1 - t) K S + t A, Eq. 1), as `vlight render` does for the same arguments.")
      .def(py::init([](const PackageHandle& p, const py::object& method, double ambient,
                       const py::object& space, double kernel_width, double kernel_lambda,
                       const py::object& model, const py::object& lights, bool nearfield_depth,
                       const py::object& progress) {
             if (!(ambient >= 0 && ambient <= 1)) raise_value("ambient", "t of Eq. 1, in [0, 1]");
             ProgressArgument bars(progress);
             RelightOptions o =
                 relight_options(*p.package, method, ambient, space, kernel_width, kernel_lambda,
                                 model, lights, nearfield_depth, bars.on_stderr());
             auto r = std::make_unique<RelighterHandle>();
             r->package = p.package;
             r->ambient = ambient;
             Expected<Relighter> built = Error{};
             {
               py::gil_scoped_release nogil;
               Status s;
               if (method.is_none() && model.is_none()) {  // the package's recommendation
                 s = apply_recommendation(*p.package, &o);
                 if (kernel_width > 0) o.kernel_width = kernel_width;  // the caller's own win
                 if (kernel_lambda > 0) o.kernel_lambda = kernel_lambda;
                 const MethodSpec& ms = o.method;
                 if (o.space && *o.space != ms.space.value_or(ms.traits().default_space))
                   o.kernel_width = o.kernel_lambda = 0;  // chosen again in another space
               }
               if (o.space) o.method.space = o.space;  // named as rendered
               built = s ? Relighter::create(*p.package, o) : Expected<Relighter>(s.error());
             }
             bars.rethrow();
             r->relighter.emplace(value_or_raise(std::move(built)));
             r->method = o.method.name();
             return r;
           }),
           py::arg("package"), py::arg("method") = py::none(),
           py::arg("ambient") = kDefaultAmbientT, py::arg("space") = py::none(),
           py::arg("kernel_width") = 0.0, py::arg("kernel_lambda") = 0.0,
           py::arg("model") = py::none(), py::arg("lights") = py::none(),
           py::arg("nearfield_depth") = true, py::arg("progress") = py::none(),
           "Builds `method` on `package` (fitted methods fit here, from every image).\n\n"
           "method: a stable name (vlight.methods(): 'delaunay', 'knn:4', 'kernel:24@display', "
           "...); None: the package's recommendation, else 'delaunay' ('neural' with a model).\n"
           "ambient: t of Eq. 1 in [0, 1] (the command line's 0.25); 0 renders the method's S "
           "alone, as evaluation compares it.\n"
           "space: 'linear' or 'display', the working space of the blend or fit; None: the "
           "method's own.\n"
           "kernel_width, kernel_lambda: kernel's width (> 0) and lambda (>= 0); 0: chosen by "
           "leave-one-out.\n"
           "model: the trained model file of neural and neural-student (vlight export --model).\n"
           "lights: the package's lights to use, by index (repeats allowed); None: all.\n"
           "nearfield_depth: nearfield uses the package's depth map when it has one.\n"
           "progress: None, True (bars on stderr) or callable(label, done, total), for fits.")
      .def_property_readonly(
          "method", [](const RelighterHandle& r) { return r.method; },
          "The method's stable name, as rendered (with its working space when one was asked).")
      .def_property_readonly(
          "size",
          [](const RelighterHandle& r) {
            const Camera& c = r.package->manifest().camera;
            return py::make_tuple(c.width, c.height);
          },
          "The frames' (width, height).")
      .def_property(
          "ambient", [](const RelighterHandle& r) { return r.ambient; },
          [](RelighterHandle& r, double t) {
            if (!(t >= 0 && t <= 1)) raise_value("ambient", "t of Eq. 1, in [0, 1]");
            py::gil_scoped_release nogil;  // a frame in flight ends first, without the GIL
            std::lock_guard<std::mutex> lock(r.mutex);
            r.ambient = t;
            r.relighter->set_ambient_t(t);
          },
          "t of Eq. 1 for the frames that follow, in [0, 1].")
      .def_property_readonly(
          "tuning",
          [](const RelighterHandle& r) {
            const MethodTuning t = r.relighter->tuning();
            py::dict d;
            d["kernel_width"] = t.kernel_width;
            d["kernel_lambda"] = t.kernel_lambda;
            return d;
          },
          "What the method chose at start-up (kernel's width and lambda; 0: nothing).")
      .def_property_readonly(
          "bytes_held", [](const RelighterHandle& r) { return r.relighter->bytes_held(); },
          "Bytes the relighter holds beyond the package's images (model planes, buffers).")
      .def(
          "render",
          [](RelighterHandle& r, const py::object& pos, const py::object& dir,
             const py::object& cone, double falloff, const py::object& intensity,
             const py::object& out) {
            const VirtualLight light = light_argument(r, pos, dir, cone, falloff, intensity);
            py::array_t<float> image = output_array(r, out);
            const std::span<float> pixels(image.mutable_data(), size_t(image.size()));
            Expected<FrameInfo> info = Error{};
            {
              py::gil_scoped_release nogil;
              std::lock_guard<std::mutex> lock(r.mutex);
              info = r.relighter->render(light, pixels);
            }
            return py::make_tuple(image, info_dict(r, value_or_raise(std::move(info))));
          },
          py::arg("pos"), py::arg("dir") = py::none(), py::arg("cone") = py::none(),
          py::arg("falloff") = 0.2, py::arg("intensity") = 1.0, py::arg("out") = py::none(),
          "Renders the frame for a virtual light: (image (H, W, 3) float32, info).\n\n"
          "pos: the light's position (m, rig frame); a directional package is lit from the "
          "object centre's direction to it.\n"
          "dir: its direction (default: towards the object centre).\n"
          "cone: the cone's half-angle in degrees, (0, 90); None: an omnidirectional point "
          "light.\n"
          "falloff: the fraction of the cone over which its edge fades, [0, 1].\n"
          "intensity: a number or RGB, relative to the captured lights.\n"
          "out: a float32 (H, W, 3) C-contiguous array to render into (reused: no allocation).\n"
          "info: status, lit, fell_back, plane_point and weights ([{light, weight}]), as "
          "`vlight render --json` prints them.")
      .def(
          "render_layers",
          [](RelighterHandle& r, const py::object& pos, const py::object& dir,
             const py::object& cone, double falloff, const py::object& intensity) {
            const VirtualLight light = light_argument(r, pos, dir, cone, falloff, intensity);
            Expected<FrameInfo> info = Error{};
            FrameLayers l;
            {
              py::gil_scoped_release nogil;
              std::lock_guard<std::mutex> lock(r.mutex);
              info = r.relighter->render_layers(light, &r.layers);
              if (info) {
                l = std::move(r.layers);  // the arrays take the buffers
                r.layers = FrameLayers{};
              }
            }
            py::dict d = info_dict(r, value_or_raise(std::move(info)));
            py::dict layers;
            layers["S"] = to_numpy(std::move(l.S));
            layers["M"] = to_numpy(std::move(l.M));
            layers["K"] = to_numpy(std::move(l.K));
            layers["A"] = to_numpy(std::move(l.A));
            layers["I"] = to_numpy(std::move(l.I));
            return py::make_tuple(layers, d);
          },
          py::arg("pos"), py::arg("dir") = py::none(), py::arg("cone") = py::none(),
          py::arg("falloff") = 0.2, py::arg("intensity") = 1.0,
          "The same frame as the compositor's layers: ({'S', 'M', 'K', 'A', 'I'}, info). S the "
          "method's image, M the shadow factor and K the spot mask (H, W), A the ambient view, "
          "I = (1 - t) M K S + t A (render()'s image, to float rounding: render fuses Eq. 1 into "
          "the "
          "method's pass).")
      .def(
          "render_path",
          [](RelighterHandle& r, const py::object& poses, const py::object& cone, double falloff,
             const py::object& intensity, const py::object& progress) {
            std::optional<double> default_cone;
            if (!cone.is_none()) {
              default_cone = cast_argument<double>(cone, "cone");
              if (!(*default_cone > 0 && *default_cone < 90))
                raise_value("cone", "a half-angle in degrees, in (0, 90)");
            }
            std::vector<VirtualLight> lights = poses_argument(poses, default_cone);
            const VirtualLight style = light_argument(r, py::make_tuple(0, 0, 0), py::none(),
                                                      py::none(), falloff, intensity);
            for (VirtualLight& l : lights) {
              l.falloff = style.falloff;
              l.intensity = style.intensity;
            }
            const Camera& c = r.package->manifest().camera;
            const auto n = py::ssize_t(lights.size());
            py::array_t<float> frames(
                {n, py::ssize_t(c.height), py::ssize_t(c.width), py::ssize_t(3)});
            const size_t frame_floats = size_t(c.width) * c.height * 3;
            float* base = frames.mutable_data();
            if (n == 0) raise_value("poses", "no poses");
            ProgressArgument bars(progress);
            std::vector<FrameInfo> infos;
            Status status;
            bool interrupted = false;
            {
              py::gil_scoped_release nogil;
              Progress bar("render", n, bars.on_stderr());
              // As `vlight render --path`: while frame i renders, the images nearest the next
              // two poses are read. The relighter is locked a frame at a time, and progress and
              // Ctrl-C are seen between frames, outside the lock (a callback may use it).
              tbb::task_group ahead;
              auto last_check = std::chrono::steady_clock::now();
              for (py::ssize_t i = 0; i < n && status.ok(); ++i) {
                ahead.wait();
                ahead.run([&r, &lights, i, n] {
                  for (py::ssize_t p = i + 1; p <= std::min(n - 1, i + 2); ++p)
                    r.relighter->prefetch(lights[size_t(p)]);
                });
                {
                  std::lock_guard<std::mutex> lock(r.mutex);
                  auto info = r.relighter->render(
                      lights[size_t(i)],
                      std::span<float>(base + size_t(i) * frame_floats, frame_floats));
                  if (!info)
                    status = info.error();
                  else
                    infos.push_back(std::move(*info));
                }
                bar.advance();
                // Ctrl-C, every 0.1 s (taking the GIL each frame would wait on other threads).
                const auto now = std::chrono::steady_clock::now();
                if (now - last_check < std::chrono::milliseconds(100)) continue;
                last_check = now;
                py::gil_scoped_acquire gil;
                if (PyErr_CheckSignals() != 0) {  // the KeyboardInterrupt is raised
                  interrupted = true;
                  break;
                }
              }
              ahead.wait();
            }
            if (interrupted) throw py::error_already_set();
            bars.rethrow();
            raise_if(status);
            py::list out;
            for (const FrameInfo& info : infos) out.append(info_dict(r, info));
            return py::make_tuple(frames, out);
          },
          py::arg("poses"), py::arg("cone") = py::none(), py::arg("falloff") = 0.2,
          py::arg("intensity") = 1.0, py::arg("progress") = py::none(),
          "Renders a path of poses in one call: (frames (N, H, W, 3) float32, [info]).\n\n"
          "poses: a pose CSV (px,py,pz,dx,dy,dz[,cone_deg] per row, as vlight render --path "
          "reads) or an array of such rows (N x 6 or N x 7).\n"
          "cone: the cone of rows that give none.")
      .def(
          "time_native",
          [](RelighterHandle& r, const py::object& pos, const py::object& dir,
             const py::object& cone, int runs) {
            if (runs < 1 || runs > 10000) raise_value("runs", "in [1, 10000]");
            const VirtualLight light = light_argument(r, pos, dir, cone, 0.2, py::float_(1.0));
            std::vector<double> ms;
            Status status;
            {
              py::gil_scoped_release nogil;
              std::lock_guard<std::mutex> lock(r.mutex);
              Image frame;
              for (int i = 0; i < runs + 2 && status.ok(); ++i) {
                const auto t0 = std::chrono::steady_clock::now();
                if (auto info = r.relighter->render(light, &frame); !info) status = info.error();
                const auto t1 = std::chrono::steady_clock::now();
                if (i >= 2)
                  ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
              }
            }
            raise_if(status);
            std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
            return ms[ms.size() / 2];
          },
          py::arg("pos"), py::arg("dir") = py::none(), py::arg("cone") = py::none(),
          py::arg("runs") = 50,
          "The median C++ frame time in ms for the light render() would get (Relighter::render "
          "into one "
          "reused image, `runs` frames after 2 warm-up ones, no Python in the loop): the "
          "reference of the calling overhead (bench/python_bench.py).")
      .def("__repr__", [](const RelighterHandle& r) {
        return "<vlight.Relighter " + r.method + " on '" + r.package->path().string() + "'>";
      });
}

}  // namespace vlight::python
