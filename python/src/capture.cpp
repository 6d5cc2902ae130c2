// Capture from Python: vlight.Plan and vlight.plan (capture/plan.h), vlight.synth (the synthetic
// capture: a package, or one ground-truth frame; capture/synth.h), vlight.ingest (real
// photographs; capture/ingest.h), and image files (lightfield/image.h).
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <thread>

#include "bindings.h"
#include "vlight/capture/ingest.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/capture/synth.h"
#include "vlight/lightfield/display.h"
#include "vlight/lightfield/package.h"

namespace vlight::python {
namespace fs = std::filesystem;
using namespace vlight::capture;
using lightfield::Image;

namespace {

py::array_t<double> points_array(const std::vector<glm::dvec3>& points) {
  py::array_t<double> a({py::ssize_t(points.size()), py::ssize_t(3)});
  auto v = a.mutable_unchecked<2>();
  for (size_t i = 0; i < points.size(); ++i)
    for (int k = 0; k < 3; ++k) v(py::ssize_t(i), k) = points[i][k];
  return a;
}

// The scene of `vlight capture synth`: 'sample' (None), 'dome' or a scene file; `size` a
// (width, height) or 'WxH'; `spp` samples per pixel.
Scene scene_argument(const py::object& scene, const py::object& size, const py::object& spp,
                     int64_t max_pixels) {
  Scene s = scene.is_none() ? sample_scene()
                            : value_or_raise(load_scene_or_embedded(
                                  cast_argument<fs::path>(scene, "scene").string()));
  if (!size.is_none()) {
    int w = 0, h = 0;
    if (py::isinstance<py::str>(size)) {
      const std::string text = cast_argument<std::string>(size, "size");
      char x = 0;
      if (std::sscanf(text.c_str(), "%d%c%d", &w, &x, &h) != 3 || x != 'x')
        raise_value("size", "expected (width, height) or 'WIDTHxHEIGHT', got '" + text + "'");
    } else {
      auto t = cast_argument<std::pair<int, int>>(size, "size");
      w = t.first, h = t.second;
    }
    if (w < 1 || h < 1 || w > vlight::kMaxImageDimension || h > vlight::kMaxImageDimension)
      raise_value("size", "each side in [1, " + std::to_string(vlight::kMaxImageDimension) + "]");
    if (int64_t(w) * h > max_pixels)
      raise_value("size", std::to_string(int64_t(w) * h) + " pixels, more than max_pixels (" +
                              std::to_string(max_pixels) + ")");
    s = resized(std::move(s), w, h);
  }
  if (const int64_t px = int64_t(s.camera.width) * s.camera.height; px > max_pixels)
    raise_error(scene_file_name(s) + ": camera: " + std::to_string(px) +
                " pixels, more than max_pixels (" + std::to_string(max_pixels) + ")");
  if (!spp.is_none()) {
    const int n = cast_argument<int>(spp, "spp");
    if (n < 1 || n > 64) raise_value("spp", "samples per pixel in [1, 64]");
    s.samples_per_pixel = n;
  }
  return s;
}

CapturePlan plan_argument(const py::object& plan) {
  if (py::isinstance<CapturePlan>(plan)) return cast_argument<CapturePlan>(plan, "plan");
  const fs::path file = cast_argument<fs::path>(plan, "plan");
  return value_or_raise(read_plan(file));
}

}  // namespace

void bind_capture(py::module_& m) {
  py::class_<CapturePlan>(m, "Plan",
                          "A capture plan: where the light stands for each photograph, in capture "
                          "order (positions: point lights; directions: an RTI dome).")
      .def_property_readonly(
          "positions", [](const CapturePlan& p) { return points_array(p.positions); },
          "Point lights (N, 3), metres, rig frame; empty for a directional plan.")
      .def_property_readonly(
          "directions", [](const CapturePlan& p) { return points_array(p.directions); },
          "Distant lights (N, 3), unit vectors object -> light; empty for a planar plan.")
      .def_property_readonly("directional", &CapturePlan::directional)
      .def_readonly("source", &CapturePlan::source, "What made the plan (a preset, a file).")
      .def("__len__", &CapturePlan::size)
      .def_property_readonly("travel_m", &travel_length_m,
                             "The light's travel from first to last, m (a dome: on 1 m).")
      .def(
          "save",
          [](const CapturePlan& p, const fs::path& file) {
            raise_if(lightfield::check_outside_packages(file, true));
            raise_if(write_plan(file, p));
          },
          py::arg("file"), "Writes the plan's JSON (vlight.plan format).")
      .def(
          "draw",
          [](const CapturePlan& p, const fs::path& png, int size_px) {
            raise_if(lightfield::check_outside_packages(png, true));
            Status st;
            {
              py::gil_scoped_release nogil;
              st = draw_plan(png, p, size_px);
            }
            raise_if(st);
          },
          py::arg("png"), py::arg("size_px") = 800, "Draws the plan to a PNG.")
      .def("__repr__", [](const CapturePlan& p) {
        return "<vlight.Plan " + p.source + ": " + std::to_string(p.size()) +
               (p.directional() ? " directions>" : " positions>");
      });

  m.def(
      "plan",
      [](const py::object& preset, const py::object& levels, double z, const py::object& file) {
        const int given = int(!preset.is_none()) + int(!levels.is_none()) + int(!file.is_none());
        if (given != 1) raise_value("plan", "give one of preset, levels or file");
        if (!file.is_none())
          return value_or_raise(read_plan(cast_argument<fs::path>(file, "file")));
        if (!preset.is_none()) {
          auto p = preset_plan(cast_argument<std::string>(preset, "preset"));
          if (!p) raise_value("preset", p.message());
          return std::move(*p);
        }
        if (!(std::abs(z) <= vlight::kMaxCoordinateM)) raise_value("z", "out of range");
        auto lv = parse_levels(cast_argument<std::string>(levels, "levels"));
        if (!lv) raise_value("levels", lv.message());
        return value_or_raise(make_grid_plan(*lv, z));
      },
      py::arg("preset") = py::none(), py::arg("levels") = py::none(), py::arg("z") = 0.0,
      py::arg("file") = py::none(),
      "A capture plan, as `vlight capture plan` makes it: preset 'naemura2002' (8x8 at 0.18 m + "
      "8x8 at 0.09 m), 'dome[:ELEVxCOUNT,...]' or 'dome-queries[:...]'; or levels "
      "'8x8@0.18,8x8@0.09' on the plane Z = z; or a plan file.");

  m.def(
      "synth",
      [](const py::object& output, const py::object& plan, const py::object& pos,
         const py::object& dir, const py::object& cone, double falloff, const py::object& scene,
         const py::object& size, const py::object& spp, int64_t max_pixels,
         const py::object& progress) -> py::object {
        if (max_pixels < 1 || max_pixels > vlight::kMaxImagePixels)
          raise_value("max_pixels", "out of range");
        if (plan.is_none() == pos.is_none())
          raise_value("plan", "give either plan (a package) or pos (one ground-truth frame)");
        Scene s = scene_argument(scene, size, spp, max_pixels);
        ProgressArgument bars(progress);
        if (!plan.is_none()) {
          if (output.is_none()) raise_value("output", "the package to write (NAME.vlight)");
          const fs::path destination = cast_argument<fs::path>(output, "output");
          CapturePlan p = plan_argument(plan);
          raise_if(lightfield::check_outside_packages(destination));
          SynthOptions o;
          o.progress = bars.on_stderr();
          Status st;
          {
            py::gil_scoped_release nogil;
            st = synth_package(s, p, destination, o);
          }
          bars.rethrow();
          raise_if(st);
          PackageHandle h;
          h.package = std::make_shared<lightfield::Package>(
              value_or_raise(lightfield::Package::open(destination)));
          h.package->set_cache_budget(lightfield::default_cache_budget());
          return py::cast(std::move(h));
        }
        lightfield::VirtualLight light;
        light.position = vec3_argument(pos, "pos");
        light.direction =
            dir.is_none() ? s.object_center - light.position : vec3_argument(dir, "dir");
        if (!(glm::length(light.direction) > 0)) raise_value("dir", "zero-length direction");
        if (!cone.is_none()) {
          const double c = cast_argument<double>(cone, "cone");
          if (!(c > 0 && c < 90)) raise_value("cone", "a half-angle in degrees, in (0, 90)");
          light.cone_half_angle_deg = c;
        }
        if (!(falloff >= 0 && falloff <= 1)) raise_value("falloff", "in [0, 1]");
        light.falloff = falloff;
        const fs::path file =
            output.is_none() ? fs::path() : cast_argument<fs::path>(output, "output");
        if (!file.empty() && file.extension() != ".exr" && file.extension() != ".png")
          raise_value("output", "'" + file.string() + "' must end in .exr or .png");
        if (!file.empty()) raise_if(lightfield::check_outside_packages(file, true));
        Image img;
        Status st;
        {
          py::gil_scoped_release nogil;
          auto renderer = SynthRenderer::create(s);
          if (renderer)
            img = renderer->render(light);
          else
            st = renderer.error();
          if (st && !file.empty()) st = lightfield::write_image(file, img);
        }
        raise_if(st);
        return to_numpy(std::move(img));
      },
      py::arg("output") = py::none(), py::arg("plan") = py::none(), py::arg("pos") = py::none(),
      py::arg("dir") = py::none(), py::arg("cone") = py::none(), py::arg("falloff") = 0.2,
      py::arg("scene") = py::none(), py::arg("size") = py::none(), py::arg("spp") = py::none(),
      py::arg("max_pixels") = int64_t{1} << 25, py::arg("progress") = py::none(),
      "The synthetic capture (Embree), as `vlight capture synth`:\n"
      "  synth(output, plan=...): one image per planned light into the package `output`; "
      "returns it opened (a vlight.Package).\n"
      "  synth(pos=..., dir=None, cone=None, falloff=0.2): one ground-truth frame for a virtual "
      "light, (H, W, 3) float32 (also written to `output` when given, .exr or .png).\n"
      "plan: a vlight.Plan or a plan file. scene: 'sample' (None), 'dome' or a scene file; "
      "size: (width, height) or 'WxH' (same field of view); spp: samples per pixel; "
      "max_pixels: the largest image made.");

  m.def(
      "ingest",
      [](const fs::path& folder, const fs::path& output, const py::object& plan,
         const py::object& lp, const py::object& csv, const std::string& colorspace,
         const py::object& ocio, const py::object& ambient, bool normalize_exposure,
         const py::object& crop, int max_size, bool skip_bad, const py::object& progress) {
        IngestOptions o;
        o.folder = folder;
        if (!plan.is_none()) o.plan = cast_argument<fs::path>(plan, "plan");
        if (!lp.is_none()) o.lp = cast_argument<fs::path>(lp, "lp");
        if (!csv.is_none()) o.csv = cast_argument<fs::path>(csv, "csv");
        o.colorspace = colorspace;
        if (!ocio.is_none()) o.ocio_config = cast_argument<fs::path>(ocio, "ocio");
        if (!ambient.is_none()) o.ambient = cast_argument<fs::path>(ambient, "ambient");
        o.normalize_exposure = normalize_exposure;
        if (!crop.is_none()) o.crop = cast_argument<std::array<int, 4>>(crop, "crop");
        if (max_size < 0 || max_size > vlight::kMaxImageDimension)
          raise_value("max_size", "in [0, " + std::to_string(vlight::kMaxImageDimension) + "]");
        o.max_size = max_size;
        o.skip_bad = skip_bad;
        if (Status s = o.check(); !s) {
          if (s.message().rfind(o.folder.string(), 0) == 0) raise_error(s.message());
          raise_value("options", s.message());
        }
        raise_if(lightfield::check_outside_packages(output));
        ProgressArgument bars(progress);
        o.progress = bars.on_stderr();
        // Ctrl-C stops after the photographs in hand, as on the command line (an ingest run again
        // reuses them): seen when a photograph is done on the calling thread, which takes part
        // in the conversion (Python handles signals on the main thread only).
        struct Interrupt {
          std::thread::id caller = std::this_thread::get_id();
          std::atomic<bool> stop{false};
          std::optional<py::error_already_set> error;
        };
        auto interrupt = std::make_shared<Interrupt>();
        o.on_image = [interrupt](int, int) {
          if (interrupt->stop) return false;
          if (std::this_thread::get_id() != interrupt->caller) return true;
          py::gil_scoped_acquire gil;
          if (PyErr_CheckSignals() == 0) return true;
          interrupt->error.emplace();  // takes the KeyboardInterrupt
          interrupt->stop = true;
          return false;
        };
        Expected<IngestReport> done = Error{};
        {
          py::gil_scoped_release nogil;
          done = ingest(o, output);
        }
        bars.rethrow();
        if (interrupt->error) throw *interrupt->error;
        const IngestReport r = value_or_raise(std::move(done));
        py::dict d;
        d["package"] = output.string();
        d["images"] = r.images;
        d["reused"] = r.reused;
        d["skipped"] = r.skipped;
        d["warnings"] = r.warnings;
        return d;
      },
      py::arg("folder"), py::arg("output"), py::arg("plan") = py::none(),
      py::arg("lp") = py::none(), py::arg("csv") = py::none(), py::arg("colorspace") = "srgb",
      py::arg("ocio") = py::none(), py::arg("ambient") = py::none(),
      py::arg("normalize_exposure") = false, py::arg("crop") = py::none(), py::arg("max_size") = 0,
      py::arg("skip_bad") = false, py::arg("progress") = py::none(),
      "Packages real photographs, as `vlight capture ingest`: the folder's images and where "
      "each light stood (one of plan: a vlight plan, photographs in file-name order; lp: an RTI "
      ".lp; csv: file,x,y,z rows). colorspace: 'srgb', 'linear' or an OCIO space (ocio: its "
      "config); ambient: a dark frame, subtracted; normalize_exposure: by EXIF; crop: (x, y, w, "
      "h); max_size: the longest side (0: keep); skip_bad: leave out bad photographs (reported). "
      "Returns {package, images, reused, skipped, warnings}.");

  m.def(
      "read_image",
      [](const fs::path& file) {
        Expected<Image> img = Error{};
        {
          py::gil_scoped_release nogil;
          img = lightfield::read_image(file);
        }
        return to_numpy(value_or_raise(std::move(img)));
      },
      py::arg("file"),
      "An image file as float32 (H, W, C): OpenEXR as stored (scene-linear), other formats as "
      "OpenImageIO reads them (display-encoded values, not converted).");
  m.def(
      "write_image",
      [](const fs::path& file, const py::object& image) {
        auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(image);
        if (!a || (a.ndim() != 2 && a.ndim() != 3) || a.size() == 0)
          raise_value("image", "a non-empty (H, W) or (H, W, C) array");
        raise_if(lightfield::check_outside_packages(file, true));
        Image img(int(a.shape(1)), int(a.shape(0)), a.ndim() == 3 ? int(a.shape(2)) : 1);
        std::copy(a.data(), a.data() + a.size(), img.pixels.begin());
        Status st;
        {
          py::gil_scoped_release nogil;
          st = lightfield::write_image(file, img);
        }
        raise_if(st);
      },
      py::arg("file"), py::arg("image"),
      "Writes a scene-linear image: .exr (half float, lossless) or .png (through the display "
      "transform), as vlight render writes its frames.");
}

}  // namespace vlight::python
