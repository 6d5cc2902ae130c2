// A tracked flashlight over OSC/UDP (the viewer's protocol): messages `/vlight/light` with six
// numbers (position in metres, rig frame; direction) and optionally a seventh (cone half-angle,
// degrees). Messages are decoded with liblo; anything else — not OSC, another path, wrong
// arguments, NaN — is counted and ignored, and the last good pose holds.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <memory>
#include <optional>
#include <string>

#include "vlight/lightfield/expected.h"

namespace vlight::viewer {

inline constexpr const char* kOscLightPath = "/vlight/light";
// A tracked object (the geometry-based modes' real or virtual object): six numbers, position in
// metres (rig frame) and rotation in degrees (Euler X, then Y, then Z).
inline constexpr const char* kOscObjectPath = "/vlight/object";

struct OscPose {
  glm::dvec3 position{0.0};
  glm::dvec3 direction{0.0, 0.0, 1.0};  // unit
  std::optional<double> cone_deg;
};

struct OscObjectPose {
  glm::dvec3 position{0.0};
  glm::dvec3 rotation_deg{0.0};
};

// One UDP datagram. Errors say why (for the counters and tests), never crash.
Expected<OscPose> parse_osc_light(const void* data, size_t size);
Expected<OscObjectPose> parse_osc_object(const void* data, size_t size);

// Listens on UDP `port` (0 = any free port) at `bind_address` (loopback by default) in a
// thread of its own.
class OscReceiver {
 public:
  static Expected<std::unique_ptr<OscReceiver>> start(
      int port, const std::string& bind_address = "127.0.0.1");
  ~OscReceiver();
  int port() const { return port_; }
  // The last good pose and how many good ones have arrived (0: none yet).
  std::optional<OscPose> latest(uint64_t* sequence = nullptr) const;
  // The last good /vlight/object pose and how many have arrived.
  std::optional<OscObjectPose> latest_object(uint64_t* sequence = nullptr) const;
  uint64_t good() const { return good_; }
  // Called on the receiver's thread after each good pose (to wake a waiting window).
  void set_on_pose(std::function<void()> callback);
  uint64_t malformed() const { return malformed_; }

 private:
  OscReceiver() = default;
  void run();
  int socket_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> good_{0}, malformed_{0};
  struct Shared;
  std::unique_ptr<Shared> shared_;
};

}  // namespace vlight::viewer
