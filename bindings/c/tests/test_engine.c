/* The engine through the C ABI: a frame end to end, and every bad input a host can give. */
#define _POSIX_C_SOURCE 200809L

#include <unistd.h>

#include "common.h"
#include "test_hooks.h"

/* The planning budget of the tests, in configuration checks (far above what a query needs). */
#define PLAN_CHECKS 2000000u

static void test_version_and_status(void) {
  CHECK(strlen(reflex_version()) > 0);
  CHECK(reflex_abi_version() == REFLEX_ABI_VERSION);
  CHECK(strcmp(reflex_status_name(REFLEX_STATUS_OK), "REFLEX_STATUS_OK") == 0);
  CHECK(strcmp(reflex_status_name(REFLEX_STATUS_POISONED), "REFLEX_STATUS_POISONED") == 0);
  CHECK(strcmp(reflex_status_name(9999), "UNKNOWN") == 0);
}

static void test_last_error_truncates_and_reports_full_length(void) {
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_new(NULL, NULL));
  size_t full = reflex_last_error(NULL, 0);
  CHECK(full > 5);
  char small[5];
  memset(small, 'x', sizeof small);
  CHECK(reflex_last_error(small, sizeof small) == full);
  CHECK(small[4] == '\0' && strlen(small) == 4);
  /* A successful call clears it. */
  reflex_engine_config config;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_config_default(&config));
  CHECK(reflex_last_error(NULL, 0) == 0);
}

static void test_bad_engine_configs(void) {
  reflex_engine *engine = (reflex_engine *)0x1;
  reflex_engine_config config;
  reflex_engine_config_default(&config);
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_new(&config, &engine));
  CHECK(engine == NULL); /* *out is cleared on failure */
  CHECK(last_error_contains("urdf_path"));

  config.urdf_path = "/no/such/robot.urdf";
  EXPECT_STATUS(REFLEX_STATUS_IO, reflex_engine_new(&config, &engine));
  CHECK(last_error_contains("/no/such/robot.urdf"));

  const char bad_utf8[] = {'/', 't', 'm', 'p', '/', (char)0xff, (char)0xfe, '\0'};
  config.urdf_path = bad_utf8;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_UTF8, reflex_engine_new(&config, &engine));

  char urdf[1024];
  arm_urdf(urdf, sizeof urdf);
  config.urdf_path = urdf;
  config.padding = NAN;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_new(&config, &engine));
  CHECK(last_error_contains("padding"));
  config.padding = 0.03;
  config.static_radius = -1.0;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_new(&config, &engine));
  config.static_radius = 0.02;
  config.static_method = 42;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_new(&config, &engine));
  CHECK(last_error_contains("static_method"));
  config.static_method = REFLEX_STATIC_METHOD_VOXEL;
  config.package_root_count = 2; /* with a NULL array */
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_new(&config, &engine));
  config.package_root_count = 0;
  double not_rigid[16] = {2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  config.base_to_world = not_rigid;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_new(&config, &engine));
  CHECK(engine == NULL);
  reflex_engine_free(NULL); /* accepted */
}

static void write_text(const char *path, const char *text) {
  FILE *f = fopen(path, "w");
  CHECK(f != NULL);
  if (f != NULL) {
    fputs(text, f);
    fclose(f);
  }
}

/* srdf_path: NULL by default (pairs computed at the first plan); a file that is missing, not
 * XML or names a link the URDF lacks is REFLEX_STATUS_MODEL naming the file; a good one
 * plans. */
static void test_srdf_path(void) {
  char urdf[1024];
  arm_urdf(urdf, sizeof urdf);
  reflex_engine_config config;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_config_default(&config));
  CHECK(config.srdf_path == NULL);
  config.urdf_path = urdf;
  reflex_engine *engine = (reflex_engine *)0x1;
  config.srdf_path = "/no/such/robot.srdf";
  EXPECT_STATUS(REFLEX_STATUS_MODEL, reflex_engine_new(&config, &engine));
  CHECK(engine == NULL);
  CHECK(last_error_contains("srdf_path") && last_error_contains("/no/such/robot.srdf"));

  char path[256];
  snprintf(path, sizeof path, "/tmp/reflex-test-engine-%ld.srdf", (long)getpid());
  config.srdf_path = path;
  write_text(path, "<robot name=\"ur5\">\n<disable_collisions link1=\"link_1\" link2=\"wrist_1_link\"/></robot>");
  EXPECT_STATUS(REFLEX_STATUS_MODEL, reflex_engine_new(&config, &engine));
  CHECK(last_error_contains(path) && last_error_contains("line 2") && last_error_contains("'wrist_1_link'"));
  write_text(path, "<robot name=\"reflex_arm6\"><disable_collisions");
  EXPECT_STATUS(REFLEX_STATUS_MODEL, reflex_engine_new(&config, &engine));
  CHECK(last_error_contains(path) && last_error_contains("invalid XML"));
  CHECK(engine == NULL);

  write_text(path, "<robot name=\"reflex_arm6\"><disable_collisions link1=\"link_4\" link2=\"link_6\"/></robot>");
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_new(&config, &engine));
  CHECK(engine != NULL);
  remove(path);
  if (engine != NULL) {
    double from[6] = {1.2, 0.3, 0.0, 0.0, 0.0, 0.0};
    double to[6] = {-1.2, 0.3, 0.0, 0.0, 0.0, 0.0};
    reflex_path *p = NULL;
    EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_plan_checks(engine, from, to, 6, PLAN_CHECKS, &p));
    CHECK(reflex_path_len(p) >= 2);
    reflex_path_free(p);
    reflex_engine_free(engine);
  }
}

static void test_bad_cameras_and_joints(reflex_engine *engine) {
  uint32_t id = 99;
  reflex_camera c = down_camera();
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_add_camera(engine, NULL, &id));
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_add_camera(engine, &c, NULL));
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_add_camera(NULL, &c, &id));
  c.width = 0;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_add_camera(engine, &c, &id));
  c = down_camera();
  c.fov_deg = NAN;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_add_camera(engine, &c, &id));
  c = down_camera();
  c.depth_kind = 7;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_add_camera(engine, &c, &id));
  c = down_camera();
  c.camera_to_world[0] = 3.0;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_add_camera(engine, &c, &id));
  c = down_camera();
  c.fov_deg = 0.0; /* explicit intrinsics instead, with a bad focal length */
  c.fx = -1.0;
  c.fy = 100.0;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_add_camera(engine, &c, &id));
  CHECK(id == 99); /* untouched on failure */

  size_t dof = 0;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_dof(engine, &dof));
  CHECK(dof == 6);
  double q[7] = {0, 0, 0, 0, 0, 0, 0};
  EXPECT_STATUS(REFLEX_STATUS_WRONG_LENGTH, reflex_engine_set_joint_positions(engine, q, 7));
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_set_joint_positions(engine, NULL, 6));
  q[2] = NAN;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_set_joint_positions(engine, q, 6));
  CHECK(last_error_contains("joint_3"));
  q[2] = 50.0;
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_set_joint_positions(engine, q, 6));
  q[2] = 0.0;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_set_joint_positions(engine, q, 6));

  size_t links = 0;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_link_count(engine, &links));
  CHECK(links == 8);
  char name[64];
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_link_name(engine, 0, name, sizeof name));
  CHECK(strcmp(name, "base_link") == 0);
  char tiny[4];
  EXPECT_STATUS(REFLEX_STATUS_WRONG_LENGTH, reflex_engine_link_name(engine, 0, tiny, sizeof tiny));
  CHECK(strcmp(tiny, "bas") == 0);
  EXPECT_STATUS(REFLEX_STATUS_OUT_OF_RANGE, reflex_engine_link_name(engine, 99, name, sizeof name));
}

static void test_a_frame_end_to_end(reflex_engine *engine) {
  uint32_t id = 99;
  reflex_camera c = down_camera();
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_add_camera(engine, &c, &id));
  CHECK(id == 0);
  static float depth[CAM_W * CAM_H];
  reflex_report report;
  floor_frame(depth);
  EXPECT_STATUS(REFLEX_STATUS_NO_BASELINE, reflex_engine_process_frame(engine, id, depth, CAM_W * CAM_H, &report));
  EXPECT_STATUS(REFLEX_STATUS_UNKNOWN_CAMERA, reflex_engine_capture_baseline(engine, 5, depth, CAM_W * CAM_H));
  EXPECT_STATUS(REFLEX_STATUS_WRONG_LENGTH, reflex_engine_capture_baseline(engine, id, depth, 10));
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_capture_baseline(engine, id, NULL, CAM_W * CAM_H));
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_capture_baseline(engine, id, depth, CAM_W * CAM_H));

  /* The empty cell again: nothing to report. */
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_process_frame(engine, id, depth, CAM_W * CAM_H, &report));
  CHECK(report.state == REFLEX_DETECTION_CLEAR);
  CHECK(report.obstacle_points == 0);
  CHECK(report.points_generated == CAM_W * CAM_H);
  CHECK(report.link_index == -1);

  /* A 10 cm object 5 cm above the wrist sphere (centre (0.45, 0, 0.75), radius 0.05). */
  add_patch(depth, 0.45, 0.0, 0.85, 0.10);
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_process_frame(engine, id, depth, CAM_W * CAM_H, &report));
  CHECK(report.obstacle_points > 20);
  CHECK(report.state == REFLEX_DETECTION_NEAR_MISS);
  CHECK(report.min_distance > 0.04 && report.min_distance < 0.06);
  CHECK(report.link_index >= 0);
  char name[64];
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_link_name(engine, (size_t)report.link_index, name, sizeof name));
  CHECK(strcmp(name, "link_5") == 0);
  CHECK(fabs(report.closest_obstacle[2] - 0.85) < 1e-3);

  /* The same object far from the arm is seen but clear. */
  floor_frame(depth);
  add_patch(depth, -0.6, 0.6, 0.3, 0.10);
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_process_frame(engine, id, depth, CAM_W * CAM_H, &report));
  CHECK(report.obstacle_points > 20);
  CHECK(report.state == REFLEX_DETECTION_CLEAR);

  /* Garbage in, no crash: NaN and negative depths give no points. */
  for (int i = 0; i < CAM_W * CAM_H; i++) depth[i] = (i % 2) ? NAN : -1.0f;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_process_frame(engine, id, depth, CAM_W * CAM_H, &report));
  CHECK(report.points_generated == 0);
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_process_frame(engine, id, depth, CAM_W * CAM_H, NULL));
}

static void test_planning(reflex_engine *engine) {
  /* The last frame (from test_a_frame_end_to_end) left garbage: no obstacle points. Process a
   * frame with a 10 cm object 5 cm above the wrist at the zero pose. */
  static float depth[CAM_W * CAM_H];
  floor_frame(depth);
  add_patch(depth, 0.45, 0.0, 0.85, 0.10);
  reflex_report report;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_process_frame(engine, 0, depth, CAM_W * CAM_H, &report));
  CHECK(report.obstacle_points > 20);

  double away[6] = {1.2, 0.3, 0.0, 0.0, 0.0, 0.0};
  double other[6] = {-1.2, 0.3, 0.0, 0.0, 0.0, 0.0};
  double zero[6] = {0, 0, 0, 0, 0, 0};
  reflex_path *path = (reflex_path *)0x1;
  /* A budget of checks, not seconds: the same answer however fast the machine (valgrind). */
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_plan_checks(engine, away, other, 6, PLAN_CHECKS, &path));
  size_t n = reflex_path_len(path);
  CHECK(n >= 2);
  double q[6];
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_path_waypoint(path, 0, q, 6));
  CHECK(memcmp(q, away, sizeof q) == 0);
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_path_waypoint(path, n - 1, q, 6));
  CHECK(memcmp(q, other, sizeof q) == 0);
  double duration = reflex_path_duration(path);
  CHECK(duration > 0.0);
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_path_sample(path, duration, q, 6));
  for (int i = 0; i < 6; i++) CHECK(fabs(q[i] - other[i]) < 1e-9);
  EXPECT_STATUS(REFLEX_STATUS_OUT_OF_RANGE, reflex_path_waypoint(path, n, q, 6));
  EXPECT_STATUS(REFLEX_STATUS_WRONG_LENGTH, reflex_path_waypoint(path, 0, q, 5));
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_path_sample(path, NAN, q, 6));
  reflex_path_free(path);
  reflex_path_free(NULL);
  CHECK(reflex_path_len(NULL) == 0);

  /* The zero pose puts the wrist within the clearance of the object: no path to it. */
  EXPECT_STATUS(REFLEX_STATUS_PLANNING_FAILED, reflex_engine_plan(engine, away, zero, 6, 0.5, &path));
  CHECK(path == NULL);
  EXPECT_STATUS(REFLEX_STATUS_WRONG_LENGTH, reflex_engine_plan(engine, away, other, 5, 1.0, &path));
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_plan(engine, away, other, 6, NAN, &path));
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_plan(engine, away, other, 6, 0.0, &path));
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_plan_checks(engine, away, other, 6, 0, &path));
  CHECK(last_error_contains("max_checks"));
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_plan_checks(engine, away, other, 6, PLAN_CHECKS, NULL));
  /* Two runs of the same query give the same path. */
  reflex_path *a = NULL, *b = NULL;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_plan_checks(engine, away, other, 6, PLAN_CHECKS, &a));
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_plan_checks(engine, away, other, 6, PLAN_CHECKS, &b));
  CHECK(reflex_path_len(a) == reflex_path_len(b));
  for (size_t i = 0; i < reflex_path_len(a); i++) {
    double qa[6], qb[6];
    EXPECT_STATUS(REFLEX_STATUS_OK, reflex_path_waypoint(a, i, qa, 6));
    EXPECT_STATUS(REFLEX_STATUS_OK, reflex_path_waypoint(b, i, qb, 6));
    CHECK(memcmp(qa, qb, sizeof qa) == 0);
  }
  reflex_path_free(a);
  reflex_path_free(b);
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_plan(engine, away, other, 6, 1.0, NULL));
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_plan(engine, NULL, other, 6, 1.0, &path));
  double outside[6] = {9.0, 0, 0, 0, 0, 0};
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_plan(engine, away, outside, 6, 1.0, &path));
}

/* The Panda of assets/robots (meshes behind package:// URIs, its SRDF): a new engine starts at
 * the SRDF's named state "default" (without an SRDF: zero clamped into the limits, as joint 4
 * cannot be 0), processes a frame there, and plans. */
static void test_panda_from_assets(void) {
  char urdf[1024], srdf[1024], package_root[1024];
  const char *panda = "assets/robots/example-robot-data/robots/panda_description";
  snprintf(urdf, sizeof urdf, "%s/%s/urdf/panda.urdf", root_dir(), panda);
  snprintf(srdf, sizeof srdf, "%s/%s/srdf/panda.srdf", root_dir(), panda);
  snprintf(package_root, sizeof package_root, "%s/assets/robots", root_dir());
  const char *roots[1] = {package_root};
  reflex_engine_config config;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_config_default(&config));
  config.urdf_path = urdf;
  config.package_roots = roots;
  config.package_root_count = 1;
  config.srdf_path = srdf;
  reflex_engine *engine = NULL;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_new(&config, &engine));
  if (engine == NULL) return;
  size_t dof = 0;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_dof(engine, &dof));
  CHECK(dof == 8); /* seven revolute joints and a finger (the other finger mimics it) */
  double start[8];
  const double srdf_default[8] = {0, -0.785398, 0, -2.35619, 0, 1.5707, 0.785398, 0.001};
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_joint_positions(engine, start, 8));
  for (int i = 0; i < 8; i++) CHECK(start[i] == srdf_default[i]);
  EXPECT_STATUS(REFLEX_STATUS_WRONG_LENGTH, reflex_engine_joint_positions(engine, start, 7));
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_engine_joint_positions(engine, NULL, 8));
  /* Without the SRDF: home. */
  config.srdf_path = NULL;
  reflex_engine *plain = NULL;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_new(&config, &plain));
  double home[8];
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_joint_positions(plain, home, 8));
  for (int i = 0; i < 8; i++) CHECK(home[i] == (i == 3 ? -0.0698 : 0.0));
  reflex_engine_free(plain);
  double zero[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_STATUS(REFLEX_STATUS_INVALID_ARGUMENT, reflex_engine_set_joint_positions(engine, zero, 8));
  CHECK(last_error_contains("panda_joint4"));

  /* One frame at the default joints: a patch inside link 1 is the robot's own, a patch 0.8 m
   * away is an obstacle, clear of it. */
  uint32_t id = 99;
  reflex_camera c = down_camera();
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_add_camera(engine, &c, &id));
  static float depth[CAM_W * CAM_H];
  floor_frame(depth);
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_capture_baseline(engine, id, depth, CAM_W * CAM_H));
  add_patch(depth, -0.6, 0.6, 0.3, 0.10);
  size_t far = 0;
  for (int i = 0; i < CAM_W * CAM_H; i++) far += depth[i] < CAM_HEIGHT - 1e-3;
  CHECK(far > 20);
  add_patch(depth, 0.0, 0.0, 0.25, 0.04);
  reflex_report report;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_process_frame(engine, id, depth, CAM_W * CAM_H, &report));
  CHECK(report.points_generated == CAM_W * CAM_H);
  CHECK(report.obstacle_points == far);
  CHECK(report.state == REFLEX_DETECTION_CLEAR);

  /* Paths between the cell's poses (panda_cell.ron's ready and pick). Home is within the
   * limits, not free of self-collision: the fingers touch link 5 there. */
  double ready[8] = {0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02};
  double pick[8] = {0.55, 0.30, 0.0, -2.30, 0.0, 2.60, 0.785, 0.02};
  reflex_path *path = NULL;
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_engine_plan_checks(engine, ready, pick, 8, PLAN_CHECKS, &path));
  CHECK(reflex_path_len(path) >= 2);
  double q[8];
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_path_waypoint(path, 0, q, 8));
  CHECK(memcmp(q, ready, sizeof q) == 0);
  reflex_path_free(path);
  EXPECT_STATUS(REFLEX_STATUS_PLANNING_FAILED, reflex_engine_plan_checks(engine, home, ready, 8, PLAN_CHECKS, &path));
  CHECK(last_error_contains("start configuration") && last_error_contains("panda_link5"));
  reflex_engine_free(engine);
}

static void test_sessions(void) {
  char path[1024];
  reflex_session *session = (reflex_session *)0x1;
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_session_open(NULL, &session));
  CHECK(session == NULL);
  EXPECT_STATUS(REFLEX_STATUS_IO, reflex_session_open("/no/such/scenario.ron", &session));
  CHECK(last_error_contains("/no/such/scenario.ron"));
  FILE *bad = fopen("/tmp/reflex-bad-scenario.ron", "w");
  CHECK(bad != NULL);
  if (bad != NULL) {
    fputs("(\n  name: \"x\",\n  robto: 1,\n)\n", bad);
    fclose(bad);
    EXPECT_STATUS(REFLEX_STATUS_SCENARIO, reflex_session_open("/tmp/reflex-bad-scenario.ron", &session));
    CHECK(last_error_contains("reflex-bad-scenario.ron:"));
    remove("/tmp/reflex-bad-scenario.ron");
  }

  snprintf(path, sizeof path, "%s/scenarios/quiet_cell.ron", root_dir());
  EXPECT_STATUS(REFLEX_STATUS_OK, reflex_session_open(path, &session));
  if (session == NULL) return;
  reflex_session_status status;
  double last = -1.0;
  for (int i = 0; i < 30; i++) {
    EXPECT_STATUS(REFLEX_STATUS_OK, reflex_session_step(session, &status));
    CHECK(status.time > last);
    last = status.time;
    CHECK(status.step == (uint64_t)(i + 1));
    CHECK(status.state <= REFLEX_STATE_UNCONTROLLED);
    CHECK(status.contacts == 0);
    CHECK(!status.done);
  }
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_session_step(session, NULL));
  EXPECT_STATUS(REFLEX_STATUS_NULL_POINTER, reflex_session_step(NULL, &status));
  reflex_session_free(session);
  reflex_session_free(NULL);
}

static void test_panic_poisons_the_engine(void) {
  reflex_engine *engine = new_engine();
  CHECK(engine != NULL);
  if (engine == NULL) return;
  EXPECT_STATUS(REFLEX_STATUS_PANIC, reflex_engine_debug_panic(engine));
  CHECK(last_error_contains("panic"));
  size_t dof = 0;
  EXPECT_STATUS(REFLEX_STATUS_POISONED, reflex_engine_dof(engine, &dof));
  CHECK(last_error_contains("free it"));
  reflex_engine_free(engine);
}

int main(void) {
  test_version_and_status();
  test_last_error_truncates_and_reports_full_length();
  test_bad_engine_configs();
  test_srdf_path();
  reflex_engine *engine = new_engine();
  CHECK(engine != NULL);
  if (engine != NULL) {
    test_bad_cameras_and_joints(engine);
    test_a_frame_end_to_end(engine);
    test_planning(engine);
    reflex_engine_free(engine);
  }
  test_panda_from_assets();
  test_sessions();
  test_panic_poisons_the_engine();
  if (failures) {
    fprintf(stderr, "test_engine: %d check(s) failed\n", failures);
    return 1;
  }
  printf("test_engine: all checks passed\n");
  return 0;
}
