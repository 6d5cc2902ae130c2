// Light-space flow fields (light_flow.h): DIS optical flow (OpenCV's video module) between the
// shadow-and-highlight pictures of two neighbouring lights' images, both directions, and their
// forward-backward consistency as the reliability.
#include "vlight/lightfield/light_flow.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <set>

#include "frame_producer.h"
#include "vlight/lightfield/package.h"

namespace vlight::lightfield {

int flow_scale_for(const Camera& camera) {
  const int side = std::max(camera.width, camera.height);
  return std::max(1, (side + kFlowFieldMaxSide - 1) / kFlowFieldMaxSide);
}

namespace {

// Luminance of a half-float RGB image, downscaled to width x height (area average).
cv::Mat luminance(const HalfImage& image, int width, int height) {
  cv::Mat y(image.height, image.width, CV_32F);
  for (int r = 0; r < image.height; ++r) {
    const uint16_t* p = &image.pixels[size_t(r) * image.width * 3];
    float* out = y.ptr<float>(r);
    for (int x = 0; x < image.width; ++x) {
      const float v = 0.2126f * half_to_float(p[3 * x]) + 0.7152f * half_to_float(p[3 * x + 1]) +
                      0.0722f * half_to_float(p[3 * x + 2]);
      out[x] = std::isfinite(v) ? std::max(v, 0.0f) : 0.0f;
    }
  }
  if (width == image.width && height == image.height) return y;
  cv::Mat small;
  cv::resize(y, small, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  return small;
}

// Bilinear sample of a 2-channel float field at (x, y), clamped to its edge.
cv::Vec2f sample(const cv::Mat& f, float x, float y) {
  x = std::clamp(x, 0.0f, float(f.cols - 1));
  y = std::clamp(y, 0.0f, float(f.rows - 1));
  const int x0 = std::min(int(x), f.cols - 2 < 0 ? 0 : f.cols - 2);
  const int y0 = std::min(int(y), f.rows - 2 < 0 ? 0 : f.rows - 2);
  const int x1 = std::min(x0 + 1, f.cols - 1), y1 = std::min(y0 + 1, f.rows - 1);
  const float ax = x - float(x0), ay = y - float(y0);
  const cv::Vec2f a = f.at<cv::Vec2f>(y0, x0), b = f.at<cv::Vec2f>(y0, x1);
  const cv::Vec2f c = f.at<cv::Vec2f>(y1, x0), d = f.at<cv::Vec2f>(y1, x1);
  return (a * (1 - ax) + b * ax) * (1 - ay) + (c * (1 - ax) + d * ax) * ay;
}

// Bilinear sample of an 8-bit image at (x, y), clamped to its edge.
float sample8(const cv::Mat& m, float x, float y) {
  x = std::clamp(x, 0.0f, float(m.cols - 1));
  y = std::clamp(y, 0.0f, float(m.rows - 1));
  const int x0 = int(x), y0 = int(y);
  const int x1 = std::min(x0 + 1, m.cols - 1), y1 = std::min(y0 + 1, m.rows - 1);
  const float ax = x - float(x0), ay = y - float(y0);
  const float top = float(m.at<uint8_t>(y0, x0)) * (1 - ax) + float(m.at<uint8_t>(y0, x1)) * ax;
  const float bottom = float(m.at<uint8_t>(y1, x0)) * (1 - ax) + float(m.at<uint8_t>(y1, x1)) * ax;
  return top * (1 - ay) + bottom * ay;
}

}  // namespace

Expected<Image> light_flow_field(const HalfImage& a, const HalfImage& b, int width, int height,
                                 int scale, const std::vector<float>& typical) {
  if (!typical.empty() && typical.size() != size_t(width) * height)
    return Error{"light flow: the typical luminance is not of the field's size"};
  if (a.width != b.width || a.height != b.height || a.channels != 3 || b.channels != 3)
    return Error{"light flow: the two images differ in size"};
  // DIS needs a few pyramid levels of its patches: a field under kMinFlowSide pixels a side
  // moves nothing (every pixel delaunay's).
  if (std::min(width, height) < kMinFlowSide) return Image(width, height, 3);
  const cv::Mat ya = luminance(a, width, height), yb = luminance(b, width, height);
  // Each image over the brighter of the two: 1 where a pixel is lit in both, its share where
  // only the other lights it. Pixels dark in both (1/1000 of the brightest) have no motion.
  double peak = 0;
  cv::Mat m = cv::max(ya, yb);
  cv::minMaxLoc(m, nullptr, &peak);
  const float floor = float(std::max(peak, 1e-20) * 1e-3);
  cv::Mat qa(height, width, CV_8U), qb(height, width, CV_8U), dark(height, width, CV_8U);
  for (int r = 0; r < height; ++r)
    for (int x = 0; x < width; ++x) {
      const float mx = m.at<float>(r, x);
      const bool d = mx < floor;
      dark.at<uint8_t>(r, x) = d;
      const float den = std::max(mx, floor);
      qa.at<uint8_t>(r, x) =
          uint8_t(std::lround(255.0f * std::min(ya.at<float>(r, x) / den, 1.0f)));
      qb.at<uint8_t>(r, x) =
          uint8_t(std::lround(255.0f * std::min(yb.at<float>(r, x) / den, 1.0f)));
    }
  // Where one image is much darker than the other (a shadow or a highlight that is in one and
  // not the other), widened by a few pixels: the only places content is moved.
  cv::Mat gate(height, width, CV_32F);
  // The darker at most a fifth of the brighter: moved; at least half: not.
  for (int r = 0; r < height; ++r)
    for (int x = 0; x < width; ++x) {
      const float lo = float(std::min(qa.at<uint8_t>(r, x), qb.at<uint8_t>(r, x))) / 255.0f;
      gate.at<float>(r, x) = std::clamp((0.5f - lo) / 0.3f, 0.0f, 1.0f);
    }
  cv::dilate(gate, gate, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
  // Not where either image is a highlight: brighter than the pixel's typical value over the
  // package's lights (a cast shadow darkens a pixel below it; a highlight lifts one above it,
  // and a glossy highlight changes shape, not place, between lights tens of degrees apart).
  if (!typical.empty()) {
    constexpr float kHighlight = 1.5f;  // over typical: from here on less moved, none at 2.25
    cv::Mat highlight(height, width, CV_32F);
    for (int r = 0; r < height; ++r)
      for (int x = 0; x < width; ++x) {
        const float t = typical[size_t(r) * width + x];
        const float top = std::max(ya.at<float>(r, x), yb.at<float>(r, x));
        highlight.at<float>(r, x) =
            t > 0 ? std::clamp((top / t - kHighlight) / (0.5f * kHighlight), 0.0f, 1.0f) : 0.0f;
      }
    cv::dilate(highlight, highlight, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
    gate = gate.mul(1.0f - highlight);
  }
  // DIS's medium preset with 4-pixel patches (8 blur thin shadow slivers; measured on the
  // sample scene's random query set, README "flow").
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  dis->setPatchSize(4);
  // Two estimates, of the pictures as they are (thin slivers of moving shadow) and blurred by
  // kBlur pixels (broad uniform shadows, whose insides have nothing to match): each pixel keeps
  // the more reliable.
  constexpr double kBlur = 5.0;
  cv::Mat qa_blur, qb_blur;
  cv::GaussianBlur(qa, qa_blur, cv::Size(0, 0), kBlur);
  cv::GaussianBlur(qb, qb_blur, cv::Size(0, 0), kBlur);
  cv::Mat ab[2], ba[2];
  try {
    dis->calc(qa, qb, ab[0]);  // qa(x) ~ qb(x + ab(x))
    dis->calc(qb, qa, ba[0]);
    dis->calc(qa_blur, qb_blur, ab[1]);
    dis->calc(qb_blur, qa_blur, ba[1]);
  } catch (const cv::Exception& e) {
    return Error{"light flow: OpenCV's DIS optical flow failed on a " + std::to_string(width) +
                 "x" + std::to_string(height) + " field: " + e.what()};
  }
  // No motion beyond the field's own size (and none a half float cannot hold).
  const float most = float(std::max(width, height));
  Image out(width, height, 3);
  for (int r = 0; r < height; ++r)
    for (int x = 0; x < width; ++x) {
      float* o = &out.pixels[(size_t(r) * width + x) * 3];
      o[0] = o[1] = o[2] = 0.0f;
      if (dark.at<uint8_t>(r, x)) continue;  // dark in both: nothing to move
      for (int k = 0; k < 2; ++k) {
        const cv::Vec2f f = ab[k].at<cv::Vec2f>(r, x);
        if (!std::isfinite(f[0]) || !std::isfinite(f[1]) || std::abs(f[0]) > most ||
            std::abs(f[1]) > most)
          continue;
        const cv::Vec2f back = sample(ba[k], float(x) + f[0], float(r) + f[1]);
        // Consistent within tol (5 pixels of the field and half the motion): reliable; beyond
        // twice that, not at all. Alike in both (the gate): nothing to move.
        const float e = float(cv::norm(f + back)), tol = 5.0f + 0.5f * float(cv::norm(f));
        float c = std::clamp(2.0f - e / tol, 0.0f, 1.0f) * gate.at<float>(r, x);
        // And the motion must explain the change: b's picture read where the motion says a's
        // content went must match a's better than b's picture read in place, reliable when it
        // halves the mismatch, not at all when it does not lower it (a change of shading, a
        // highlight that grows, is not a motion).
        const float moved = std::abs(float(qa.at<uint8_t>(r, x)) -
                                     sample8(qb, float(x) + f[0], float(r) + f[1])),
                    still = std::abs(float(qa.at<uint8_t>(r, x)) - float(qb.at<uint8_t>(r, x)));
        c *= std::clamp(2.0f - 2.0f * moved / std::max(still, 0.25f), 0.0f, 1.0f);
        if (c > o[2]) {
          o[0] = std::clamp(f[0] * float(scale), -65504.0f, 65504.0f);  // a half float's range
          o[1] = std::clamp(f[1] * float(scale), -65504.0f, 65504.0f);
          o[2] = c;
        }
      }
    }
  return out;
}

Expected<std::vector<float>> typical_luminance(
    int images, const std::function<Expected<const HalfImage*>(int)>& image, int width,
    int height) {
  // At most kTypicalImages of them, evenly spread over the package's order; the value three
  // quarters of them are under (a highlight lights a pixel in few; a cast shadow may darken
  // it in half).
  constexpr int kTypicalImages = 64;
  constexpr double kTypicalShare = 0.75;
  const int n = std::min(images, kTypicalImages);
  std::vector<float> values(size_t(n) * width * height);
  for (int k = 0; k < n; ++k) {
    auto im = image(int(int64_t(k) * images / n));
    if (!im) return im.error();
    const cv::Mat y = luminance(**im, width, height);
    for (int r = 0; r < height; ++r)
      for (int x = 0; x < width; ++x) values[(size_t(r) * width + x) * n + k] = y.at<float>(r, x);
  }
  std::vector<float> out(size_t(width) * height, 0.0f);
  if (n == 0) return out;
  for (size_t p = 0; p < out.size(); ++p) {
    float* v = &values[p * n];
    const int k = std::min(n - 1, int(kTypicalShare * n));
    std::nth_element(v, v + k, v + n);
    out[p] = v[k];
  }
  return out;
}

std::vector<std::pair<int, int>> flow_edges(const LightGrid& grid, int neighbours) {
  std::set<std::pair<int, int>> edges;
  auto add = [&](int i, int j) {
    if (i != j) edges.insert({std::min(i, j), std::max(i, j)});
  };
  for (const std::array<int, 3>& t : methods::delaunay_triangles(grid))
    add(t[0], t[1]), add(t[1], t[2]), add(t[0], t[2]);
  if (neighbours > 0) {
    std::vector<int> idx(size_t(neighbours) + 1);
    std::vector<double> dist(idx.size());
    for (int i = 0; i < grid.size(); ++i) {
      const int n = grid.knn(grid.index_coord(i), neighbours + 1, idx.data(), dist.data());
      for (int k = 0; k < n; ++k) add(i, idx[size_t(k)]);
    }
  }
  return {edges.begin(), edges.end()};
}

Expected<FlowPreparation> prepare_package_flow(
    const std::filesystem::path& package, int neighbours,
    const std::function<void(size_t, size_t)>& progress) {
  const auto start = std::chrono::steady_clock::now();
  auto pkg = Package::open(package);
  if (!pkg) return pkg.error();
  const Manifest& m = pkg->manifest();
  auto grid = LightGrid::build(m.domain, m.lights);  // sample i is package light i
  if (!grid) return Error{package.string() + ": " + grid.message()};
  if (grid->size() < 2) return Error{package.string() + ": one light has no neighbours to flow to"};
  const std::vector<std::pair<int, int>> edges = flow_edges(*grid, neighbours);
  FlowPreparation r;
  r.fields = edges.size();
  r.scale = flow_scale_for(m.camera);
  r.width = flow_field_size(m.camera.width, r.scale);
  r.height = flow_field_size(m.camera.height, r.scale);
  auto typical = typical_luminance(
      int(m.lights.size()), [&](int i) { return pkg->image(i); }, r.width, r.height);
  if (!typical) return typical.error();
  std::atomic<size_t> done{0};
  std::mutex mutex;
  double reliable = 0;
  Status s = save_flow_fields(package, r.scale, edges, [&](size_t e) -> Expected<Image> {
    auto a = pkg->image(edges[e].first);
    if (!a) return a.error();
    auto b = pkg->image(edges[e].second);
    if (!b) return b.error();
    auto f = light_flow_field(**a, **b, r.width, r.height, r.scale, *typical);
    if (!f) return f.error();
    double sum = 0;
    for (size_t p = 2; p < f->pixels.size(); p += 3) sum += f->pixels[p];
    {
      std::lock_guard<std::mutex> lock(mutex);
      reliable += sum / double(size_t(r.width) * r.height);
    }
    if (progress) progress(++done, edges.size());
    return f;
  });
  if (!s) return s.error();
  r.reliable = edges.empty() ? 0 : reliable / double(edges.size());
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace vlight::lightfield
