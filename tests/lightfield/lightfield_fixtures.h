// Small packages and images made in code for the lightfield tests.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <vector>

#include "test_support.h"
#include "vlight/lightfield/package.h"

namespace vlight::test {

// A deterministic pseudo-random RGB image whose content depends on `salt`.
inline lightfield::Image test_image(int w, int h, int salt) {
  lightfield::Image img(w, h, 3);
  std::mt19937 r(1000u + unsigned(salt));
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (float& v : img.pixels) v = u(r);
  return img;
}

inline lightfield::Manifest test_manifest(const std::vector<glm::dvec3>& positions, int w, int h) {
  lightfield::Manifest m;
  m.camera = lightfield::Camera::from_fov(w, h, 20.0);
  m.capture_device = "test";
  m.capture_created = "2026-01-01T00:00:00Z";
  for (size_t i = 0; i < positions.size(); ++i) {
    lightfield::LightSample s;
    s.position = positions[i];
    m.lights.push_back(s);
  }
  return m;
}

inline std::vector<glm::dvec3> grid_positions(int n, double pitch) {
  std::vector<glm::dvec3> p;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      p.push_back({(x - (n - 1) / 2.0) * pitch, (y - (n - 1) / 2.0) * pitch, 0.0});
  return p;
}

// Writes a package of test images; returns the images written (float, before half rounding).
inline std::vector<lightfield::Image> write_test_package(const std::filesystem::path& dest,
                                                         const std::vector<glm::dvec3>& positions,
                                                         int w = 16, int h = 12,
                                                         bool ambient = false) {
  auto writer = lightfield::PackageWriter::begin(dest, test_manifest(positions, w, h));
  EXPECT_TRUE(writer.ok()) << (writer.ok() ? "" : writer.message());
  std::vector<lightfield::Image> images;
  for (size_t i = 0; i < positions.size(); ++i) {
    images.push_back(test_image(w, h, int(i)));
    Status s = writer->add_image(int(i), images.back());
    EXPECT_TRUE(s.ok()) << s.message();
  }
  if (ambient) {
    EXPECT_TRUE(writer->set_ambient(test_image(w, h, 999)).ok());
  }
  Status s = writer->commit();
  EXPECT_TRUE(s.ok()) << s.message();
  return images;
}

}  // namespace vlight::test
