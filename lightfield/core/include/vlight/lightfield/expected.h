// Error handling for vlight's libraries: functions that can fail on outside input return
// Expected<T> (or Status), carrying a one-line message that names the file and the field.
// Broken internal invariants use assert. Exceptions never cross a library boundary.
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace vlight {

// One-line, human-readable description of what is wrong, e.g.
// "pkg.vlight/manifest.json: lights[3].position: not a finite number".
struct Error {
  std::string message;
};

template <class T>
class [[nodiscard]] Expected {
 public:
  Expected(T value) : v_(std::move(value)) {}      // NOLINT: implicit by design
  Expected(Error error) : v_(std::move(error)) {}  // NOLINT: implicit by design

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & {
    assert(ok());
    return std::get<0>(v_);
  }
  const T& value() const& {
    assert(ok());
    return std::get<0>(v_);
  }
  T&& value() && {
    assert(ok());
    return std::get<0>(std::move(v_));
  }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const Error& error() const {
    assert(!ok());
    return std::get<1>(v_);
  }
  const std::string& message() const { return error().message; }

 private:
  std::variant<T, Error> v_;
};

// Expected<void>: success, or an Error.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error.message)), ok_(false) {}  // NOLINT
  static Status success() { return {}; }
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const std::string& message() const { return error_; }
  Error error() const { return Error{error_}; }

 private:
  std::string error_;
  bool ok_ = true;
};

// Builds "FILE: FIELD: WHAT" (FIELD omitted when empty).
inline Error make_error(const std::string& file, const std::string& field,
                        const std::string& what) {
  std::string m = file;
  if (!field.empty()) m += (m.empty() ? "" : ": ") + field;
  m += (m.empty() ? "" : ": ") + what;
  return Error{m};
}

}  // namespace vlight
