#include "vlight/viewer/osc.h"

#include <arpa/inet.h>
#include <lo/lo_lowlevel.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <mutex>
#include <thread>
#include <vector>

namespace vlight::viewer {

namespace {

// An OSC message at `expected_path` whose arguments are all finite numbers (f, d or i): copied
// into `v` (at most 8). Errors say why, for the counters and tests.
Status decode_numbers(const void* data, size_t size, const char* expected_path, double* v,
                      int* count) {
  if (size < 8 || size > 65536 || size % 4 != 0)
    return Error{"not an OSC message (size " + std::to_string(size) + ")"};
  const char* bytes = static_cast<const char*>(data);
  if (bytes[0] != '/') return Error{"not an OSC message (no address)"};
  const size_t path_len = strnlen(bytes, size);
  if (path_len == size) return Error{"not an OSC message (unterminated address)"};
  const std::string path(bytes, path_len);
  if (path != expected_path)
    return Error{"address " + path.substr(0, 64) + " is not " + expected_path};
  std::vector<char> copy(bytes, bytes + size);  // liblo takes a mutable buffer
  int result = 0;
  lo_message m = lo_message_deserialise(copy.data(), copy.size(), &result);
  if (!m)
    return Error{"not a well-formed OSC message (liblo error " + std::to_string(result) + ")"};
  struct Free {
    lo_message m;
    ~Free() { lo_message_free(m); }
  } free_m{m};
  const char* types = lo_message_get_types(m);
  const int argc = lo_message_get_argc(m);
  if (argc < 0 || argc > 8) return Error{"too many arguments (" + std::to_string(argc) + ")"};
  lo_arg** argv = lo_message_get_argv(m);
  for (int i = 0; i < argc; ++i) {
    // liblo's arguments are only 4-byte aligned: copy them out rather than read the union.
    switch (types[i]) {
      case 'f': {
        float f;
        std::memcpy(&f, argv[i], sizeof(f));
        v[i] = f;
        break;
      }
      case 'd': {
        double d;
        std::memcpy(&d, argv[i], sizeof(d));
        v[i] = d;
        break;
      }
      case 'i': {
        int32_t n;
        std::memcpy(&n, argv[i], sizeof(n));
        v[i] = n;
        break;
      }
      default:
        return Error{"argument " + std::to_string(i) + " is not a number (type '" +
                     std::string(1, types[i]) + "')"};
    }
    if (!std::isfinite(v[i])) return Error{"argument " + std::to_string(i) + " is not finite"};
  }
  *count = argc;
  return {};
}

}  // namespace

Expected<OscObjectPose> parse_osc_object(const void* data, size_t size) {
  double v[8];
  int argc = 0;
  if (Status s = decode_numbers(data, size, kOscObjectPath, v, &argc); !s) return s.error();
  if (argc != 6) return Error{"expected 6 numbers, got " + std::to_string(argc)};
  for (int i = 0; i < 6; ++i)
    if (std::abs(v[i]) > 1e6) return Error{"argument " + std::to_string(i) + " is out of range"};
  OscObjectPose pose;
  pose.position = {v[0], v[1], v[2]};
  pose.rotation_deg = {v[3], v[4], v[5]};
  return pose;
}

Expected<OscPose> parse_osc_light(const void* data, size_t size) {
  double v[8];
  int argc = 0;
  if (Status s = decode_numbers(data, size, kOscLightPath, v, &argc); !s) return s.error();
  if (argc != 6 && argc != 7) return Error{"expected 6 or 7 numbers, got " + std::to_string(argc)};
  OscPose pose;
  pose.position = {v[0], v[1], v[2]};
  glm::dvec3 d(v[3], v[4], v[5]);
  // Scaled by its largest component first, so that huge or tiny (denormal) directions normalise.
  const double big = std::max({std::abs(d.x), std::abs(d.y), std::abs(d.z)});
  if (!(big > 1e-30) || std::abs(pose.position.x) > 1e6 || std::abs(pose.position.y) > 1e6 ||
      std::abs(pose.position.z) > 1e6)
    return Error{"direction is zero or position out of range"};
  d /= big;
  pose.direction = glm::normalize(d);
  if (argc == 7) {
    if (!(v[6] > 0 && v[6] < 90)) return Error{"cone half-angle must be in (0, 90) degrees"};
    pose.cone_deg = v[6];
  }
  return pose;
}

struct OscReceiver::Shared {
  mutable std::mutex mutex;
  std::optional<OscPose> latest;
  std::optional<OscObjectPose> latest_object;
  uint64_t object_sequence = 0;
  std::function<void()> on_pose;
  uint64_t sequence = 0;
  std::thread thread;
};

Expected<std::unique_ptr<OscReceiver>> OscReceiver::start(int port,
                                                          const std::string& bind_address) {
  if (port < 0 || port > 65535)
    return Error{"--osc: port " + std::to_string(port) + " is out of range"};
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(uint16_t(port));
  if (inet_pton(AF_INET, bind_address.c_str(), &addr.sin_addr) != 1)
    return Error{"--osc-bind: '" + bind_address + "' is not an IPv4 address"};
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Error{std::string("OSC: cannot create a UDP socket: ") + std::strerror(errno)};
  // A larger receive queue rides out bursts (the kernel caps it at net.core.rmem_max).
  const int queue_bytes = 1 << 20;
  ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &queue_bytes, sizeof(queue_bytes));
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    return Error{"OSC: cannot listen on " + bind_address + ":" + std::to_string(port) + ": " + why};
  }
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  std::unique_ptr<OscReceiver> r(new OscReceiver());
  r->socket_ = fd;
  r->port_ = ntohs(addr.sin_port);
  r->shared_ = std::make_unique<Shared>();
  r->shared_->thread = std::thread([p = r.get()] { p->run(); });
  return r;
}

OscReceiver::~OscReceiver() {
  stop_ = true;
  if (shared_ && shared_->thread.joinable()) shared_->thread.join();
  if (socket_ >= 0) ::close(socket_);
}

void OscReceiver::run() {
  std::vector<char> buf(65536);
  while (!stop_) {
    pollfd p{socket_, POLLIN, 0};
    if (::poll(&p, 1, 20) <= 0) continue;
    const ssize_t n = ::recv(socket_, buf.data(), buf.size(), 0);
    if (n < 0) continue;
    // The light or, at its own address, the real or virtual object's pose.
    const bool object =
        size_t(n) > std::strlen(kOscObjectPath) &&
        std::memcmp(buf.data(), kOscObjectPath, std::strlen(kOscObjectPath) + 1) == 0;
    std::function<void()> wake;
    if (object) {
      auto pose = parse_osc_object(buf.data(), size_t(n));
      if (!pose) {
        ++malformed_;
        continue;
      }
      std::lock_guard<std::mutex> lock(shared_->mutex);
      shared_->latest_object = *pose;
      ++shared_->object_sequence;
      ++good_;
      wake = shared_->on_pose;
    } else {
      auto pose = parse_osc_light(buf.data(), size_t(n));
      if (!pose) {
        ++malformed_;
        continue;
      }
      std::lock_guard<std::mutex> lock(shared_->mutex);
      shared_->latest = *pose;
      ++shared_->sequence;
      ++good_;
      wake = shared_->on_pose;
    }
    if (wake) wake();
  }
}

void OscReceiver::set_on_pose(std::function<void()> callback) {
  std::lock_guard<std::mutex> lock(shared_->mutex);
  shared_->on_pose = std::move(callback);
}

std::optional<OscObjectPose> OscReceiver::latest_object(uint64_t* sequence) const {
  std::lock_guard<std::mutex> lock(shared_->mutex);
  if (sequence) *sequence = shared_->object_sequence;
  return shared_->latest_object;
}

std::optional<OscPose> OscReceiver::latest(uint64_t* sequence) const {
  std::lock_guard<std::mutex> lock(shared_->mutex);
  if (sequence) *sequence = shared_->sequence;
  return shared_->latest;
}

}  // namespace vlight::viewer
