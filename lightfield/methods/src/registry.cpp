#include <cstdlib>

#include "frame_producer.h"

namespace vlight::lightfield {
namespace {

constexpr const MethodEntry* kRegistry[] = {
#define VLIGHT_METHOD(entry) &methods::entry,
#include "methods.def"
#undef VLIGHT_METHOD
};

std::string display_name(const MethodEntry& e) {
  std::string n(e.name);
  if (!e.parameter.empty()) n.append(":").append(e.parameter);
  return n;
}

}  // namespace

std::span<const MethodEntry* const> method_registry() { return kRegistry; }

const MethodEntry* find_method(std::string_view name) {
  for (const MethodEntry* e : kRegistry)
    if (e->name == name) return e;
  return nullptr;
}

MethodSpec::MethodSpec()
    : entry(find_method(kDefaultMethod)), parameter(entry->default_parameter) {}

std::string MethodSpec::name() const {
  std::string n(entry->name);
  // An entry whose default parameter is 0 (kernel: every image) is named without it.
  if (!entry->parameter.empty() && !(parameter == 0 && entry->default_parameter == 0))
    n.append(":").append(std::to_string(parameter));  // append: GCC 12's false -Wrestrict
  if (space) n.append("@").append(to_string(*space));
  return n;
}

static Expected<MethodSpec> parse_method_name(const std::string& text);

Expected<MethodSpec> parse_method(const std::string& full) {
  const size_t at = full.find('@');
  std::optional<FitSpace> space;
  if (at != std::string::npos) {
    auto s = parse_fit_space(full.substr(at + 1));
    if (!s) return Error{"method '" + full + "': " + s.message()};
    space = *s;
  }
  const std::string text = full.substr(0, at);
  auto m = parse_method_name(text);
  if (!m) return Error{m.message()};
  m->space = space;
  if (space == FitSpace::kDisplay && !m->traits().display_space)
    return Error{"method '" + full + "': " + std::string(m->entry->name) +
                 " blends scene-linear values only"};
  return m;
}

static Expected<MethodSpec> parse_method_name(const std::string& text) {
  const size_t colon = text.find(':');
  const std::string base = text.substr(0, colon);
  const MethodEntry* e = find_method(base);
  if (!e) return Error{"method '" + text + "': unknown (use " + method_name_list() + ")"};
  MethodSpec m;
  m.entry = e;
  m.parameter = e->default_parameter;
  if (colon == std::string::npos) return m;
  const std::string range =
      std::to_string(e->min_parameter) + ".." + std::to_string(e->max_parameter);
  if (e->parameter.empty()) return Error{"method '" + text + "': " + base + " takes no parameter"};
  const std::string num = text.substr(colon + 1);
  char* end = nullptr;
  const long p = std::strtol(num.c_str(), &end, 10);
  if (num.empty() || *end != '\0' || p < e->min_parameter || p > e->max_parameter)
    return Error{"method '" + text + "': " + std::string(e->parameter) + " must be an integer in " +
                 range};
  m.parameter = int(p);
  return m;
}

std::vector<std::string> default_method_names(DomainKind domain) {
  std::vector<std::string> names;
  for (const MethodEntry* e : kRegistry) {
    MethodSpec m;
    m.entry = e;
    m.parameter = e->default_parameter;
    if (e->in_default_set && m.supports(domain)) names.push_back(m.name());
  }
  return names;
}

std::vector<std::string> default_method_names() {
  std::vector<std::string> names;
  for (const MethodEntry* e : kRegistry) {
    MethodSpec m;
    m.entry = e;
    m.parameter = e->default_parameter;
    if (e->in_default_set) names.push_back(m.name());
  }
  return names;
}

std::string methods_help() {
  size_t width = 0;
  for (const MethodEntry* e : kRegistry) width = std::max(width, display_name(*e).size());
  std::string out;
  for (const MethodEntry* e : kRegistry) {
    std::string n = display_name(*e);
    out += "  " + n + std::string(width - n.size() + 2, ' ') + std::string(e->description);
    if (!e->traits.directional) out += " [planar packages only]";
    if (!e->traits.planar) out += " [directional packages only]";
    if (e->name == kDefaultMethod) out += " (default)";
    out += "\n";
  }
  return out;
}

std::string method_name_list() {
  std::string out;
  for (size_t i = 0; i < std::size(kRegistry); ++i) {
    if (i) out += i + 1 == std::size(kRegistry) ? " or " : ", ";
    out += display_name(*kRegistry[i]);
  }
  return out;
}

std::unique_ptr<Interpolant> make_interpolant(const LightGrid& grid, const MethodSpec& spec) {
  return spec.entry->make_interpolant ? spec.entry->make_interpolant(grid, spec.parameter)
                                      : nullptr;
}

}  // namespace vlight::lightfield
