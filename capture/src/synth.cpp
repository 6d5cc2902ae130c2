// The synthetic capture: an Embree 3 direct-light ray tracer with a cached G-buffer, and the
// packaging of one rendered image per planned light.
#include "vlight/capture/synth.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tiny_obj_loader.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <limits>
#include <string>
#include <vector>

#include "vlight/lightfield/limits.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/progress.h"
#include "vlight/lightfield/spot.h"

namespace vlight::capture {

glm::dmat3 rotation_xyz_deg(const glm::dvec3& deg) {
  const glm::dvec3 r = glm::radians(deg);
  const double cx = std::cos(r.x), sx = std::sin(r.x);
  const double cy = std::cos(r.y), sy = std::sin(r.y);
  const double cz = std::cos(r.z), sz = std::sin(r.z);
  // glm matrices are column-major: m[col][row].
  const glm::dmat3 rx(1, 0, 0, 0, cx, sx, 0, -sx, cx);
  const glm::dmat3 ry(cy, 0, -sy, 0, 1, 0, sy, 0, cy);
  const glm::dmat3 rz(cz, sz, 0, -sz, cz, 0, 0, 0, 1);
  return rz * ry * rx;
}

namespace {

constexpr double kPi = 3.14159265358979323846;
// Shadow rays start this far off the surface (metres) and stop this short of the light.
constexpr double kShadowEpsM = 1e-4;
// Radiance is clamped to the largest half float, so that packaged images never hold inf.
constexpr double kMaxRadiance = 65504.0;
constexpr double kMinDistanceSq = 1e-12;
constexpr size_t kMaxMeshTriangles = size_t{1} << 26;

bool finite(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// A primary ray from `o` along unit `d`, unbounded, with no hit yet.
RTCRayHit primary_ray(const glm::dvec3& o, const glm::dvec3& d) {
  RTCRayHit rh{};
  rh.ray.org_x = float(o.x);
  rh.ray.org_y = float(o.y);
  rh.ray.org_z = float(o.z);
  rh.ray.dir_x = float(d.x);
  rh.ray.dir_y = float(d.y);
  rh.ray.dir_z = float(d.z);
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = std::numeric_limits<float>::infinity();
  rh.ray.mask = 0xFFFFFFFFu;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

// The manifest's provenance of a scene: its file, or "embedded NAME".
std::string scene_label(const Scene& scene) {
  return scene.source.empty() ? "embedded " + scene.embedded : scene.source.string();
}

std::string utc_now_iso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

// Per Embree geometry: what the hit shader needs.
struct GeomInfo {
  Shape::Kind kind = Shape::Kind::kBox;
  int material = 0;
  glm::dvec3 center{0.0};  // sphere
  double radius = 0.0;     // sphere
  // Smooth meshes: three normals per triangle (zero where the OBJ face has none).
  std::vector<glm::vec3> corner_normals;
};

// A triangle soup being assembled for one geometry.
struct Triangles {
  std::vector<glm::vec3> vertices;
  std::vector<uint32_t> indices;
  void add(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
    const auto base = uint32_t(vertices.size());
    vertices.push_back(glm::vec3(a));
    vertices.push_back(glm::vec3(b));
    vertices.push_back(glm::vec3(c));
    indices.insert(indices.end(), {base, base + 1, base + 2});
  }
  void quad(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c, const glm::dvec3& d) {
    add(a, b, c);
    add(a, c, d);
  }
};

}  // namespace

// A plane shape's rectangle, for the planes-only path.
struct PlaneRect {
  glm::dvec3 center, n, u, v;
  double hu = 0, hv = 0;
  int material = 0;
};

struct SynthRenderer::Impl {
  Geometry geometry = Geometry::kRayTraced;
  std::vector<PlaneRect> planes;  // kPlanesOnly
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::string embree_error;
  lightfield::Camera camera;
  double light_intensity = 1.0;
  int spp = 1;
  std::vector<Material> materials;
  std::vector<GeomInfo> geoms;  // by Embree geometry id

  // G-buffer, one entry per camera sample (pixel-major, spp samples per pixel).
  std::vector<int> material;        // -1: the ray missed
  std::vector<glm::vec3> position;  // hit point, rig frame
  std::vector<glm::vec3> origin;    // shadow-ray origin: hit point off the surface
  std::vector<glm::vec3> normal;    // unit shading normal, facing the camera
  std::vector<glm::vec3> view;      // unit vector from the hit point to the camera

  mutable std::atomic<uint64_t> rays{0};

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  Status attach_triangles(const Triangles& tris, GeomInfo info, const std::string& what) {
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (!g) return Error{what + ": Embree cannot create a triangle geometry: " + embree_error};
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
        g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), tris.vertices.size()));
    auto* idx = static_cast<uint32_t*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t),
                                tris.indices.size() / 3));
    if (!v || !idx) {
      rtcReleaseGeometry(g);
      return Error{what + ": Embree cannot allocate buffers: " + embree_error};
    }
    for (size_t i = 0; i < tris.vertices.size(); ++i) {
      v[3 * i + 0] = tris.vertices[i].x;
      v[3 * i + 1] = tris.vertices[i].y;
      v[3 * i + 2] = tris.vertices[i].z;
    }
    std::copy(tris.indices.begin(), tris.indices.end(), idx);
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    if (geoms.size() <= id) geoms.resize(id + 1);
    geoms[id] = std::move(info);
    return {};
  }

  Status attach_sphere(const Shape& s) {
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
    if (!g) return Error{"Embree cannot create a sphere geometry: " + embree_error};
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0,
                                                          RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
    if (!v) {
      rtcReleaseGeometry(g);
      return Error{"Embree cannot allocate a sphere: " + embree_error};
    }
    v[0] = float(s.center.x);
    v[1] = float(s.center.y);
    v[2] = float(s.center.z);
    v[3] = float(s.radius);
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    GeomInfo info;
    info.kind = Shape::Kind::kSphere;
    info.material = s.material;
    info.center = s.center;
    info.radius = s.radius;
    if (geoms.size() <= id) geoms.resize(id + 1);
    geoms[id] = std::move(info);
    return {};
  }

  Status add_shape(const Scene& sc, size_t index) {
    const Shape& s = sc.shapes[index];
    const std::string field = "shapes[" + std::to_string(index) + "]";
    const std::string file = scene_file_name(sc);
    if (s.material < 0 || size_t(s.material) >= sc.materials.size()) {
      return make_error(file, field + ".material", "index out of range");
    }
    GeomInfo info;
    info.kind = s.kind;
    info.material = s.material;
    Triangles tris;
    switch (s.kind) {
      case Shape::Kind::kPlane: {
        const glm::dvec3 n = glm::normalize(s.normal);
        const glm::dvec3 u = glm::normalize(s.u_axis - glm::dot(s.u_axis, n) * n);
        const glm::dvec3 v = glm::cross(n, u);
        const glm::dvec3 du = u * s.size.x, dv = v * s.size.y;
        tris.quad(s.center - du - dv, s.center + du - dv, s.center + du + dv, s.center - du + dv);
        if (!finite(du) || !finite(dv)) return make_error(file, field, "degenerate plane");
        return attach_triangles(tris, std::move(info), field);
      }
      case Shape::Kind::kBox: {
        const glm::dmat3 r = rotation_xyz_deg(s.rotation_deg);
        glm::dvec3 c[8];
        for (int i = 0; i < 8; ++i) {
          const glm::dvec3 sign((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
          c[i] = s.center + r * (sign * s.size);
        }
        tris.quad(c[0], c[2], c[3], c[1]);  // -z
        tris.quad(c[4], c[5], c[7], c[6]);  // +z
        tris.quad(c[0], c[1], c[5], c[4]);  // -y
        tris.quad(c[2], c[6], c[7], c[3]);  // +y
        tris.quad(c[0], c[4], c[6], c[2]);  // -x
        tris.quad(c[1], c[3], c[7], c[5]);  // +x
        return attach_triangles(tris, std::move(info), field);
      }
      case Shape::Kind::kSphere:
        return attach_sphere(s);
      case Shape::Kind::kMesh:
        return add_mesh(s, file, field, std::move(info));
    }
    return make_error(file, field + ".type", "unknown shape kind");
  }

  Status add_mesh(const Shape& s, const std::string& file, const std::string& field,
                  GeomInfo info) {
    const std::string where = field + ".file";
    tinyobj::ObjReaderConfig config;
    config.triangulate = true;
    config.vertex_color = false;
    tinyobj::ObjReader reader;
    if (!reader.ParseFromFile(s.file.string(), config)) {
      std::string why = reader.Error();
      while (!why.empty() && (why.back() == '\n' || why.back() == '\r')) why.pop_back();
      std::replace(why.begin(), why.end(), '\n', ' ');
      return make_error(
          file, where, "cannot load \"" + s.file.string() + "\"" + (why.empty() ? "" : ": " + why));
    }
    const tinyobj::attrib_t& attrib = reader.GetAttrib();
    const size_t nv = attrib.vertices.size() / 3;
    const size_t nn = attrib.normals.size() / 3;
    const glm::dmat3 r = rotation_xyz_deg(s.rotation_deg);
    Triangles tris;
    bool any_normals = false;
    std::vector<glm::vec3> corner_normals;
    for (const tinyobj::shape_t& shape : reader.GetShapes()) {
      const auto& mesh = shape.mesh;
      size_t offset = 0;
      for (size_t f = 0; f < mesh.num_face_vertices.size(); ++f) {
        const size_t count = mesh.num_face_vertices[f];
        if (count != 3 || offset + 3 > mesh.indices.size()) {
          return make_error(file, where, "\"" + s.file.string() + "\": a face is not a triangle");
        }
        glm::dvec3 p[3];
        glm::vec3 n[3];
        bool has_n = true;
        for (int k = 0; k < 3; ++k) {
          const tinyobj::index_t& ix = mesh.indices[offset + size_t(k)];
          if (ix.vertex_index < 0 || size_t(ix.vertex_index) >= nv) {
            return make_error(file, where,
                              "\"" + s.file.string() + "\": vertex index out of range");
          }
          const float* q = &attrib.vertices[3 * size_t(ix.vertex_index)];
          p[k] = s.center + r * (s.scale * glm::dvec3(q[0], q[1], q[2]));
          if (!finite(p[k])) {
            return make_error(file, where, "\"" + s.file.string() + "\": non-finite vertex");
          }
          if (ix.normal_index >= 0 && size_t(ix.normal_index) < nn) {
            const float* m = &attrib.normals[3 * size_t(ix.normal_index)];
            const glm::dvec3 rn = r * glm::dvec3(m[0], m[1], m[2]);
            const double len = glm::length(rn);
            if (std::isfinite(len) && len > 1e-12) {
              n[k] = glm::vec3(rn / len);
            } else {
              has_n = false;
            }
          } else {
            has_n = false;
          }
        }
        offset += 3;
        tris.add(p[0], p[1], p[2]);
        for (int k = 0; k < 3; ++k) corner_normals.push_back(has_n ? n[k] : glm::vec3(0.0f));
        any_normals = any_normals || has_n;
        if (tris.indices.size() / 3 > kMaxMeshTriangles) {
          return make_error(file, where,
                            "\"" + s.file.string() + "\": more than " +
                                std::to_string(kMaxMeshTriangles) + " triangles");
        }
      }
    }
    if (tris.indices.empty()) {
      return make_error(file, where, "\"" + s.file.string() + "\": no triangles");
    }
    if (any_normals) info.corner_normals = std::move(corner_normals);
    return attach_triangles(tris, std::move(info), field);
  }

  // Fills the G-buffer entry `i` from a primary hit (or a miss).
  void shade_primary(size_t i, const glm::dvec3& o, const glm::dvec3& d, const RTCRayHit& rh) {
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID || rh.hit.geomID >= geoms.size()) {
      material[i] = -1;
      return;
    }
    const GeomInfo& g = geoms[rh.hit.geomID];
    glm::dvec3 p = o + double(rh.ray.tfar) * d;
    glm::dvec3 ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
    if (g.kind == Shape::Kind::kSphere) {
      ng = p - g.center;
      const double len = glm::length(ng);
      if (len > 0.0) p = g.center + ng * (g.radius / len);  // snap onto the exact sphere
    }
    double len = glm::length(ng);
    if (!(len > 0.0) || !std::isfinite(len)) {
      material[i] = -1;  // degenerate triangle: treat as a miss rather than shade garbage
      return;
    }
    ng /= len;
    const glm::dvec3 v = -d;
    if (glm::dot(ng, v) < 0.0) ng = -ng;
    glm::dvec3 ns = ng;
    if (!g.corner_normals.empty()) {
      const size_t t = size_t(rh.hit.primID) * 3;
      const double u = rh.hit.u, w = rh.hit.v;
      const glm::dvec3 sn = (1.0 - u - w) * glm::dvec3(g.corner_normals[t]) +
                            u * glm::dvec3(g.corner_normals[t + 1]) +
                            w * glm::dvec3(g.corner_normals[t + 2]);
      const double sl = glm::length(sn);
      if (sl > 1e-9 && std::isfinite(sl)) {
        ns = sn / sl;
        if (glm::dot(ns, ng) < 0.0) ns = -ns;
      }
    }
    material[i] = g.material;
    position[i] = glm::vec3(p);
    origin[i] = glm::vec3(p + ng * kShadowEpsM);
    normal[i] = glm::vec3(ns);
    view[i] = glm::vec3(v);
  }

  // The nearest plane along o + t d (t > 0), or -1.
  int hit_plane(const glm::dvec3& o, const glm::dvec3& d, double* t_hit) const {
    int best = -1;
    double best_t = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < planes.size(); ++i) {
      const PlaneRect& p = planes[i];
      const double den = glm::dot(p.n, d);
      if (std::abs(den) < 1e-12) continue;
      const double t = glm::dot(p.n, p.center - o) / den;
      if (!(t > 1e-9) || t >= best_t) continue;
      const glm::dvec3 q = o + t * d - p.center;
      if (std::abs(glm::dot(q, p.u)) > p.hu || std::abs(glm::dot(q, p.v)) > p.hv) continue;
      best = int(i);
      best_t = t;
    }
    *t_hit = best_t;
    return best;
  }

  // Fills G-buffer entry `i` from a hit of plane `k` at distance t (the planes-only path).
  void store_plane_hit(size_t i, const glm::dvec3& o, const glm::dvec3& d, int k, double t) {
    const glm::dvec3 p = o + t * d, v = -d;
    glm::dvec3 nn = planes[k].n;
    if (glm::dot(nn, v) < 0.0) nn = -nn;
    material[i] = planes[k].material;
    position[i] = glm::vec3(p);
    origin[i] = glm::vec3(p + nn * kShadowEpsM);
    normal[i] = glm::vec3(nn);
    view[i] = glm::vec3(v);
  }

  // Rows [y0, y1) of the image lit by one light into `image` (the whole image's base pointer).
  // A point light at `light` (inverse-square falloff, `spot` or omnidirectional), or with
  // `distant` a light at infinity in the unit direction `light` (no falloff: irradiance at
  // normal incidence 1, shadow rays unbounded). `scale`: RGB intensity x the scene's. Serial.
  void shade_rows(bool distant, const glm::dvec3& light, const lightfield::SpotProfile* spot,
                  const glm::dvec3& scale, bool shadows, int y0, int y1, float* image) const {
    shadows = shadows && scene != nullptr;  // the planes-only path casts no shadows
    const int w = camera.width;
    const double inv_spp = 1.0 / spp;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    uint64_t local_rays = 0;
    for (int y = y0; y < y1; ++y) {
      float* out = image + size_t(y) * w * 3;
      for (int x = 0; x < w; ++x) {
        glm::dvec3 sum(0.0);
        const size_t base = (size_t(y) * w + x) * spp;
        for (size_t i = base; i < base + size_t(spp); ++i) {
          const int mi = material[i];
          if (mi < 0) continue;
          const glm::dvec3 p(position[i]);
          const glm::dvec3 n(normal[i]);
          glm::dvec3 l = light;  // unit, towards the light
          double r2 = 1.0;       // distant: irradiance as at 1 m
          if (!distant) {
            const glm::dvec3 to_light = light - p;
            r2 = glm::dot(to_light, to_light);
            if (!(r2 > kMinDistanceSq)) continue;
            l = to_light / std::sqrt(r2);
          }
          const double ndl = glm::dot(n, l);
          if (!(ndl > 0.0)) continue;
          double k = 1.0;
          if (spot) {
            k = spot->value_from_cos(glm::dot(spot->axis, -l));
            if (!(k > 0.0)) continue;
            k = std::min(k, 1.0);
          }
          if (shadows) {
            // Shadow ray from just off the surface to just short of the light (or unbounded).
            const glm::dvec3 o(origin[i]);
            glm::dvec3 dir = l;
            float tfar = std::numeric_limits<float>::infinity();
            if (!distant) {
              const glm::dvec3 to_light_o = light - o;
              const double dist_o = glm::length(to_light_o);
              if (dist_o > 2.0 * kShadowEpsM) {
                dir = to_light_o / dist_o;
                tfar = float(dist_o - kShadowEpsM);
              } else {
                tfar = -1.0f;  // the light touches the surface: no occluder between
              }
            }
            if (tfar > 0.0f) {
              RTCRay ray{};
              ray.org_x = float(o.x);
              ray.org_y = float(o.y);
              ray.org_z = float(o.z);
              ray.dir_x = float(dir.x);
              ray.dir_y = float(dir.y);
              ray.dir_z = float(dir.z);
              ray.tnear = 0.0f;
              ray.tfar = tfar;
              ray.mask = 0xFFFFFFFFu;
              rtcOccluded1(scene, &ctx, &ray);
              ++local_rays;
              if (ray.tfar < 0.0f) continue;  // occluded: Embree sets tfar to -inf
            }
          }
          const Material& mat = materials[size_t(mi)];
          glm::dvec3 brdf = mat.albedo / kPi;
          if (mat.specular != glm::dvec3(0.0)) {
            const glm::dvec3 hv = l + glm::dvec3(view[i]);
            const double hl = glm::length(hv);
            if (hl > 1e-12) {
              const double ndh = std::max(0.0, glm::dot(n, hv / hl));
              brdf += mat.specular *
                      ((mat.shininess + 8.0) / (8.0 * kPi) * std::pow(ndh, mat.shininess));
            }
          }
          sum += brdf * (k * ndl / r2);
        }
        for (int c = 0; c < 3; ++c) {
          const double v = sum[c] * scale[c] * inv_spp;
          out[3 * x + c] = std::isfinite(v) ? float(std::clamp(v, 0.0, kMaxRadiance)) : 0.0f;
        }
      }
    }
    rays.fetch_add(local_rays, std::memory_order_relaxed);
  }

  void build_gbuffer() {
    const int w = camera.width, h = camera.height;
    const int side = std::max(1, int(std::lround(std::sqrt(double(spp)))));
    const size_t n = size_t(w) * size_t(h) * size_t(spp);
    material.assign(n, -1);
    position.assign(n, glm::vec3(0.0f));
    origin.assign(n, glm::vec3(0.0f));
    normal.assign(n, glm::vec3(0.0f));
    view.assign(n, glm::vec3(0.0f));
    const glm::dvec3 o = camera.center_rig();
    tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
      RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      for (int y = rows.begin(); y < rows.end(); ++y) {
        for (int x = 0; x < w; ++x) {
          for (int s = 0; s < spp; ++s) {
            const double px = x + (s % side + 0.5) / side;
            const double py = y + (s / side + 0.5) / side;
            const glm::dvec3 d = camera.ray_direction_rig(px, py);
            const size_t i = (size_t(y) * w + x) * spp + s;
            if (!scene) {  // the planes-only path: the planes' equations, no Embree
              double t = 0;
              if (const int k = hit_plane(o, d, &t); k >= 0) store_plane_hit(i, o, d, k, t);
              continue;
            }
            RTCRayHit rh = primary_ray(o, d);
            rtcIntersect1(scene, &ctx, &rh);
            shade_primary(i, o, d, rh);
          }
        }
      }
    });
    if (scene) rays.fetch_add(n, std::memory_order_relaxed);
  }
};

SynthRenderer::SynthRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SynthRenderer::SynthRenderer(SynthRenderer&&) noexcept = default;
SynthRenderer& SynthRenderer::operator=(SynthRenderer&&) noexcept = default;
SynthRenderer::~SynthRenderer() = default;

bool SynthRenderer::planes_only(const Scene& scene) {
  return !scene.shapes.empty() &&
         std::all_of(scene.shapes.begin(), scene.shapes.end(),
                     [](const Shape& s) { return s.kind == Shape::Kind::kPlane; });
}

Expected<SynthRenderer> SynthRenderer::create(const Scene& scene) {
  return create(scene, Geometry::kRayTraced);
}

Expected<SynthRenderer> SynthRenderer::create(const Scene& scene, Geometry geometry) {
  const std::string file = scene_file_name(scene);
  if (scene.camera.width < 1 || scene.camera.height < 1 ||
      scene.camera.width > kMaxImageDimension || scene.camera.height > kMaxImageDimension ||
      int64_t{scene.camera.width} * scene.camera.height > kMaxImagePixels) {
    return make_error(file, "camera", "image size out of range");
  }
  const int side = int(std::lround(std::sqrt(double(scene.samples_per_pixel))));
  if (scene.samples_per_pixel < 1 || side * side != scene.samples_per_pixel ||
      int64_t{scene.samples_per_pixel} * scene.camera.width * scene.camera.height >
          kMaxImagePixels) {
    return make_error(file, "samples_per_pixel", "must be a square (1, 4, 9, ...) within limits");
  }
  if (!(scene.light_intensity > 0.0) || !std::isfinite(scene.light_intensity)) {
    return make_error(file, "light_intensity", "must be > 0 and finite");
  }
  if (geometry == Geometry::kPlanesOnly) {
    if (!planes_only(scene))
      return make_error(file, "shapes", "the planes-only path needs a scene of planes");
    auto impl = std::make_unique<Impl>();
    impl->geometry = geometry;
    impl->camera = scene.camera;
    impl->light_intensity = scene.light_intensity;
    impl->spp = scene.samples_per_pixel;
    impl->materials = scene.materials;
    for (size_t i = 0; i < scene.shapes.size(); ++i) {
      const Shape& sh = scene.shapes[i];
      if (sh.material < 0 || size_t(sh.material) >= scene.materials.size())
        return make_error(file, "shapes[" + std::to_string(i) + "].material", "index out of range");
      PlaneRect r;
      r.center = sh.center;
      r.n = glm::normalize(sh.normal);
      r.u = glm::normalize(sh.u_axis - glm::dot(sh.u_axis, r.n) * r.n);
      r.v = glm::cross(r.n, r.u);
      r.hu = sh.size.x;
      r.hv = sh.size.y;
      r.material = sh.material;
      if (!finite(r.u) || !finite(r.v) || !(r.hu > 0) || !(r.hv > 0))
        return make_error(file, "shapes[" + std::to_string(i) + "]", "degenerate plane");
      impl->planes.push_back(r);
    }
    impl->build_gbuffer();
    return SynthRenderer(std::move(impl));
  }
  try {
    auto impl = std::make_unique<Impl>();
    impl->device = rtcNewDevice(nullptr);
    if (!impl->device) return Error{"Embree: cannot create a device"};
    rtcSetDeviceErrorFunction(
        impl->device,
        [](void* user, RTCError, const char* str) {
          static_cast<std::string*>(user)->assign(str ? str : "unknown error");
        },
        &impl->embree_error);
    if (!rtcGetDeviceProperty(impl->device, RTC_DEVICE_PROPERTY_POINT_GEOMETRY_SUPPORTED)) {
      return Error{"Embree: this build lacks point (sphere) geometry"};
    }
    impl->scene = rtcNewScene(impl->device);
    rtcSetSceneFlags(impl->scene, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(impl->scene, RTC_BUILD_QUALITY_HIGH);
    impl->camera = scene.camera;
    impl->light_intensity = scene.light_intensity;
    impl->spp = scene.samples_per_pixel;
    impl->materials = scene.materials;
    for (size_t i = 0; i < scene.shapes.size(); ++i) {
      Status st = impl->add_shape(scene, i);
      if (!st) return st.error();
    }
    rtcCommitScene(impl->scene);
    if (rtcGetDeviceError(impl->device) != RTC_ERROR_NONE) {
      return Error{"Embree: scene build failed: " + impl->embree_error};
    }
    impl->build_gbuffer();
    return SynthRenderer(std::move(impl));
  } catch (const std::exception& e) {
    return make_error(file, "", std::string("cannot build the renderer: ") + e.what());
  }
}

const lightfield::Camera& SynthRenderer::camera() const { return impl_->camera; }

uint64_t SynthRenderer::rays_traced() const { return impl_->rays.load(std::memory_order_relaxed); }

lightfield::Image SynthRenderer::render(const lightfield::VirtualLight& light) const {
  return render(light, true);
}

lightfield::Image SynthRenderer::render(const lightfield::VirtualLight& light, bool shadows) const {
  lightfield::Image image;
  render(light, shadows, &image);
  return image;
}

void SynthRenderer::render(const lightfield::VirtualLight& light, bool shadows,
                           lightfield::Image* out) const {
  const int w = impl_->camera.width, h = impl_->camera.height;
  if (out->width != w || out->height != h || out->channels != 3) *out = lightfield::Image(w, h, 3);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
    render_rows(light, shadows, rows.begin(), rows.end(), out->pixels.data());
  });
}

void SynthRenderer::render_rows(const lightfield::VirtualLight& light, bool shadows, int y0, int y1,
                                float* image) const {
  const Impl& m = *impl_;
  glm::dvec3 scale = m.light_intensity * light.intensity;
  for (int c = 0; c < 3; ++c) scale[c] = std::isfinite(scale[c]) ? std::max(0.0, scale[c]) : 0.0;
  if (!finite(light.position) || scale == glm::dvec3(0.0)) {  // lights nothing
    std::fill(image + size_t(y0) * m.camera.width * 3, image + size_t(y1) * m.camera.width * 3,
              0.0f);
    return;
  }
  const lightfield::SpotProfile spot = lightfield::SpotProfile::from(light);
  m.shade_rows(false, light.position, spot.omni ? nullptr : &spot, scale, shadows, y0, y1, image);
}

lightfield::Image SynthRenderer::render_distant(const glm::dvec3& direction_rig,
                                                const glm::dvec3& intensity_rgb) const {
  const Impl& m = *impl_;
  const int w = m.camera.width, h = m.camera.height;
  lightfield::Image image(w, h, 3, 0.0f);
  glm::dvec3 scale = m.light_intensity * intensity_rgb;
  for (int c = 0; c < 3; ++c) scale[c] = std::isfinite(scale[c]) ? std::max(0.0, scale[c]) : 0.0;
  const double len = glm::length(direction_rig);
  if (!finite(direction_rig) || !(len > 0.0) || !std::isfinite(len) || scale == glm::dvec3(0.0))
    return image;  // lights nothing
  const glm::dvec3 d = direction_rig / len;
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
    m.shade_rows(true, d, nullptr, scale, true, rows.begin(), rows.end(), image.pixels.data());
  });
  return image;
}

lightfield::Image SynthRenderer::render_ambient(double level) const {
  const Impl& m = *impl_;
  const int w = m.camera.width, h = m.camera.height, spp = m.spp;
  lightfield::Image image(w, h, 3, 0.0f);
  if (!std::isfinite(level) || level <= 0.0) return image;
  level = std::min(level, kMaxRadiance);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y) {
      float* out = image.row(y);
      for (int x = 0; x < w; ++x) {
        glm::dvec3 sum(0.0);
        const size_t base = (size_t(y) * w + x) * spp;
        for (size_t i = base; i < base + size_t(spp); ++i) {
          if (m.material[i] >= 0) sum += m.materials[size_t(m.material[i])].albedo;
        }
        for (int c = 0; c < 3; ++c) out[3 * x + c] = float(sum[c] * level / spp);
      }
    }
  });
  return image;
}

Geometry SynthRenderer::geometry() const { return impl_->geometry; }

lightfield::WorldPoints SynthRenderer::world_points() const {
  const Impl& im = *impl_;
  lightfield::WorldPoints wp;
  wp.width = im.camera.width;
  wp.height = im.camera.height;
  const size_t n = size_t(wp.width) * wp.height;
  wp.position.resize(n);
  wp.valid.resize(n);
  for (size_t p = 0; p < n; ++p) {
    const size_t i = p * size_t(im.spp);
    wp.valid[p] = im.material[i] >= 0;
    wp.position[p] = im.position[i];
  }
  return wp;
}

void SynthRenderer::trace_depth(const lightfield::Camera& camera, std::vector<float>* depth,
                                const glm::dmat4& rig_to_scene) const {
  const Impl& m = *impl_;
  const int w = camera.width, h = camera.height;
  depth->assign(size_t(std::max(w, 0)) * std::max(h, 0), std::numeric_limits<float>::infinity());
  const glm::dvec3 o_rig = camera.center_rig();
  const glm::dvec3 o = glm::dvec3(rig_to_scene * glm::dvec4(o_rig, 1.0));
  const glm::dmat3 turn(rig_to_scene);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (int y = rows.begin(); y < rows.end(); ++y)
      for (int x = 0; x < w; ++x) {
        const glm::dvec3 d = glm::normalize(turn * camera.ray_direction_rig(x + 0.5, y + 0.5));
        float t = std::numeric_limits<float>::infinity();
        if (!m.scene) {
          double tp = 0;
          if (m.hit_plane(o, d, &tp) >= 0) t = float(tp);
        } else {
          RTCRayHit rh = primary_ray(o, d);
          rtcIntersect1(m.scene, &ctx, &rh);
          if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) t = rh.ray.tfar;
        }
        (*depth)[size_t(y) * w + x] = t;
      }
  });
  m.rays.fetch_add(uint64_t(w) * h, std::memory_order_relaxed);
}

lightfield::Image SynthRenderer::depth() const {
  const Impl& im = *impl_;
  const int w = im.camera.width, h = im.camera.height, spp = im.spp;
  lightfield::Image out(w, h, 1);
  const glm::dvec3 o = im.camera.center_rig();
  for (size_t p = 0; p < size_t(w) * h; ++p) {
    double sum = 0;
    int hits = 0;
    for (int s = 0; s < spp; ++s) {
      const size_t i = p * spp + s;
      if (im.material[i] < 0) continue;
      sum += glm::length(glm::dvec3(im.position[i]) - o);
      ++hits;
    }
    out.pixels[p] = hits ? float(sum / hits) : 0.0f;
  }
  return out;
}

Status synth_package(const Scene& scene, const CapturePlan& plan,
                     const std::filesystem::path& destination, const SynthOptions& options) {
  const std::string dest = destination.string();
  try {
    if (!plan.positions.empty() && !plan.directions.empty())
      return make_error(dest, "", "the capture plan has both positions and directions");
    const bool directional = plan.directional();
    const std::vector<glm::dvec3>& coords = directional ? plan.directions : plan.positions;
    if (coords.empty()) return make_error(dest, "", "the capture plan has no lights");
    if (coords.size() > size_t(kMaxLights)) {
      return make_error(dest, "",
                        "the capture plan has more than " + std::to_string(kMaxLights) + " lights");
    }
    for (size_t i = 0; i < coords.size(); ++i) {
      const double len = glm::length(coords[i]);
      if (!finite(coords[i]) || (directional && !(len > 0.0 && std::isfinite(len)))) {
        return make_error(dest, "",
                          std::string("plan ") + (directional ? "direction " : "position ") +
                              std::to_string(i) + " is not finite" +
                              (directional ? " or is zero" : ""));
      }
    }
    auto renderer = SynthRenderer::create(scene);
    if (!renderer) return renderer.error();

    const int n = int(coords.size());
    lightfield::Manifest manifest;
    manifest.domain = lightfield::LightDomain{};
    manifest.domain.object_center = scene.object_center;
    if (directional) {
      manifest.domain.kind = lightfield::DomainKind::kDirectional;
    } else {
      manifest.domain.kind = lightfield::DomainKind::kPlanar;
      // The light plane Z = const through the plan's lights (a plan made with --z stands there).
      double mean_z = 0.0;
      for (const auto& p : plan.positions) mean_z += p.z / double(n);
      manifest.domain.origin = {0.0, 0.0, mean_z};
    }
    manifest.camera = scene.camera;
    manifest.capture_plan = plan.source;
    manifest.capture_device = "vlight capture synth";
    manifest.capture_created = utc_now_iso8601();
    manifest.provenance["scene"] = scene_label(scene);
    manifest.provenance["renderer"] =
        std::string("Embree " RTC_VERSION_STRING
                    " direct light, hard shadows, Lambert + "
                    "Blinn-Phong") +
        (directional ? ", distant lights (irradiance of light_intensity at 1 m)" : "");
    manifest.provenance["samples_per_pixel"] = std::to_string(scene.samples_per_pixel);
    manifest.lights.resize(size_t(n));
    for (int i = 0; i < n; ++i) {
      lightfield::LightSample& s = manifest.lights[size_t(i)];
      s.id = i;
      if (directional)
        s.direction = glm::normalize(coords[size_t(i)]);
      else
        s.position = coords[size_t(i)];
      s.intensity = glm::dvec3(1.0);
    }
    auto writer = lightfield::PackageWriter::begin(destination, std::move(manifest));
    if (!writer) return writer.error();

    const lightfield::Camera& cam = renderer->camera();
    std::vector<double> sum(size_t(cam.width) * cam.height * 3, 0.0);
    Progress progress("synth " + destination.filename().string(), n, options.progress);
    for (int i = 0; i < n; ++i) {
      lightfield::Image image;
      if (directional) {
        image = renderer->render_distant(coords[size_t(i)], glm::dvec3(1.0));
      } else {
        lightfield::VirtualLight light;
        light.position = coords[size_t(i)];
        const glm::dvec3 aim = scene.object_center - light.position;
        light.direction = glm::length(aim) > 0.0 ? glm::normalize(aim) : glm::dvec3(0, 0, 1);
        light.intensity = glm::dvec3(1.0);
        image = renderer->render(light);
      }
      Status st = writer->add_image(i, image);
      if (!st) return st;
      for (size_t k = 0; k < sum.size(); ++k) sum[k] += image.pixels[k];
      if (options.on_image) options.on_image(i, n);
      progress.advance();
    }
    lightfield::Image ambient(cam.width, cam.height, 3);
    for (size_t k = 0; k < sum.size(); ++k) ambient.pixels[k] = float(sum[k] / n);
    Status st = writer->set_ambient(ambient);
    if (!st) return st;
    st = writer->set_depth(renderer->depth());
    if (!st) return st;
    st = writer->commit();
    progress.finish();
    return st;
  } catch (const std::exception& e) {
    return make_error(dest, "", std::string("synthesis aborted: ") + e.what());
  } catch (...) {
    return make_error(dest, "", "synthesis aborted");
  }
}

}  // namespace vlight::capture
