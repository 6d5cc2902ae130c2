// relight PKG OUT.exr [X Y Z]: the package relit by a flashlight at (X, Y, Z) with a 30-degree
// cone.
#include <cstdio>
#include <cstdlib>

#include "vlight/lightfield/display.h"
#include "vlight/lightfield/relighter.h"

int main(int argc, char** argv) {
  using namespace vlight::lightfield;
  if (argc != 3 && argc != 6)
    return std::fprintf(stderr, "usage: relight PKG OUT.exr [X Y Z]\n"), 2;
  auto package = Package::open(argv[1]);
  if (!package) return std::fprintf(stderr, "relight: %s\n", package.message().c_str()), 1;
  RelightOptions options;  // delaunay, the default method; t = 0.25 as vlight render
  options.ambient_t = kDefaultAmbientT;
  auto relighter = Relighter::create(*package, options);
  if (!relighter) return std::fprintf(stderr, "relight: %s\n", relighter.message().c_str()), 1;
  VirtualLight light;
  if (argc == 6) light.position = {std::atof(argv[3]), std::atof(argv[4]), std::atof(argv[5])};
  light.direction = package->manifest().domain.object_center - light.position;
  light.cone_half_angle_deg = 30.0;
  Image frame;
  auto info = relighter->render(light, &frame);
  if (!info) return std::fprintf(stderr, "relight: %s\n", info.message().c_str()), 1;
  if (auto s = write_image(argv[2], frame); !s)
    return std::fprintf(stderr, "relight: %s\n", s.message().c_str()), 1;
  std::printf("wrote %s (%s, %d lights)\n", argv[2], to_string(info->query.status),
              info->weights.count);
}
