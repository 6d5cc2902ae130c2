#include "vlight/viewer/controller.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>

namespace vlight::viewer {
using lightfield::DomainKind;

FlashlightController::FlashlightController(const lightfield::LightDomain& domain,
                                           glm::dvec2 half_extent_m,
                                           std::vector<std::string> methods)
    : domain_(domain), half_extent_(half_extent_m), methods_(std::move(methods)) {
  if (methods_.empty()) methods_.push_back("knn:4");
  if (!(half_extent_.x > 0)) half_extent_.x = 0.5;
  if (!(half_extent_.y > 0)) half_extent_.y = 0.5;
  key(Key::kReset);
}

void FlashlightController::set_defaults(std::optional<double> cone_deg, double ambient_t) {
  if (cone_deg && *cone_deg > 0 && *cone_deg < 90) default_cone_deg_ = *cone_deg;
  default_cone_on_ = cone_deg.has_value();
  if (ambient_t >= 0 && ambient_t <= 1) default_ambient_t_ = ambient_t;
  key(Key::kReset);
}

void FlashlightController::set_method(int index) {
  state_.method = std::clamp(index, 0, int(methods_.size()) - 1);
}

void FlashlightController::set_viewport(int width, int height) {
  width_ = std::max(1, width);
  height_ = std::max(1, height);
}

void FlashlightController::mouse_move(double x, double y) {
  if (!std::isfinite(x) || !std::isfinite(y)) return;
  // Window pixels to [-1, 1]; the image's y runs down, as the rig frame's.
  const double nx = std::clamp(2.0 * x / width_ - 1.0, -1.0, 1.0);
  const double ny = std::clamp(2.0 * y / height_ - 1.0, -1.0, 1.0);
  plane_uv_ = domain_.kind == DomainKind::kPlanar
                  ? glm::dvec2(nx * half_extent_.x, ny * half_extent_.y)
                  : glm::dvec2(nx, ny);
  external_ = false;
  update_direction();
}

void FlashlightController::scroll(double steps) {
  if (!std::isfinite(steps) || domain_.kind != DomainKind::kPlanar) return;
  const double object_m = glm::dot(domain_.normal, domain_.object_center - domain_.origin);
  distance_m_ = std::clamp(distance_m_ + 0.02 * steps, 0.0, 0.9 * std::max(object_m, 0.0));
  external_ = false;
  update_direction();
}

void FlashlightController::right_drag(double dx, double dy) {
  if (!std::isfinite(dx) || !std::isfinite(dy)) return;
  yaw_deg_ = std::clamp(yaw_deg_ + 0.2 * dx, -80.0, 80.0);
  pitch_deg_ = std::clamp(pitch_deg_ + 0.2 * dy, -80.0, 80.0);
  external_ = false;
  update_direction();
}

void FlashlightController::key(Key k) {
  const int n = int(methods_.size());
  switch (k) {
    case Key::kReset:
      plane_uv_ = glm::dvec2(0.0);
      distance_m_ = 0.0;
      yaw_deg_ = pitch_deg_ = 0.0;
      cone_deg_ = default_cone_deg_;
      cone_on_ = default_cone_on_;
      state_.ambient_t = default_ambient_t_;
      external_ = false;
      break;
    case Key::kNextMethod:
      state_.method = (state_.method + 1) % n;
      break;
    case Key::kPreviousMethod:
      state_.method = (state_.method + n - 1) % n;
      break;
    case Key::kConeWider:
      cone_deg_ = std::min(80.0, cone_deg_ + 2.0);
      break;
    case Key::kConeNarrower:
      cone_deg_ = std::max(2.0, cone_deg_ - 2.0);
      break;
    case Key::kConeToggle:
      cone_on_ = !cone_on_;
      break;
    case Key::kAmbientUp:
      state_.ambient_t = std::min(1.0, state_.ambient_t + 0.05);
      break;
    case Key::kAmbientDown:
      state_.ambient_t = std::max(0.0, state_.ambient_t - 0.05);
      break;
    case Key::kLayers:
      state_.layers = !state_.layers;
      break;
  }
  if (external_)
    state_.light.cone_half_angle_deg = cone_on_ ? std::optional<double>(cone_deg_) : std::nullopt;
  else
    update_direction();
}

bool FlashlightController::set_pose(const glm::dvec3& p, const glm::dvec3& d,
                                    std::optional<double> cone_deg) {
  auto finite = [](const glm::dvec3& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
  };
  if (!finite(p) || !finite(d)) return false;
  // Scaled by its largest component first: huge and tiny directions normalise without overflow.
  const double big = std::max({std::abs(d.x), std::abs(d.y), std::abs(d.z)});
  if (!(big > 0)) return false;
  const glm::dvec3 unit = glm::normalize(d / big);
  if (cone_deg && !(*cone_deg > 0 && *cone_deg < 90)) return false;
  state_.light.position = p;
  state_.light.direction = unit;
  if (cone_deg) {
    cone_deg_ = *cone_deg;
    cone_on_ = true;
  }
  state_.light.cone_half_angle_deg = cone_on_ ? std::optional<double>(cone_deg_) : std::nullopt;
  external_ = true;
  return true;
}

void FlashlightController::update_direction() {
  glm::dvec3 position;
  if (domain_.kind == DomainKind::kPlanar) {
    position = domain_.origin + plane_uv_.x * domain_.u_axis + plane_uv_.y * domain_.v_axis +
               distance_m_ * domain_.normal;
  } else {
    // Directional: the disc point as a direction towards the camera side (rig z < 0).
    glm::dvec2 q = plane_uv_;
    const double r = glm::length(q);
    if (r > 0.999) q *= 0.999 / r;
    position = domain_.object_center + glm::dvec3(q.x, q.y, -std::sqrt(1.0 - glm::dot(q, q)));
  }
  glm::dvec3 aim = domain_.object_center - position;
  if (!(glm::length(aim) > 0)) aim = domain_.normal;
  aim = glm::normalize(aim);
  // Yaw about the plane's v axis, pitch about its u axis.
  glm::dmat4 turn = glm::rotate(glm::dmat4(1.0), glm::radians(yaw_deg_), domain_.v_axis);
  turn = glm::rotate(turn, glm::radians(-pitch_deg_), domain_.u_axis);
  state_.light.position = position;
  state_.light.direction = glm::normalize(glm::dvec3(turn * glm::dvec4(aim, 0.0)));
  state_.light.cone_half_angle_deg = cone_on_ ? std::optional<double>(cone_deg_) : std::nullopt;
}

}  // namespace vlight::viewer
