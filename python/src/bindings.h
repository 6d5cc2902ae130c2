// The Python module vlight (issue 15): pybind11 bindings of the library as its users call it.
// Conventions of every binding:
//   - a data or work error (a file, a field, a failed fit) raises vlight.Error with the library's
//     one-line message ("FILE: FIELD: what"), the CLI's exit 1; a bad argument value raises
//     ValueError naming the argument, the CLI's exit 2 (usage);
//   - long work (opening, checking, fitting, rendering, evaluating, synthesising, ingesting)
//     runs without the GIL, and reports progress through an optional `progress` argument;
//   - images are numpy float32 arrays, H x W x 3 (H x W for one channel), C-contiguous,
//     scene-linear Rec.709, top row first.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/progress.h"
#include "vlight/lightfield/types.h"

namespace vlight::python {
namespace py = pybind11;

// vlight.Error, registered at import (module.cpp).
[[noreturn]] void raise_error(const std::string& message);
inline void raise_if(const Status& status) {
  if (!status) raise_error(status.message());
}
template <class T>
T value_or_raise(Expected<T>&& result) {
  if (!result) raise_error(result.message());
  return std::move(result).value();
}
// ValueError for a bad argument: "NAME: what".
[[noreturn]] void raise_value(const std::string& argument, const std::string& what);

// `value` as a T, or TypeError "NAME: expected ..." (pybind11's own cast error names neither).
template <class T>
const char* expected_type() {
  if constexpr (std::is_same_v<T, std::filesystem::path>)
    return "a path (str or os.PathLike)";
  else if constexpr (std::is_same_v<T, std::string>)
    return "a string";
  else if constexpr (std::is_integral_v<T>)
    return "an integer";
  else if constexpr (std::is_floating_point_v<T>)
    return "a number";
  else if constexpr (std::is_same_v<T, std::vector<std::string>>)
    return "a list of strings";
  else if constexpr (std::is_same_v<T, std::pair<int, int>>)
    return "(width, height)";
  else if constexpr (std::is_same_v<T, std::array<int, 4>>)
    return "(x, y, width, height)";
  else
    return "an iterable";
}
template <class T>
T cast_argument(const py::handle& value, const char* name) {
  try {
    return py::cast<T>(value);
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(name) + ": expected " + expected_type<T>() + ", got " +
                         std::string(py::str(py::type::handle_of(value).attr("__name__"))));
  }
}

// Three finite numbers from any sequence (tuple, list, numpy array), or ValueError naming it.
glm::dvec3 vec3_argument(const py::handle& value, const char* name);
py::tuple to_tuple(const glm::dvec3& v);

// The image as a numpy array that owns its pixels (moved, not copied).
py::array_t<float> to_numpy(lightfield::Image&& image);
// A half-float image converted to float32.
py::array_t<float> to_numpy(const lightfield::HalfImage& image);

// A JSON document (the library's reports) as Python objects, through Python's json module.
py::object json_to_python(const std::string& json_text);

// The `progress` argument of long work: None or False (nothing), True (the command line's bars
// on stderr), or a callable(label: str, done: int, total: int). While it lives on the calling
// thread, the library's Progress reports reach the callable (taking the GIL); an exception it
// raises is kept and raised again by rethrow() once the work is done (further calls skipped).
class ProgressArgument {
 public:
  explicit ProgressArgument(const py::object& progress);
  bool on_stderr() const { return on_stderr_; }
  void rethrow() const;

 private:
  struct State;
  bool on_stderr_ = false;
  std::shared_ptr<State> state_;
  std::optional<ProgressListener> listener_;
};

// The Python object of a package: shared by the relighters made on it (which keep it alive).
struct PackageHandle {
  std::shared_ptr<lightfield::Package> package;
  // Package.image(i, dtype='float16') handed out views of the cache (no budget): none may be set.
  std::shared_ptr<bool> views_given = std::make_shared<bool>(false);
};

void bind_package(py::module_& m);
void bind_relighter(py::module_& m);
void bind_evaluate(py::module_& m);
void bind_capture(py::module_& m);

}  // namespace vlight::python
