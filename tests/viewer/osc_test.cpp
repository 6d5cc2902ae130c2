// The OSC tracker protocol: packets decoded and checked; real UDP packets on loopback to a
// running receiver; 10,000 random and malformed packets, and the receiver still answers.
#include "vlight/viewer/osc.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <lo/lo.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <random>
#include <thread>
#include <vector>

namespace vlight::test {
namespace {
using namespace vlight::viewer;

// An OSC message built by liblo, as a tracker would send it.
std::vector<char> message(const char* path, const char* types, std::vector<double> values) {
  lo_message m = lo_message_new();
  for (size_t i = 0; types[i]; ++i) {
    if (types[i] == 'f')
      lo_message_add_float(m, float(values[i]));
    else if (types[i] == 'd')
      lo_message_add_double(m, values[i]);
    else if (types[i] == 'i')
      lo_message_add_int32(m, int(values[i]));
    else if (types[i] == 's')
      lo_message_add_string(m, "x");
  }
  size_t size = 0;
  void* data = lo_message_serialise(m, path, nullptr, &size);
  std::vector<char> out(static_cast<char*>(data), static_cast<char*>(data) + size);
  free(data);
  lo_message_free(m);
  return out;
}

TEST(Osc, DecodesTheLightMessage) {
  auto b = message(kOscLightPath, "ffffff", {0.1, -0.2, 0.5, 0, 0, 2});
  auto p = parse_osc_light(b.data(), b.size());
  ASSERT_TRUE(p.ok()) << p.message();
  EXPECT_NEAR(p->position.x, 0.1, 1e-6);
  EXPECT_NEAR(p->position.y, -0.2, 1e-6);
  EXPECT_NEAR(p->direction.z, 1.0, 1e-12);
  EXPECT_FALSE(p->cone_deg);
  b = message(kOscLightPath, "ffffffd", {0, 0, 0, 0, 1, 1, 25});
  p = parse_osc_light(b.data(), b.size());
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(*p->cone_deg, 25.0);
  b = message(kOscLightPath, "iiiiii", {0, 0, 1, 0, 0, 1});
  EXPECT_TRUE(parse_osc_light(b.data(), b.size()).ok());
}

TEST(Osc, RefusesEveryMalformedMessage) {
  const std::vector<std::vector<char>> bad = {
      message("/vlight/object", "ffffff", {0, 0, 0, 0, 0, 1}),
      message(kOscLightPath, "fffff", {0, 0, 0, 0, 0}),
      message(kOscLightPath, "ffffffff", {0, 0, 0, 0, 0, 1, 20, 1}),
      message(kOscLightPath, "ffffsf", {0, 0, 0, 0, 0, 1}),
      message(kOscLightPath, "ffffff", {NAN, 0, 0, 0, 0, 1}),
      message(kOscLightPath, "ffffff", {0, 0, 0, 0, 0, 0}),
      message(kOscLightPath, "fffffff", {0, 0, 0, 0, 0, 1, 95}),
      message(kOscLightPath, "ffffff", {1e9, 0, 0, 0, 0, 1}),
  };
  for (const auto& b : bad) EXPECT_FALSE(parse_osc_light(b.data(), b.size()).ok());
  auto good = message(kOscLightPath, "ffffff", {0, 0, 0, 0, 0, 1});
  for (size_t cut = 0; cut < good.size(); ++cut)
    EXPECT_FALSE(parse_osc_light(good.data(), cut).ok()) << cut;
  EXPECT_FALSE(parse_osc_light("#bundle\0\0\0\0\0\0\0\0\1", 16).ok());
}

int send_udp(int port, const void* data, size_t size) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(uint16_t(port));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  const ssize_t n = ::sendto(fd, data, size, 0, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  ::close(fd);
  return int(n);
}

template <class F>
bool wait_for(F done) {
  for (int i = 0; i < 500; ++i) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

TEST(Osc, ReceivesRealPacketsOnLoopbackAndHoldsTheLastGoodPose) {
  auto r = OscReceiver::start(0);
  ASSERT_TRUE(r.ok()) << r.message();
  OscReceiver& rx = **r;
  ASSERT_GT(rx.port(), 0);
  EXPECT_FALSE(rx.latest());
  // A tracker sending with liblo itself.
  lo_address to = lo_address_new("127.0.0.1", std::to_string(rx.port()).c_str());
  ASSERT_GT(lo_send(to, kOscLightPath, "fffffff", 0.05f, -0.1f, 0.6f, 0.0f, 0.0f, 1.0f, 18.0f), 0);
  lo_address_free(to);
  ASSERT_TRUE(wait_for([&] { return rx.good() == 1; }));
  auto pose = rx.latest();
  ASSERT_TRUE(pose);
  EXPECT_NEAR(pose->position.z, 0.6, 1e-6);
  EXPECT_EQ(*pose->cone_deg, 18.0);
  // A malformed packet is counted and ignored: the pose holds.
  auto bad = message(kOscLightPath, "ffffff", {NAN, 0, 0, 0, 0, 1});
  send_udp(rx.port(), bad.data(), bad.size());
  ASSERT_TRUE(wait_for([&] { return rx.malformed() == 1; }));
  EXPECT_NEAR(rx.latest()->position.z, 0.6, 1e-6);
}

// Object poses (the geometry-based modes): /vlight/object with six numbers, beside the light.
TEST(Osc, ObjectPosesAtTheirOwnAddress) {
  auto b = message(kOscObjectPath, "ffffff", {0.1, -0.2, 1.5, 10, 20, 30});
  auto p = parse_osc_object(b.data(), b.size());
  ASSERT_TRUE(p.ok()) << p.message();
  EXPECT_NEAR(p->position.z, 1.5, 1e-6);
  EXPECT_NEAR(p->rotation_deg.y, 20, 1e-5);
  for (const auto& bad : {message(kOscObjectPath, "fffff", {0, 0, 0, 0, 0}),
                          message(kOscObjectPath, "ffffff", {0, 0, NAN, 0, 0, 0}),
                          message(kOscObjectPath, "ffffff", {0, 0, 1e7, 0, 0, 0}),
                          message(kOscLightPath, "ffffff", {0, 0, 1, 0, 0, 1})})
    EXPECT_FALSE(parse_osc_object(bad.data(), bad.size()).ok());
  auto r = OscReceiver::start(0);
  ASSERT_TRUE(r.ok()) << r.message();
  OscReceiver& rx = **r;
  send_udp(rx.port(), b.data(), b.size());
  auto light = message(kOscLightPath, "ffffff", {0, 0, 0.5, 0, 0, 1});
  send_udp(rx.port(), light.data(), light.size());
  ASSERT_TRUE(wait_for([&] { return rx.good() == 2; }));
  uint64_t seq = 0;
  auto obj = rx.latest_object(&seq);
  ASSERT_TRUE(obj);
  EXPECT_EQ(seq, 1u);
  EXPECT_NEAR(obj->rotation_deg.z, 30, 1e-5);
  EXPECT_NEAR(rx.latest()->position.z, 0.5, 1e-6);
}

// The wake-up callback: once per good pose, never for a malformed one (the window posts an
// empty event from it).
TEST(Osc, WakesOncePerGoodPose) {
  auto r = OscReceiver::start(0);
  ASSERT_TRUE(r.ok()) << r.message();
  OscReceiver& rx = **r;
  std::atomic<int> woken{0};
  rx.set_on_pose([&] { ++woken; });
  auto bad = message(kOscLightPath, "fffff", {0, 0, 0, 0, 0});
  send_udp(rx.port(), bad.data(), bad.size());
  auto good = message(kOscLightPath, "ffffff", {0, 0, 0.5, 0, 0, 1});
  send_udp(rx.port(), good.data(), good.size());
  send_udp(rx.port(), good.data(), good.size());
  ASSERT_TRUE(wait_for([&] { return rx.good() == 2 && rx.malformed() == 1; }));
  ASSERT_TRUE(wait_for([&] { return woken == 2; }));
  rx.set_on_pose({});
}

TEST(Osc, TenThousandRandomAndMalformedPacketsAndItStillAnswers) {
  auto r = OscReceiver::start(0);
  ASSERT_TRUE(r.ok());
  OscReceiver& rx = **r;
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> len(0, 200), byte(0, 255), kind(0, 3);
  auto good = message(kOscLightPath, "ffffff", {0, 0, 0.3, 0, 0, 1});
  int sent = 0;
  for (int i = 0; i < 10000; ++i) {
    std::vector<char> p;
    switch (kind(rng)) {
      case 0:  // random bytes
        p.resize(size_t(len(rng)));
        for (char& c : p) c = char(byte(rng));
        break;
      case 1:  // a good message, corrupted
        p = good;
        p[size_t(byte(rng)) % p.size()] = char(byte(rng));
        break;
      case 2:  // truncated
        p.assign(good.begin(), good.begin() + byte(rng) % good.size());
        break;
      default:  // an address that looks right with garbage after it
        p.assign(kOscLightPath, kOscLightPath + 13);
        p.resize(16 + size_t(len(rng)) / 4 * 4, char(byte(rng)));
    }
    if (send_udp(rx.port(), p.data(), p.size()) >= 0) ++sent;
    if (i % 500 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));  // let it drain
  }
  // Still answering: a good packet arrives and is the pose.
  auto last = message(kOscLightPath, "ffffff", {0.01, 0.02, 0.7, 0, 0, 1});
  ASSERT_TRUE(wait_for([&] {
    send_udp(rx.port(), last.data(), last.size());
    auto p = rx.latest();
    return p && std::abs(p->position.z - 0.7) < 1e-6;
  }));
  EXPECT_GT(rx.malformed() + rx.good(), 1000u);  // most arrived (UDP may drop some)
  for (float v : {float(rx.latest()->position.x), float(rx.latest()->direction.z)})
    EXPECT_TRUE(std::isfinite(v));
  (void)sent;
}

TEST(Osc, BindErrorsAreClear) {
  EXPECT_FALSE(OscReceiver::start(70000).ok());
  auto r = OscReceiver::start(0, "not-an-address");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("--osc-bind"), std::string::npos);
  auto a = OscReceiver::start(0);
  ASSERT_TRUE(a.ok());
  auto b = OscReceiver::start((*a)->port());  // taken
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.message().find("cannot listen"), std::string::npos) << b.message();
}

}  // namespace
}  // namespace vlight::test
