// Video files and camera devices through OpenCV's VideoCapture, in a module of their own
// (libvlight-video.so, modes/video): only RV non-rigid with a video or a camera loads
// opencv_videoio's ~240 shared libraries (issue 14). Internal to modes.
#pragma once

#include <string>
#include <vector>

namespace vlight::modes::detail {

struct VideoIO {
  int version;  // kVideoIOVersion
  // A video file (device < 0) or camera `device`: a handle, or null with *error the exception's
  // message (empty: OpenCV could not open it).
  void* (*open)(const std::string& file, int device, std::string* error);
  // The next frame as RGB in 0..1 (8- or 16-bit sources scaled): 1 a frame, 0 the end, -1 an
  // error in *error.
  int (*read)(void* handle, std::vector<float>* rgb, int* width, int* height, std::string* error);
  void (*close)(void* handle);
};
inline constexpr int kVideoIOVersion = 1;

}  // namespace vlight::modes::detail

extern "C" const vlight::modes::detail::VideoIO* vlight_video_io();
