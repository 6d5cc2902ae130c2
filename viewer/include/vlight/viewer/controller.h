// The viewer's input logic, window-free so that tests drive it (as Open3D's
// CameraInteractorLogic): mouse, scroll, right-drag and keys become the virtual flashlight's
// pose and the view's settings.
#pragma once

#include <glm/glm.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vlight/lightfield/types.h"

namespace vlight::viewer {

enum class Key {
  kReset,  // pose, cone and ambient back to their defaults
  kNextMethod,
  kPreviousMethod,
  kConeWider,     // +2 degrees (up to 80)
  kConeNarrower,  // -2 degrees (down to 2)
  kConeToggle,    // cone on / omnidirectional
  kAmbientUp,     // t + 0.05 (up to 1)
  kAmbientDown,   // t - 0.05 (down to 0)
  kLayers,        // the layers view (S, M, K, A, I side by side) on / off
};

struct ViewState {
  lightfield::VirtualLight light;
  int method = 0;           // index into the controller's methods
  double ambient_t = 0.25;  // Eq. 1's t (the paper's 0.25)
  bool layers = false;
};

class FlashlightController {
 public:
  static constexpr double kDefaultConeDeg = 20.0;
  // `domain`: the package's light domain; `half_extent_m`: half the width and height of the
  // plane area the viewport maps to (planar; directional packages map the viewport to the
  // hemisphere of directions). `methods`: the names the method keys cycle through (not empty).
  FlashlightController(const lightfield::LightDomain& domain, glm::dvec2 half_extent_m,
                       std::vector<std::string> methods);

  // The start-up settings the reset key returns to (default: cone 20 degrees, t = 0.25).
  // `cone_deg` none = omnidirectional; invalid values are ignored.
  void set_defaults(std::optional<double> cone_deg, double ambient_t);
  void set_method(int index);  // clamped to the methods

  void set_viewport(int width, int height);
  // Cursor at window pixel (x, y): the light's position on the light plane (its distance from
  // the plane kept). Positions outside the viewport clamp to its edge.
  void mouse_move(double x, double y);
  // Scroll: the distance from the plane, 2 cm per step, in [0, 0.9 x the object's distance).
  void scroll(double steps);
  // Right-drag by (dx, dy) pixels: turns the direction (0.2 degrees per pixel, within 80 of the
  // aim at the object).
  void right_drag(double dx, double dy);
  void key(Key k);
  // A pose from outside (tracker, recorded path): replaces position and direction, and the cone
  // when given. Non-finite values are ignored (the last good pose holds). Keys keep it; mouse,
  // scroll and drag take the light back.
  bool set_pose(const glm::dvec3& position, const glm::dvec3& direction,
                std::optional<double> cone_deg);

  const ViewState& state() const { return state_; }
  const std::string& method() const { return methods_[state_.method]; }
  const std::vector<std::string>& methods() const { return methods_; }

 private:
  void update_direction();
  lightfield::LightDomain domain_;
  glm::dvec2 half_extent_;
  std::vector<std::string> methods_;
  int width_ = 1, height_ = 1;
  glm::dvec2 plane_uv_{0.0};  // planar: (u, v) on the plane; directional: the disc point
  double distance_m_ = 0.0;   // planar: from the light plane towards the object
  double yaw_deg_ = 0.0, pitch_deg_ = 0.0;  // turn from the aim at the object
  double cone_deg_ = kDefaultConeDeg;
  bool cone_on_ = true;
  double default_cone_deg_ = kDefaultConeDeg;
  bool default_cone_on_ = true;
  double default_ambient_t_ = 0.25;
  bool external_ = false;  // the pose came from set_pose: keys keep it; the mouse takes over again
  ViewState state_;
};

}  // namespace vlight::viewer
