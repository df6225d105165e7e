/* Shared helpers of the C tests: checks, the project's robot, and synthetic depth frames. */
#ifndef REFLEX_TEST_COMMON_H
#define REFLEX_TEST_COMMON_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "reflex.h"

static int failures = 0;

#define CHECK(cond)                                                                  \
  do {                                                                               \
    if (!(cond)) {                                                                   \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);       \
      failures++;                                                                    \
    }                                                                                \
  } while (0)

/* A call that must return `expected`; on mismatch, print the last error. */
#define EXPECT_STATUS(expected, call)                                                \
  do {                                                                               \
    reflex_status got_ = (call);                                                     \
    if (got_ != (expected)) {                                                        \
      char msg_[512];                                                                \
      reflex_last_error(msg_, sizeof msg_);                                          \
      fprintf(stderr, "%s:%d: %s returned %s, expected %s (%s)\n", __FILE__,         \
              __LINE__, #call, reflex_status_name(got_),                            \
              reflex_status_name(expected), msg_);                                   \
      failures++;                                                                    \
    }                                                                                \
  } while (0)

/* The last error contains `needle`. */
static int last_error_contains(const char *needle) {
  char msg[1024];
  reflex_last_error(msg, sizeof msg);
  if (strstr(msg, needle) == NULL) {
    fprintf(stderr, "last error '%s' lacks '%s'\n", msg, needle);
    return 0;
  }
  return 1;
}

static const char *root_dir(void) {
  const char *root = getenv("REFLEX_ROOT");
  return root != NULL ? root : ".";
}

static void arm_urdf(char *buf, size_t len) {
  snprintf(buf, len, "%s/assets/robots/reflex_arm6.urdf", root_dir());
}

/* A 160 x 120 camera, 60 degrees horizontal FOV, planar depth, 2.5 m above the floor looking
 * straight down (camera X = world X, Y = -world Y, Z = -world Z), 0.3 m off the robot's base. */
#define CAM_W 160
#define CAM_H 120
#define CAM_HEIGHT 2.5
#define CAM_X 0.3

static reflex_camera down_camera(void) {
  reflex_camera c;
  memset(&c, 0, sizeof c);
  c.width = CAM_W;
  c.height = CAM_H;
  c.fov_deg = 60.0;
  c.fov_axis = REFLEX_FOV_AXIS_HORIZONTAL;
  c.depth_kind = REFLEX_DEPTH_KIND_PLANAR;
  c.min_range = 0.3;
  c.max_range = 5.0;
  double pose[16] = {1, 0, 0, CAM_X, 0, -1, 0, 0, 0, 0, -1, CAM_HEIGHT, 0, 0, 0, 1};
  memcpy(c.camera_to_world, pose, sizeof pose);
  return c;
}

static double focal(void) { return (CAM_W / 2.0) / tan(30.0 * 3.14159265358979323846 / 180.0); }

/* The empty cell: the floor (z = 0) everywhere. */
static void floor_frame(float *depth) {
  for (int i = 0; i < CAM_W * CAM_H; i++) depth[i] = (float)CAM_HEIGHT;
}

/* Adds a horizontal square patch of side `size` at world (x, y, z) to a floor frame. */
static void add_patch(float *depth, double x, double y, double z, double size) {
  double f = focal(), cx = (CAM_W - 1) / 2.0, cy = (CAM_H - 1) / 2.0;
  double d = CAM_HEIGHT - z;
  for (int v = 0; v < CAM_H; v++) {
    for (int u = 0; u < CAM_W; u++) {
      /* Camera X runs down the rows, Y to the image's left. */
      double xw = CAM_X + (v - cy) / f * d;
      double yw = -((cx - u) / f * d);
      if (fabs(xw - x) <= size / 2 && fabs(yw - y) <= size / 2) depth[v * CAM_W + u] = (float)d;
    }
  }
}

static reflex_engine *new_engine(void) {
  char urdf[1024];
  arm_urdf(urdf, sizeof urdf);
  reflex_engine_config config;
  if (reflex_engine_config_default(&config) != REFLEX_STATUS_OK) return NULL;
  config.urdf_path = urdf;
  reflex_engine *engine = NULL;
  if (reflex_engine_new(&config, &engine) != REFLEX_STATUS_OK) {
    char msg[512];
    reflex_last_error(msg, sizeof msg);
    fprintf(stderr, "reflex_engine_new: %s\n", msg);
    return NULL;
  }
  return engine;
}

#endif
