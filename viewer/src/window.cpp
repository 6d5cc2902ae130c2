#include "vlight/viewer/window.h"

// libepoxy loads OpenGL; GLFW must not include a GL header of its own.
#include <epoxy/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "frame_frag_glsl.h"
#include "frame_vert_glsl.h"
#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/display.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/viewer/osc.h"

namespace vlight::viewer {
namespace lf = vlight::lightfield;

namespace {

thread_local std::string g_glfw_error;  // this thread's last GLFW error, for one-line messages
void on_glfw_error(int, const char* what) { g_glfw_error = what ? what : "unknown GLFW error"; }

constexpr size_t kMaxTimedFrames = 1 << 17;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

Expected<GLuint> compile(GLenum type, const char* source, const char* name) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024] = {};
    glGetShaderInfoLog(s, sizeof(log), nullptr, log);
    glDeleteShader(s);
    std::string l = log;
    if (auto nl = l.find('\n'); nl != std::string::npos) l.resize(nl);
    return Error{std::string(name) + ": " + l};
  }
  return s;
}

}  // namespace

struct Viewer::Impl {
  ViewerOptions options;
  std::unique_ptr<ViewerSession> session;
  lf::DisplayTransform display;
  GLFWwindow* window = nullptr;
  bool imgui = false;
  GLuint program = 0, vao = 0, texture = 0;
  GLint rect_uniform = -1;
  int tex_w = 0, tex_h = 0;
  std::vector<uint8_t> rgba;
  FrameTimes times;
  std::chrono::steady_clock::time_point started;
  bool overlay = true;
  bool left_down = false, right_down = false;
  bool pointer_known = false;  // the first report after the pointer enters is not a move
  bool input = true;           // events since the last drawn frame: draw again
  std::chrono::steady_clock::time_point last_draw;
  double last_x = 0, last_y = 0;
  float image_rect[4] = {0, 0, 1, 1};  // where the frame is drawn, window pixels x0, y0, x1, y1
  int zoom = 1;                        // whole-number magnification, 0 when minified
  bool filter_set = false;
  GLint max_texture = 0;  // GL_MAX_TEXTURE_SIZE
  uint64_t frames_drawn = 0;
  std::string gl_renderer, gl_version;

  explicit Impl(lf::DisplayTransform d) : display(std::move(d)) {}

  ~Impl() {
    session.reset();  // its threads may wake the window: stop them before GLFW goes
    if (window) {
      glfwMakeContextCurrent(window);
      if (imgui) {
        ImGui_ImplOpenGL3_Shutdown();
        ImGui_ImplGlfw_Shutdown();
        ImGui::DestroyContext();
      }
      if (texture) glDeleteTextures(1, &texture);
      if (vao) glDeleteVertexArrays(1, &vao);
      if (program) glDeleteProgram(program);
      glfwDestroyWindow(window);
    }
    glfwTerminate();
  }

  static Impl& of(GLFWwindow* w) { return *static_cast<Impl*>(glfwGetWindowUserPointer(w)); }
  bool ui_wants_mouse() const { return imgui && overlay && ImGui::GetIO().WantCaptureMouse; }
  bool ui_wants_keys() const { return imgui && overlay && ImGui::GetIO().WantCaptureKeyboard; }

  // Window pixels to the frame's pixels (the controller's viewport is the frame's size).
  glm::dvec2 to_image(double x, double y) const {
    // Cursor positions are in screen coordinates, the frame's rectangle in framebuffer pixels.
    int ww = 1, wh = 1, fw = 1, fh = 1;
    glfwGetWindowSize(window, &ww, &wh);
    glfwGetFramebufferSize(window, &fw, &fh);
    x *= double(fw) / std::max(ww, 1);
    y *= double(fh) / std::max(wh, 1);
    const lf::Camera& c = session->view_camera();
    const double w = std::max(1.0f, image_rect[2] - image_rect[0]);
    const double h = std::max(1.0f, image_rect[3] - image_rect[1]);
    double fx = (x - image_rect[0]) / w, fy = (y - image_rect[1]) / h;
    if (session->report().layers)  // any panel
      fx = std::fmod(std::clamp(fx, 0.0, 0.999999) * 5.0, 1.0);
    return {fx * c.width, fy * c.height};
  }

  void install_callbacks() {
    glfwSetWindowUserPointer(window, this);
    // The pointer moves the light; GLFW also reports where it is when the window opens under
    // it or it enters, which is not a move. With a tracker, the mouse takes the light only
    // while a button is held (a hand brushing the mouse does not steal it).
    glfwSetCursorEnterCallback(window, [](GLFWwindow* w, int) {
      Impl& im = of(w);
      im.pointer_known = false;
      im.input = true;
    });
    glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
      Impl& im = of(w);
      im.input = true;
      const bool moved = im.pointer_known && (x != im.last_x || y != im.last_y);
      const double dx = x - im.last_x, dy = y - im.last_y;
      im.pointer_known = true;
      im.last_x = x;
      im.last_y = y;
      if (!moved || im.ui_wants_mouse()) return;
      const bool tracker = im.options.osc_port >= 0;
      if (im.right_down) {
        im.session->controller().right_drag(dx, dy);
      } else if (!tracker || im.left_down) {
        const glm::dvec2 p = im.to_image(x, y);
        im.session->controller().mouse_move(p.x, p.y);
      } else {
        return;
      }
      im.session->stop_path();
    });
    glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int button, int action, int) {
      Impl& im = of(w);
      im.input = true;
      const bool down = action == GLFW_PRESS && !im.ui_wants_mouse();
      if (button == GLFW_MOUSE_BUTTON_RIGHT) im.right_down = down;
      if (button == GLFW_MOUSE_BUTTON_LEFT) im.left_down = down;
    });
    glfwSetWindowRefreshCallback(window, [](GLFWwindow* w) { of(w).input = true; });
    glfwSetFramebufferSizeCallback(window, [](GLFWwindow* w, int, int) { of(w).input = true; });
    glfwSetScrollCallback(window, [](GLFWwindow* w, double, double dy) {
      Impl& im = of(w);
      im.input = true;
      if (im.ui_wants_mouse()) return;
      im.session->controller().scroll(dy);
      im.session->stop_path();
    });
    glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int, int action, int mods) {
      Impl& im = of(w);
      im.input = true;
      if (action == GLFW_RELEASE || im.ui_wants_keys()) return;
      FlashlightController& c = im.session->controller();
      switch (key) {
        case GLFW_KEY_ESCAPE:
        case GLFW_KEY_Q:
          glfwSetWindowShouldClose(w, GLFW_TRUE);
          break;
        case GLFW_KEY_R:
          c.key(Key::kReset);
          im.session->stop_path();
          break;
        case GLFW_KEY_TAB:
          c.key(mods & GLFW_MOD_SHIFT ? Key::kPreviousMethod : Key::kNextMethod);
          break;
        case GLFW_KEY_M:
          c.key(Key::kNextMethod);
          break;
        case GLFW_KEY_N:
          c.key(Key::kPreviousMethod);
          break;
        case GLFW_KEY_RIGHT_BRACKET:
          c.key(Key::kConeWider);
          break;
        case GLFW_KEY_LEFT_BRACKET:
          c.key(Key::kConeNarrower);
          break;
        case GLFW_KEY_C:
          c.key(Key::kConeToggle);
          break;
        case GLFW_KEY_EQUAL:
        case GLFW_KEY_KP_ADD:
          c.key(Key::kAmbientUp);
          break;
        case GLFW_KEY_MINUS:
        case GLFW_KEY_KP_SUBTRACT:
          c.key(Key::kAmbientDown);
          break;
        case GLFW_KEY_L:
          c.key(Key::kLayers);
          break;
        case GLFW_KEY_H:
          im.overlay = !im.overlay;
          break;
        case GLFW_KEY_SPACE:
          im.session->stop_path();
          break;
        default:
          if (key >= GLFW_KEY_1 && key <= GLFW_KEY_9 && key - GLFW_KEY_1 < int(c.methods().size()))
            c.set_method(key - GLFW_KEY_1);
      }
    });
  }

  Status init_gl() {
    gl_renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    gl_version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    auto vs = compile(GL_VERTEX_SHADER, kFrameVertGlsl, "frame.vert.glsl");
    if (!vs) return vs.error();
    auto fs = compile(GL_FRAGMENT_SHADER, kFrameFragGlsl, "frame.frag.glsl");
    if (!fs) return fs.error();
    program = glCreateProgram();
    glAttachShader(program, *vs);
    glAttachShader(program, *fs);
    glLinkProgram(program);
    glDeleteShader(*vs);
    glDeleteShader(*fs);
    GLint ok = 0;
    glGetProgramiv(program, GL_LINK_STATUS, &ok);
    if (!ok) return Error{"frame shaders: do not link"};
    rect_uniform = glGetUniformLocation(program, "u_rect");
    glGetIntegerv(GL_MAX_TEXTURE_SIZE, &max_texture);
    glGenVertexArrays(1, &vao);
    glGenTextures(1, &texture);
    glBindTexture(GL_TEXTURE_2D, texture);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    return {};
  }

  void upload(const lf::Image& frame) {
    rgba.resize(size_t(frame.width) * frame.height * 4);
    display.to_rgba8(frame, rgba.data());
    int fw = frame.width, fh = frame.height;
    // A frame past the GPU's texture size (a wide layers view) is shown at 1/f of its size.
    const int f = max_texture > 0 ? std::max((fw + max_texture - 1) / max_texture,
                                             (fh + max_texture - 1) / max_texture)
                                  : 1;
    if (f > 1) {
      const int w = fw / f, h = fh / f;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          std::memcpy(&rgba[(size_t(y) * w + x) * 4],
                      &rgba[(size_t(y) * f * fw + size_t(x) * f) * 4], 4);
      fw = w;
      fh = h;
    }
    glBindTexture(GL_TEXTURE_2D, texture);
    if (fw != tex_w || fh != tex_h) {
      tex_w = fw;
      tex_h = fh;
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, tex_w, tex_h, 0, GL_RGBA, GL_UNSIGNED_BYTE,
                   rgba.data());
    } else {
      glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, tex_w, tex_h, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
    }
  }

  // The frame, letterboxed into the window at its aspect ratio: 1:1 when the window fits it.
  void draw_frame(int fb_w, int fb_h) {
    glViewport(0, 0, fb_w, fb_h);
    glClearColor(0.05f, 0.05f, 0.06f, 1.0f);
    if (tex_w == 0) {
      glClear(GL_COLOR_BUFFER_BIT);
      return;
    }
    // Whole-number magnification with nearest texels (each frame pixel an s x s block, so the
    // screenshot reads the frame back exactly); smooth minification when the window is smaller.
    double s = std::min(double(fb_w) / tex_w, double(fb_h) / tex_h);
    s = s >= 1.0 ? std::floor(s) : s;
    const int new_zoom = s >= 1.0 ? int(s) : 0;
    if (new_zoom != zoom || !filter_set) {
      const GLint filter = new_zoom ? GL_NEAREST : GL_LINEAR;
      glBindTexture(GL_TEXTURE_2D, texture);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, filter);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, filter);
      zoom = new_zoom;
      filter_set = true;
    }
    const int w = int(std::lround(tex_w * s)), h = int(std::lround(tex_h * s));
    const int x0 = (fb_w - w) / 2, y0 = (fb_h - h) / 2;        // window pixels, top-left origin
    if (w != fb_w || h != fb_h) glClear(GL_COLOR_BUFFER_BIT);  // (the frame covers the rest)
    image_rect[0] = float(x0);
    image_rect[1] = float(y0);
    image_rect[2] = float(x0 + w);
    image_rect[3] = float(y0 + h);
    auto ndc_x = [&](int x) { return 2.0f * x / fb_w - 1.0f; };
    auto ndc_y = [&](int y) { return 1.0f - 2.0f * y / fb_h; };
    glUseProgram(program);
    glUniform4f(rect_uniform, ndc_x(x0), ndc_y(y0 + h), ndc_x(x0 + w), ndc_y(y0));
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, texture);
    glBindVertexArray(vao);
    glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
    glBindVertexArray(0);
  }

  void draw_overlay();

  // Reads back window pixels (x0, y0, w, h; top-left origin) as RGB PNG, one pixel of each
  // `step` x `step` block (the frame's own pixels when it is drawn magnified).
  Status read_back(const std::filesystem::path& file, int x0, int y0, int w, int h, int fb_h,
                   int step = 1) {
    std::vector<uint8_t> px(size_t(w) * h * 4);
    glFinish();
    glReadPixels(x0, fb_h - y0 - h, w, h, GL_RGBA, GL_UNSIGNED_BYTE, px.data());
    const int ow = w / step, oh = h / step;
    std::vector<uint8_t> rgb(size_t(ow) * oh * 3);
    for (int y = 0; y < oh; ++y)
      for (int x = 0; x < ow; ++x)
        for (int c = 0; c < 3; ++c)
          rgb[(size_t(y) * ow + x) * 3 + c] = px[(size_t(h - 1 - y * step) * w + x * step) * 4 + c];
    return lf::write_png8(file, ow, oh, 3, rgb);
  }
};

void Viewer::Impl::draw_overlay() {
  const FrameReport& r = session->report();
  ImGui::SetNextWindowPos(ImVec2(8, 8), ImGuiCond_FirstUseEver);
  ImGui::SetNextWindowBgAlpha(0.72f);
  ImGui::Begin("vlight", nullptr, ImGuiWindowFlags_AlwaysAutoResize);
  ImGui::Text("%.0f fps   render %.2f ms", ImGui::GetIO().Framerate, r.render_ms);
  ImGui::Text("method  %s  (%d/%zu)", r.method.c_str(), session->controller().state().method + 1,
              session->controller().methods().size());
  if (!r.preparing.empty())
    ImGui::TextColored(ImVec4(1, 0.8f, 0.3f, 1), "fitting %s ...", r.preparing.c_str());
  if (!r.method_error.empty())
    ImGui::TextColored(ImVec4(1, 0.4f, 0.4f, 1), "%s", r.method_error.c_str());
  const auto& L = r.light;
  ImGui::Text("light   %s", r.pose_source.c_str());
  ImGui::Text("  pos   %+.3f %+.3f %+.3f m", L.position.x, L.position.y, L.position.z);
  ImGui::Text("  dir   %+.3f %+.3f %+.3f", L.direction.x, L.direction.y, L.direction.z);
  if (L.cone_half_angle_deg)
    ImGui::Text("  cone  %.1f deg", *L.cone_half_angle_deg);
  else
    ImGui::Text("  cone  off (omnidirectional)");
  ImGui::Text("ambient t  %.2f%s", r.ambient_t,
              r.info.ambient_pending ? "  (ambient view loading)" : "");
  const lf::QueryStatus st = r.info.query.status;
  const ImVec4 st_color = st == lf::QueryStatus::kOk ? ImVec4(0.5f, 1, 0.5f, 1)
                          : r.info.query.lit         ? ImVec4(1, 0.8f, 0.3f, 1)
                                                     : ImVec4(1, 0.4f, 0.4f, 1);
  if (session->grid())
    ImGui::TextColored(st_color, "query   %s%s", lf::to_string(st),
                       r.info.query.lit ? "" : " (ambient only)");
  if (!session->grid()) {  // rv / vr: the object and the shadow instead of lights and images
    ImGui::Text("object  %+.3f %+.3f %+.3f m", r.object_position.x, r.object_position.y,
                r.object_position.z);
    ImGui::Text("  turn  %+.1f %+.1f %+.1f deg", r.object_rotation_deg.x, r.object_rotation_deg.y,
                r.object_rotation_deg.z);
    ImGui::Text("%s %.1f%%", r.method == "vr" ? "frame dark" : "in shadow ",
                100.0 * r.shadow_fraction);
    if (r.method == "rv filmed") {
      const bool bright = r.dark_fraction <= 0.5;
      ImGui::TextColored(bright ? ImVec4(0.5f, 1, 0.5f, 1) : ImVec4(1, 0.4f, 0.4f, 1),
                         "filmed dark %.1f%%%s", 100.0 * r.dark_fraction,
                         bright ? "" : "  (bright-screen assumption fails)");
    }
    if (r.osc_port >= 0)
      ImGui::Text("OSC :%d  %llu good, %llu malformed", r.osc_port, (unsigned long long)r.osc_good,
                  (unsigned long long)r.osc_malformed);
    ImGui::End();
    return;
  }
  const lf::LightGrid& grid = *session->grid();
  if (r.info.weights.count > 0 && ImGui::BeginTable("weights", 2, ImGuiTableFlags_SizingFixedFit)) {
    for (int i = 0; i < r.info.weights.count; ++i) {
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      ImGui::Text("light %d", r.light_ids[i]);
      ImGui::TableNextColumn();
      ImGui::Text("%.3f", r.info.weights.items[i].weight);
    }
    ImGui::EndTable();
  }
  if (r.info.weights.fell_back) ImGui::Text("(delaunay degenerate here: knn fallback)");
  ImGui::Text("images  %d / %d loaded", r.loaded, r.total);
  if (!r.info.stand_ins.empty()) {
    int none = 0;
    for (const auto& s : r.info.stand_ins) none += s.stand_in < 0;
    ImGui::TextColored(ImVec4(1, 0.8f, 0.3f, 1), "%zu not loaded yet: nearest loaded stand in%s",
                       r.info.stand_ins.size(), none ? " (some left out)" : "");
  }
  if (!r.load_error.empty())
    ImGui::TextColored(ImVec4(1, 0.4f, 0.4f, 1), "%s", r.load_error.c_str());
  if (r.osc_port >= 0)
    ImGui::Text("OSC :%d  %llu good, %llu malformed", r.osc_port, (unsigned long long)r.osc_good,
                (unsigned long long)r.osc_malformed);

  // The light grid map: every light (filled once loaded), the weighted ones in orange sized by
  // weight, the hull, and the query point.
  const float side = 200.0f;
  ImVec2 origin = ImGui::GetCursorScreenPos();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  dl->AddRectFilled(origin, ImVec2(origin.x + side, origin.y + side), IM_COL32(20, 20, 24, 255));
  glm::dvec2 lo(1e30), hi(-1e30);
  for (int i = 0; i < grid.size(); ++i) {
    lo = glm::min(lo, grid.layout_coord(i));
    hi = glm::max(hi, grid.layout_coord(i));
  }
  const glm::dvec2 q = r.info.query.layout_point;
  if (r.info.query.lit) lo = glm::min(lo, q), hi = glm::max(hi, q);
  const double span = std::max({hi.x - lo.x, hi.y - lo.y, 1e-9});
  auto to_map = [&](glm::dvec2 p) {
    const glm::dvec2 c = (p - 0.5 * (lo + hi)) / span;
    return ImVec2(origin.x + side * float(0.5 + 0.9 * c.x),
                  origin.y + side * float(0.5 + 0.9 * c.y));
  };
  const auto& hull = grid.hull();
  for (size_t i = 0; i < hull.size(); ++i)
    dl->AddLine(to_map(hull[i]), to_map(hull[(i + 1) % hull.size()]), IM_COL32(90, 90, 110, 255));
  for (int i = 0; i < grid.size(); ++i) {
    const ImVec2 p = to_map(grid.layout_coord(i));
    // Hollow while its image is still loading.
    if (session->is_loaded(i))
      dl->AddCircleFilled(p, 2.0f, IM_COL32(170, 170, 190, 255));
    else
      dl->AddCircle(p, 2.0f, IM_COL32(170, 170, 190, 255));
  }
  for (const lf::Weight& w : r.info.weights)
    dl->AddCircleFilled(to_map(grid.layout_coord(w.sample)),
                        2.5f + 5.0f * float(std::sqrt(std::abs(w.weight))),  // kernel: signed
                        IM_COL32(255, 150, 40, 230));
  if (r.info.query.lit) {
    const ImVec2 p = to_map(q);
    dl->AddLine(ImVec2(p.x - 6, p.y), ImVec2(p.x + 6, p.y), IM_COL32(255, 60, 60, 255), 2.0f);
    dl->AddLine(ImVec2(p.x, p.y - 6), ImVec2(p.x, p.y + 6), IM_COL32(255, 60, 60, 255), 2.0f);
  }
  ImGui::Dummy(ImVec2(side, side));
  if (ImGui::CollapsingHeader("controls")) {
    ImGui::TextUnformatted(
        "move mouse   light on the light plane\n"
        "scroll       distance from the plane\n"
        "right-drag   turn the beam\n"
        "R            reset\n"
        "Tab / M, N   next / previous method; 1-9 pick one\n"
        "[ ]          narrower / wider cone;  C cone on/off\n"
        "- =          ambient t down / up\n"
        "L            layers view (S M K A I)\n"
        "Space        stop the path;  H overlay;  Q / Esc quit");
  }
  ImGui::End();
}

Viewer::Viewer() = default;
Viewer::~Viewer() = default;

Expected<std::unique_ptr<Viewer>> Viewer::open(const ViewerOptions& options) {
  if (Status s = options.check(); !s) return s.error();
  // The display first: without one, nothing else is worth loading.
  glfwSetErrorCallback(on_glfw_error);
  if (!glfwInit()) {
    const char* display = std::getenv("DISPLAY");
    return Error{
        std::string("no display (") +
        (display && *display ? std::string("DISPLAY=") + display + ": " : "DISPLAY is not set: ") +
        g_glfw_error + "); vlight view needs a window, vlight render writes frames without one"};
  }
  auto display = lf::DisplayTransform::create();
  if (!display) {
    glfwTerminate();
    return display.error();
  }
  std::unique_ptr<Viewer> v(new Viewer());
  v->impl_ = std::make_unique<Impl>(std::move(*display));
  Impl& im = *v->impl_;
  im.options = options;
  im.overlay = options.overlay;
  auto session = ViewerSession::open(options);
  if (!session) return session.error();
  im.session = std::move(*session);

  const lf::Camera& cam = im.session->view_camera();
  // The frame at a whole-number magnification that leaves room for the overlay (about
  // 960 x 720 for a small frame), within the screen.
  int w = options.layers ? 5 * cam.width : cam.width, h = cam.height;
  int mw = 0, mh = 0;
  if (GLFWmonitor* mon = glfwGetPrimaryMonitor()) {
    int mx = 0, my = 0;
    glfwGetMonitorWorkarea(mon, &mx, &my, &mw, &mh);
  }
  if (mw <= 0 || mh <= 0) mw = 1920, mh = 1080;
  const int zoom = std::max(1, std::min(std::min(960 / w, 720 / h), std::min(mw / w, mh / h)));
  // At least 800 x 600 (the frame centred in it) so that the overlay has room.
  w = std::max(w * zoom, std::min(800, mw));
  h = std::max(h * zoom, std::min(600, mh));
  const double fit = std::min({1.0, double(mw) / w, double(mh) / h});
  w = std::max(64, int(w * fit));
  h = std::max(64, int(h * fit));
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  const std::string title =
      "vlight view: " + (options.mode == "vv"
                             ? options.package.filename().string()
                             : options.mode + " " + options.model.filename().string());
  im.window = glfwCreateWindow(w, h, title.c_str(), nullptr, nullptr);
  if (!im.window) return Error{"cannot open an OpenGL 3.3 core window: " + g_glfw_error};
  glfwMakeContextCurrent(im.window);
  glfwSwapInterval(options.vsync ? 1 : 0);
  if (Status s = im.init_gl(); !s) return s.error();
  im.install_callbacks();  // before ImGui's, which call them in turn
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;  // nothing written into the current directory
  ImGui::StyleColorsDark();
  ImGui_ImplGlfw_InitForOpenGL(im.window, true);
  ImGui_ImplOpenGL3_Init("#version 330 core");
  im.imgui = true;
  im.session->set_wake([] { glfwPostEmptyEvent(); });
  im.started = std::chrono::steady_clock::now();
  return v;
}

Status Viewer::frame(const std::filesystem::path& screenshot) {
  Impl& im = *impl_;
  const auto t0 = std::chrono::steady_clock::now();
  glfwPollEvents();
  auto changed = im.session->step();
  if (!changed) return changed.error();
  const double step_ms = ms_since(t0);
  // An interactive window with nothing new waits for input, a tracker pose or an image (each
  // wakes it), redrawing a few times a second for the overlay's counters.
  const bool scripted = im.options.frames > 0 || !screenshot.empty();
  if (!*changed && !im.input && !scripted &&
      std::chrono::steady_clock::now() - im.last_draw < std::chrono::milliseconds(250)) {
    // A student's frame of a light now still: back soon, for the teacher's (session.h).
    glfwWaitEventsTimeout(im.session->report().stand_in_student ? 0.05 : 0.25);
    return {};
  }
  im.input = false;
  im.last_draw = std::chrono::steady_clock::now();
  const auto t1 = std::chrono::steady_clock::now();
  if (*changed) im.upload(im.session->frame());
  const double upload_ms = ms_since(t1);
  const auto t2 = std::chrono::steady_clock::now();
  int fb_w = 0, fb_h = 0;
  glfwGetFramebufferSize(im.window, &fb_w, &fb_h);
  im.draw_frame(fb_w, fb_h);
  Status shot;
  if (!screenshot.empty() && im.tex_w == 0)
    shot = Error{screenshot.string() + ": no frame to write (" +
                 (im.session->report().method_error.empty() ? std::string("nothing rendered yet")
                                                            : im.session->report().method_error) +
                 ")"};
  else if (!screenshot.empty() && !im.options.screenshot_overlay) {
    const int x0 = int(im.image_rect[0]), y0 = int(im.image_rect[1]);
    shot = im.read_back(screenshot, x0, y0, int(im.image_rect[2]) - x0, int(im.image_rect[3]) - y0,
                        fb_h, std::max(1, im.zoom));
  }
  if (im.overlay) {
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    im.draw_overlay();
    ImGui::Render();
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  }
  if (!screenshot.empty() && im.options.screenshot_overlay && im.tex_w > 0)
    shot = im.read_back(screenshot, 0, 0, fb_w, fb_h, fb_h);
  glfwSwapBuffers(im.window);
  const double draw_ms = ms_since(t2);
  ++im.frames_drawn;
  FrameTimes& t = im.times;
  if (t.total_ms.size() >= kMaxTimedFrames)  // a long session keeps its recent frames
    for (auto* v : {&t.total_ms, &t.step_ms, &t.upload_ms, &t.draw_ms})
      v->erase(v->begin(), v->begin() + v->size() / 2);
  t.total_ms.push_back(ms_since(t0));
  t.step_ms.push_back(step_ms);
  t.upload_ms.push_back(upload_ms);
  t.draw_ms.push_back(draw_ms);
  return shot;
}

bool Viewer::should_close() const { return glfwWindowShouldClose(impl_->window); }
ViewerSession& Viewer::session() { return *impl_->session; }
const FrameTimes& Viewer::times() const { return impl_->times; }

RunStats Viewer::stats() const {
  const Impl& im = *impl_;
  RunStats s;
  s.frames = int(im.frames_drawn);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - im.started).count();
  double sum = 0;
  for (double t : im.times.total_ms) sum += t;
  s.fps = sum > 0 ? 1000.0 * double(im.times.total_ms.size()) / sum : 0.0;
  s.median_frame_ms = median(im.times.total_ms);
  s.median_step_ms = median(im.times.step_ms);
  s.median_upload_ms = median(im.times.upload_ms);
  s.median_draw_ms = median(im.times.draw_ms);
  glfwGetFramebufferSize(im.window, &s.window_width, &s.window_height);
  s.gl_renderer = im.gl_renderer;
  s.gl_version = im.gl_version;
  s.last = im.session->report();
  return s;
}

namespace {
volatile std::sig_atomic_t g_interrupted = 0;  // Ctrl-C: close as the window's close button does
void on_interrupt(int) { g_interrupted = 1; }
}  // namespace

Expected<RunStats> run_viewer(const ViewerOptions& options) {
  auto v = Viewer::open(options);
  if (!v) return v.error();
  Viewer& viewer = **v;
  g_interrupted = 0;
  auto previous_int = std::signal(SIGINT, on_interrupt);
  auto previous_term = std::signal(SIGTERM, on_interrupt);
  struct Restore {
    decltype(previous_int) i, t;
    ~Restore() {
      std::signal(SIGINT, i);
      std::signal(SIGTERM, t);
    }
  } restore{previous_int, previous_term};
  if (options.osc_port >= 0)  // scripts and trackers wait for this line (port 0: the one picked)
    std::fprintf(stderr, "vlight view: listening for %s on %s:%d (OSC over UDP)\n", kOscLightPath,
                 options.osc_bind.c_str(), viewer.session().report().osc_port);
  Status failed;
  if (options.frames > 0) {
    for (int i = 0; i < options.frames && failed && !g_interrupted; ++i) {
      const bool last = i + 1 == options.frames;
      if (last) viewer.session().wait_ready();
      failed = viewer.frame(last ? options.screenshot : std::filesystem::path{});
    }
  } else {
    while (failed && !viewer.should_close() && !g_interrupted) failed = viewer.frame();
  }
  // The recording keeps what was shown, also when a frame failed or the run was interrupted.
  Status recorded = viewer.session().finish();
  if (!failed) return failed.error();
  if (!recorded) return recorded.error();
  const FrameReport& last = viewer.session().report();
  if (last.rendered == 0)  // e.g. the only method cannot be built for this package
    return Error{last.method_error.empty() ? "no frame was rendered" : last.method_error};
  return viewer.stats();
}

}  // namespace vlight::viewer
