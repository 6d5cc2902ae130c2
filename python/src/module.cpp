// The module: vlight.Error, the shared conversions (bindings.h), and the parts bound in the
// other files of this folder.
#include <cmath>
#include <cstring>

#include "bindings.h"
#include "vlight/lightfield/methods.h"
#include "vlight/version.h"

namespace vlight::python {
namespace {
py::handle g_error;  // vlight.Error, a type the module holds (a handle: no reference at exit)
}  // namespace

void raise_error(const std::string& message) {
  PyErr_SetString(g_error.ptr(), message.c_str());
  throw py::error_already_set();
}

void raise_value(const std::string& argument, const std::string& what) {
  throw py::value_error(argument + ": " + what);
}

glm::dvec3 vec3_argument(const py::handle& value, const char* name) {
  glm::dvec3 v;
  try {
    auto seq = py::cast<py::sequence>(value);
    if (py::len(seq) != 3)
      raise_value(name, "expected 3 numbers, got " + std::to_string(py::len(seq)));
    for (int i = 0; i < 3; ++i) v[i] = py::cast<double>(seq[i]);
  } catch (const py::cast_error&) {
    raise_value(name, "expected a sequence of 3 numbers");
  }
  if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
    raise_value(name, "not a finite number");
  return v;
}

py::tuple to_tuple(const glm::dvec3& v) { return py::make_tuple(v.x, v.y, v.z); }

py::array_t<float> to_numpy(lightfield::Image&& image) {
  auto* pixels = new std::vector<float>(std::move(image.pixels));
  py::capsule owner(pixels, [](void* p) { delete static_cast<std::vector<float>*>(p); });
  const auto h = py::ssize_t(image.height), w = py::ssize_t(image.width),
             c = py::ssize_t(image.channels);
  if (c == 1) return py::array_t<float>({h, w}, pixels->data(), owner);
  return py::array_t<float>({h, w, c}, pixels->data(), owner);
}

py::array_t<float> to_numpy(const lightfield::HalfImage& image) {
  lightfield::Image f = lightfield::to_float(image);
  return to_numpy(std::move(f));
}

py::object json_to_python(const std::string& json_text) {
  return py::module_::import("json").attr("loads")(json_text);
}

struct ProgressArgument::State {
  py::object callback;
  bool failed = false;
  std::optional<py::error_already_set> error;
};

ProgressArgument::ProgressArgument(const py::object& progress) {
  if (progress.is_none()) return;
  if (py::isinstance<py::bool_>(progress)) {
    on_stderr_ = progress.cast<bool>();
    return;
  }
  if (!PyCallable_Check(progress.ptr()))
    raise_value("progress", "expected None, a bool or a callable(label, done, total)");
  state_ = std::make_shared<State>();
  state_->callback = progress;
  listener_.emplace([state = state_](const std::string& label, int64_t done, int64_t total) {
    py::gil_scoped_acquire gil;
    if (state->failed) return;
    try {
      // A label may hold a file name that is not UTF-8: replaced, never an error.
      auto text = py::reinterpret_steal<py::str>(
          PyUnicode_DecodeUTF8(label.data(), py::ssize_t(label.size()), "replace"));
      state->callback(text, done, total);
    } catch (py::error_already_set& e) {
      state->failed = true;
      state->error.emplace(std::move(e));
    }
  });
}

void ProgressArgument::rethrow() const {
  if (state_ && state_->error) {
    py::error_already_set e = std::move(*state_->error);
    state_->error.reset();
    throw e;
  }
}

}  // namespace vlight::python

PYBIND11_MODULE(vlight, m) {
  using namespace vlight::python;
  m.doc() =
      "vlight: image-based relighting of a light-field package (Naemura et al. 2002, and the "
      "methods measured since).\n\n"
      "    import vlight\n"
      "    pkg = vlight.Package('sample.vlight')\n"
      "    image, info = vlight.Relighter(pkg, method='delaunay').render((0.05, 0.0, 0.3))\n\n"
      "Images are numpy float32 arrays (H, W, 3), scene-linear Rec.709, top row first. Errors in "
      "data or work raise vlight.Error with the command line's one-line message "
      "('FILE: FIELD: what'); bad argument values raise ValueError. Long work releases the GIL "
      "and takes progress=None | True (bars on stderr) | callable(label, done, total).";
  m.attr("__version__") = vlight::version();
  g_error = py::exception<std::runtime_error>(m, "Error", PyExc_RuntimeError).release();
  m.attr("Error").attr("__doc__") =
      "A data or work error: the library's one-line message, 'FILE: FIELD: what'.";
  m.attr("DEFAULT_METHOD") = std::string(vlight::lightfield::kDefaultMethod);
  m.attr("DEFAULT_AMBIENT") = vlight::lightfield::kDefaultAmbientT;
  bind_package(m);
  bind_relighter(m);
  bind_evaluate(m);
  bind_capture(m);
}
