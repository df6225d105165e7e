// The header from C++17: a RAII wrapper, one frame, and error statuses.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "reflex.h"

namespace {

struct EngineDeleter {
  void operator()(reflex_engine *e) const { reflex_engine_free(e); }
};
using Engine = std::unique_ptr<reflex_engine, EngineDeleter>;

std::string last_error() {
  std::string msg(reflex_last_error(nullptr, 0) + 1, '\0');
  reflex_last_error(msg.data(), msg.size());
  msg.pop_back();
  return msg;
}

int failures = 0;
void check(bool ok, const char *what) {
  if (!ok) {
    std::fprintf(stderr, "check failed: %s (%s)\n", what, last_error().c_str());
    failures++;
  }
}

}  // namespace

int main() {
  const char *root = std::getenv("REFLEX_ROOT");
  std::string urdf = std::string(root ? root : ".") + "/assets/robots/reflex_arm6.urdf";
  reflex_engine_config config;
  check(reflex_engine_config_default(&config) == REFLEX_STATUS_OK, "config default");
  config.urdf_path = urdf.c_str();
  reflex_engine *raw = nullptr;
  check(reflex_engine_new(&config, &raw) == REFLEX_STATUS_OK, "engine_new");
  Engine engine(raw);
  if (!engine) return 1;

  reflex_camera camera{};
  camera.width = 64;
  camera.height = 48;
  camera.fov_deg = 60.0;
  camera.fov_axis = REFLEX_FOV_AXIS_HORIZONTAL;
  camera.depth_kind = REFLEX_DEPTH_KIND_PLANAR;
  const double pose[16] = {1, 0, 0, 0.3, 0, -1, 0, 0, 0, 0, -1, 2.5, 0, 0, 0, 1};
  for (int i = 0; i < 16; i++) camera.camera_to_world[i] = pose[i];
  uint32_t id = 0;
  check(reflex_engine_add_camera(engine.get(), &camera, &id) == REFLEX_STATUS_OK, "add_camera");

  std::vector<float> depth(64 * 48, 2.5f);
  check(reflex_engine_capture_baseline(engine.get(), id, depth.data(), depth.size()) == REFLEX_STATUS_OK, "baseline");
  reflex_report report{};
  check(reflex_engine_process_frame(engine.get(), id, depth.data(), depth.size(), &report) == REFLEX_STATUS_OK, "frame");
  check(report.state == REFLEX_DETECTION_CLEAR, "empty cell is clear");
  check(std::isinf(report.min_distance), "no obstacle: infinite distance");
  check(reflex_engine_process_frame(engine.get(), 7, depth.data(), depth.size(), &report) == REFLEX_STATUS_UNKNOWN_CAMERA,
        "unknown camera");
  check(last_error().find("camera id 7") != std::string::npos, "message names the camera");

  if (failures) return 1;
  std::printf("test_cpp: all checks passed\n");
  return 0;
}
