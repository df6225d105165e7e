/* The reactive controller (reflex_controller_*) and the simulator as a frame source
 * (reflex_sim_*) through the C ABI: every bad input a host can give (NULL handles and
 * pointers, strings that are not UTF-8, bad configuration text, wrong lengths, NaN and
 * infinite numbers, timestamps out of order, unknown cameras, indices past the end) gets its
 * status and a message that names what was wrong, nothing crashes, and a refused call
 * changes nothing: a run with bad calls injected at every step gives the events, commands
 * and setpoints of a clean run, bit for bit.
 *
 * Set REFLEX_TEST_VERBOSE=1 to print every refusal's message. */
#define _POSIX_C_SOURCE 200809L

#include <ctype.h>
#include <stdarg.h>
#include <stdint.h>
#include <unistd.h>

/* common.h's frame helpers serve the engine tests; this file uses its checks only. */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#include "common.h"
#include "test_hooks.h"
#pragma GCC diagnostic pop

/* The run every loop here drives: quiet_cell, small images, half a second (50 steps). */
#define IMG_W 64
#define IMG_H 53
#define PIXELS (IMG_W * IMG_H)
#define DURATION 0.5
#define MAX_DOF 16

static int checks = 0;
static int verbose = 0;

#define CHECKED(cond)                                                                       \
  do {                                                                                      \
    checks++;                                                                               \
    CHECK(cond);                                                                            \
  } while (0)

/* `call` returns `expected`; when that is a refusal, reflex_last_error() is non-empty and
 * contains every '|'-separated part of `needles` (NULL: any message); after OK it is empty. */
static int expect_(reflex_status got, reflex_status expected, const char *needles,
                   const char *text, const char *file, int line) {
  char msg[4096];
  size_t n = reflex_last_error(msg, sizeof msg);
  checks++;
  int ok = 1;
  if (got != expected) {
    fprintf(stderr, "%s:%d: %s returned %s, expected %s (message: '%s')\n", file, line, text,
            reflex_status_name((uint32_t)got), reflex_status_name((uint32_t)expected), msg);
    ok = 0;
  } else if (expected == REFLEX_STATUS_OK) {
    if (n != 0) {
      fprintf(stderr, "%s:%d: %s succeeded but left the message '%s'\n", file, line, text, msg);
      ok = 0;
    }
  } else {
    if (n == 0 || msg[0] == '\0') {
      fprintf(stderr, "%s:%d: %s returned %s without a message\n", file, line, text,
              reflex_status_name((uint32_t)got));
      ok = 0;
    } else if (n != strlen(msg) && n < sizeof msg) {
      fprintf(stderr, "%s:%d: %s: reflex_last_error returned %zu for a message of %zu bytes\n",
              file, line, text, n, strlen(msg));
      ok = 0;
    }
    if (needles != NULL) {
      const char *p = needles;
      while (*p) {
        const char *bar = strchr(p, '|');
        size_t len = bar ? (size_t)(bar - p) : strlen(p);
        char needle[256];
        snprintf(needle, sizeof needle, "%.*s", (int)len, p);
        if (strstr(msg, needle) == NULL) {
          fprintf(stderr, "%s:%d: %s: message '%s' lacks '%s'\n", file, line, text, msg, needle);
          ok = 0;
        }
        p += len;
        if (*p == '|') p++;
      }
    }
    if (verbose) printf("  %-32s %s\n", reflex_status_name((uint32_t)got), msg);
  }
  if (!ok) failures++;
  return ok;
}

#define EXPECT(expected, needles, call)                                                    \
  expect_((call), (expected), (needles), #call, __FILE__, __LINE__)
#define OK(call) EXPECT(REFLEX_STATUS_OK, NULL, call)

static const char BAD_UTF8[] = {'k', 'i', (char)0xff, (char)0xfe, 'x', '\0'};
#define SENTINEL_CONTROLLER ((reflex_controller *)(uintptr_t)0x1)
#define SENTINEL_SIM ((reflex_sim *)(uintptr_t)0x1)

/* ---- growing text ---------------------------------------------------------------------- */

typedef struct {
  char *p;
  size_t len, cap;
} text;

static void text_add(text *t, const char *fmt, ...) {
  va_list ap, ap2;
  va_start(ap, fmt);
  va_copy(ap2, ap);
  int n = vsnprintf(NULL, 0, fmt, ap);
  va_end(ap);
  if (n < 0) {
    va_end(ap2);
    return;
  }
  if (t->len + (size_t)n + 1 > t->cap) {
    size_t cap = 2 * (t->len + (size_t)n + 1);
    char *p = realloc(t->p, cap);
    if (p == NULL) abort();
    t->p = p;
    t->cap = cap;
  }
  vsnprintf(t->p + t->len, t->cap - t->len, fmt, ap2);
  va_end(ap2);
  t->len += (size_t)n;
}

static void text_free(text *t) {
  free(t->p);
  t->p = NULL;
  t->len = t->cap = 0;
}

static const char *text_str(const text *t) { return t->p != NULL ? t->p : ""; }

/* Prints the first line where two traces differ. */
static void report_difference(const char *what, const text *a, const text *b) {
  const char *x = text_str(a), *y = text_str(b);
  int line = 1;
  while (*x && *x == *y) {
    if (*x == '\n') line++;
    x++;
    y++;
  }
  while (x > text_str(a) && x[-1] != '\n') x--, y--;
  const char *xe = strchr(x, '\n'), *ye = strchr(y, '\n');
  fprintf(stderr, "%s: the traces differ at line %d:\n  clean:    %.*s\n  injected: %.*s\n", what,
          line, xe ? (int)(xe - x) : (int)strlen(x), x, ye ? (int)(ye - y) : (int)strlen(y), y);
}

/* ---- configuration --------------------------------------------------------------------- */

/* quiet_cell's robot, cameras (at IMG_W x IMG_H), scene, task and safety in the
 * ControllerSpec syntax; `urdf` is the robot's file, `extra` goes in as lines before
 * control_period. */
static void config_text(char *buf, size_t len, const char *urdf, const char *extra) {
  snprintf(buf, len,
           "// quiet_cell as a controller configuration\n"
           "(\n"
           "    robot: (\n"
           "        urdf: \"%s\",\n"
           "        base: XyzRpy(xyz: (0.0, 0.0, 0.75)),\n"
           "        start_joints_deg: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],\n"
           "        tool: Some((\n"
           "            name: \"gripper\",\n"
           "            link: \"tool0\",\n"
           "            shape: Cylinder(radius: 0.03, length: 0.12),\n"
           "            pose: XyzRpy(xyz: (0.06, 0.0, 0.0), rpy_deg: (0.0, 90.0, 0.0)),\n"
           "        )),\n"
           "    ),\n"
           "    cameras: [\n"
           "        (\n"
           "            name: \"kinect\",\n"
           "            model: Fov(width: %d, height: %d, fov_deg: 70.0, fov_axis: Diagonal),\n"
           "            depth: Radial,\n"
           "            pose: LookAt(eye: (2.0, 1.4, 2.0), target: (0.35, 0.0, 0.9), up: (0.0, 0.0, 1.0)),\n"
           "            rate_hz: 30.0,\n"
           "        ),\n"
           "    ],\n"
           "    scene: [\n"
           "        (name: \"floor\", shape: Box(size: (8.0, 8.0, 0.02)), pose: XyzRpy(xyz: (0.0, 0.0, -0.01))),\n"
           "        (name: \"table\", shape: Box(size: (1.4, 1.2, 0.75)), pose: XyzRpy(xyz: (0.35, 0.0, 0.375))),\n"
           "        (name: \"bin_bottom\", shape: Box(size: (0.36, 0.28, 0.01)), pose: XyzRpy(xyz: (0.55, 0.30, 0.755))),\n"
           "        (name: \"bin_wall_near\", shape: Box(size: (0.01, 0.28, 0.15)), pose: XyzRpy(xyz: (0.375, 0.30, 0.825))),\n"
           "        (name: \"bin_wall_far\", shape: Box(size: (0.01, 0.28, 0.15)), pose: XyzRpy(xyz: (0.725, 0.30, 0.825))),\n"
           "        (name: \"bin_wall_left\", shape: Box(size: (0.36, 0.01, 0.15)), pose: XyzRpy(xyz: (0.55, 0.445, 0.825))),\n"
           "        (name: \"bin_wall_right\", shape: Box(size: (0.36, 0.01, 0.15)), pose: XyzRpy(xyz: (0.55, 0.155, 0.825))),\n"
           "        (name: \"tray\", shape: Box(size: (0.30, 0.22, 0.02)), pose: XyzRpy(xyz: (0.45, -0.35, 0.76))),\n"
           "    ],\n"
           "    task: (\n"
           "        waypoints: [\n"
           "            (name: \"approach\", joints_deg: [28.6, 40.8, -15.0, 0.0, 64.1, 0.0]),\n"
           "            (name: \"pick\", joints_deg: [28.6, 60.7, -11.3, 0.0, 40.6, 0.0]),\n"
           "            (name: \"lift\", joints_deg: [28.6, 40.8, -15.0, 0.0, 64.1, 0.0]),\n"
           "            (name: \"place\", joints_deg: [-37.9, 47.8, 2.5, 0.0, 39.8, 0.0]),\n"
           "            (name: \"return\", joints_deg: [0.0, 4.8, 20.4, 0.0, 64.9, 0.0]),\n"
           "        ],\n"
           "        velocity_scale: 0.3,\n"
           "        acceleration: 4.0,\n"
           "        dwell: 0.3,\n"
           "        repeat: true,\n"
           "    ),\n"
           "    safety: (clearance: 0.10, robot_padding: 0.02, filter_radius: 0.03),\n"
           "%s"
           "    control_period: 0.01,\n"
           "    seed: 1,\n"
           ")\n",
           urdf, IMG_W, IMG_H, extra);
}

/* The 1-based line of the first line of `text` that contains `needle`. */
static int line_of(const char *text, const char *needle) {
  const char *at = strstr(text, needle);
  if (at == NULL) return -1;
  int line = 1;
  for (const char *p = text; p < at; p++)
    if (*p == '\n') line++;
  return line;
}

static const char *urdf_rel = "assets/robots/reflex_arm6.urdf";

static reflex_controller *config_controller(void) {
  static char cfg[16384];
  config_text(cfg, sizeof cfg, urdf_rel, "");
  reflex_controller *c = NULL;
  if (!OK(reflex_controller_new(cfg, root_dir(), &c))) return NULL;
  return c;
}

static void scenario_path(char *buf, size_t len) {
  snprintf(buf, len, "%s/scenarios/quiet_cell.ron", root_dir());
}

static reflex_sim_options small_options(void) {
  reflex_sim_options o;
  memset(&o, 0, sizeof o);
  o.duration = DURATION;
  o.camera_width = IMG_W;
  o.camera_height = IMG_H;
  return o;
}

static reflex_sim *small_sim(void) {
  char path[1024];
  scenario_path(path, sizeof path);
  reflex_sim_options o = small_options();
  reflex_sim *sim = NULL;
  if (!OK(reflex_sim_open(path, &o, &sim))) return NULL;
  return sim;
}

static void write_file(const char *path, const char *content) {
  FILE *f = fopen(path, "w");
  CHECKED(f != NULL);
  if (f == NULL) return;
  fputs(content, f);
  fclose(f);
}

/* ---- names, free(NULL), NULL handles --------------------------------------------------- */

static void test_names(void) {
  const char *names[21];
  for (uint32_t r = 0; r <= 20; r++) {
    const char *n = reflex_reason_name(r);
    names[r] = n;
    CHECKED(n != NULL);
    if (n == NULL) continue;
    CHECKED(strcmp(n, "unknown") != 0);
    int snake = n[0] != '\0' && n[0] != '_' && n[strlen(n) - 1] != '_';
    for (const char *p = n; *p; p++)
      if (!(islower((unsigned char)*p) || *p == '_')) snake = 0;
    if (!snake) fprintf(stderr, "reflex_reason_name(%u) = '%s' is not snake_case\n", r, n);
    CHECKED(snake);
    for (uint32_t k = 0; k < r; k++) CHECKED(names[k] == NULL || strcmp(names[k], n) != 0);
  }
  CHECKED(strcmp(reflex_reason_name(REFLEX_REASON_START), "start") == 0);
  CHECKED(strcmp(reflex_reason_name(REFLEX_REASON_RETREAT_ENDED), "retreat_ended") == 0);
  CHECKED(strcmp(reflex_reason_name(REFLEX_REASON_NO_RETREAT), "no_retreat") == 0);
  CHECKED(strcmp(reflex_reason_name(22), "unknown") == 0);
  CHECKED(strcmp(reflex_reason_name(UINT32_MAX), "unknown") == 0);
  CHECKED(strcmp(reflex_status_name(15), "REFLEX_STATUS_OUT_OF_ORDER") == 0);
  CHECKED(strcmp(reflex_status_name(REFLEX_STATUS_OUT_OF_ORDER), "REFLEX_STATUS_OUT_OF_ORDER") == 0);
  CHECKED(strcmp(reflex_status_name(16), "UNKNOWN") == 0);
}

static void test_free_null_and_json_of_null(void) {
  reflex_controller_free(NULL);
  reflex_sim_free(NULL);
  char buf[8] = "abcdefg";
  CHECKED(reflex_controller_event_json(NULL, buf, sizeof buf) == 0);
  CHECKED(reflex_controller_event_json(NULL, NULL, 0) == 0);
  CHECKED(reflex_sim_event_json(NULL, buf, sizeof buf) == 0);
  CHECKED(reflex_sim_event_json(NULL, NULL, 0) == 0);
  CHECKED(strcmp(buf, "abcdefg") == 0); /* nothing written */
}

static void test_null_handles(void) {
  const reflex_status NP = REFLEX_STATUS_NULL_POINTER;
  size_t n = 0;
  uint32_t w = 0, h = 0;
  reflex_state state;
  bool flag = false;
  float depth[4] = {0};
  double q[MAX_DOF] = {0}, t = 0.0;
  reflex_command cmd;
  reflex_event ev;
  reflex_sim_info info;
  reflex_ground_truth truth;
  char buf[64];
  /* The handle is checked first: every other argument may be bad too. */
  EXPECT(NP, "controller is NULL", reflex_controller_dof(NULL, &n));
  EXPECT(NP, "controller is NULL", reflex_controller_dof(NULL, NULL));
  EXPECT(NP, "controller is NULL", reflex_controller_state(NULL, &state));
  EXPECT(NP, "controller is NULL", reflex_controller_camera_count(NULL, &n));
  EXPECT(NP, "controller is NULL", reflex_controller_camera_index(NULL, "kinect", &n));
  EXPECT(NP, "controller is NULL", reflex_controller_camera_index(NULL, NULL, NULL));
  EXPECT(NP, "controller is NULL", reflex_controller_camera_size(NULL, 0, &w, &h));
  EXPECT(NP, "controller is NULL", reflex_controller_set_baseline(NULL, 0, depth, 1, 4, q, 6));
  EXPECT(NP, "controller is NULL", reflex_controller_add_baseline_view(NULL, 0, depth, 1, 4, q, 6));
  EXPECT(NP, "controller is NULL", reflex_controller_push_joints(NULL, 0.0, q, 6));
  EXPECT(NP, "controller is NULL", reflex_controller_push_joints(NULL, NAN, NULL, 99));
  EXPECT(NP, "controller is NULL", reflex_controller_push_frame(NULL, 0, 0.0, 0.0, depth, 4, &flag));
  EXPECT(NP, "controller is NULL", reflex_controller_tick(NULL, 0.01, &cmd, q, 6));
  EXPECT(NP, "controller is NULL", reflex_controller_tick(NULL, NAN, NULL, NULL, 0));
  EXPECT(NP, "controller is NULL", reflex_controller_setpoint(NULL, q, 6));
  EXPECT(NP, "controller is NULL", reflex_controller_next_event(NULL, &ev, &flag));

  reflex_controller *c = SENTINEL_CONTROLLER;
  EXPECT(NP, "sim is NULL", reflex_controller_from_scenario(NULL, &c));
  /* As reflex_controller_new, reflex_controller_open and reflex_sim_open do on failure. */
  if (c != NULL)
    fprintf(stderr, "reflex_controller_from_scenario(NULL, &c) left *out = %p, not NULL\n", (void *)c);
  CHECKED(c == NULL);
  EXPECT(NP, "sim is NULL", reflex_sim_get_info(NULL, &info));
  EXPECT(NP, "sim is NULL", reflex_sim_start_joints(NULL, q, 6));
  EXPECT(NP, "sim is NULL", reflex_sim_camera_name(NULL, 0, buf, sizeof buf, &n));
  EXPECT(NP, "sim is NULL", reflex_sim_camera_size(NULL, 0, &w, &h));
  EXPECT(NP, "sim is NULL", reflex_sim_begin_step(NULL, &t));
  EXPECT(NP, "sim is NULL", reflex_sim_set_joints(NULL, q, 6));
  EXPECT(NP, "sim is NULL", reflex_sim_capture(NULL, &n));
  EXPECT(NP, "sim is NULL", reflex_sim_delivered(NULL, 0, &n, &t, NULL, 0));
  EXPECT(NP, "sim is NULL", reflex_sim_end_step(NULL, &truth));
  EXPECT(NP, "sim is NULL", reflex_sim_next_event(NULL, &flag));
}

/* ---- creating controllers ------------------------------------------------------------- */

static void test_controller_new_refusals(void) {
  static char cfg[16384], bad[16384];
  char expect[2048];
  const char *root = root_dir();
  reflex_controller *c = SENTINEL_CONTROLLER;
  config_text(cfg, sizeof cfg, urdf_rel, "");

  EXPECT(REFLEX_STATUS_NULL_POINTER, "out", reflex_controller_new(cfg, root, NULL));
  EXPECT(REFLEX_STATUS_NULL_POINTER, "config", reflex_controller_new(NULL, root, &c));
  CHECKED(c == NULL); /* *out is cleared on failure */
  c = SENTINEL_CONTROLLER;
  EXPECT(REFLEX_STATUS_INVALID_UTF8, "config|UTF-8", reflex_controller_new(BAD_UTF8, root, &c));
  CHECKED(c == NULL);
  c = SENTINEL_CONTROLLER;
  EXPECT(REFLEX_STATUS_INVALID_UTF8, "base_dir|UTF-8", reflex_controller_new(cfg, BAD_UTF8, &c));
  CHECKED(c == NULL);

  /* A syntax error: the message has <config>:line:column and the field. */
  config_text(bad, sizeof bad, urdf_rel, "    control_period: 0.01 0.02,\n");
  snprintf(expect, sizeof expect, "<config>:%d:|control_period", line_of(bad, "0.01 0.02"));
  c = SENTINEL_CONTROLLER;
  EXPECT(REFLEX_STATUS_SCENARIO, expect, reflex_controller_new(bad, root, &c));
  CHECKED(c == NULL);
  /* A missing comma inside the robot. */
  strcpy(bad, cfg);
  char *comma = strstr(bad, "0.75)),");
  CHECKED(comma != NULL);
  if (comma != NULL) {
    comma[6] = ' ';
    snprintf(expect, sizeof expect, "<config>:%d:", line_of(bad, "start_joints_deg"));
    EXPECT(REFLEX_STATUS_SCENARIO, expect, reflex_controller_new(bad, root, &c));
  }
  /* An unknown field, at the top and inside the task. */
  config_text(bad, sizeof bad, urdf_rel, "    robto: 1,\n");
  snprintf(expect, sizeof expect, "<config>:%d:|unknown field|robto", line_of(bad, "robto"));
  EXPECT(REFLEX_STATUS_SCENARIO, expect, reflex_controller_new(bad, root, &c));
  strcpy(bad, cfg);
  char *dwell = strstr(bad, "dwell:");
  CHECKED(dwell != NULL);
  if (dwell != NULL) {
    memcpy(dwell, "dwelt:", 6);
    snprintf(expect, sizeof expect, "<config>:%d:|dwelt", line_of(bad, "dwelt"));
    EXPECT(REFLEX_STATUS_SCENARIO, expect, reflex_controller_new(bad, root, &c));
  }
  /* A missing field. */
  strcpy(bad, cfg);
  char *period = strstr(bad, "    control_period: 0.01,\n");
  CHECKED(period != NULL);
  if (period != NULL) {
    memmove(period, period + strlen("    control_period: 0.01,\n"),
            strlen(period + strlen("    control_period: 0.01,\n")) + 1);
    EXPECT(REFLEX_STATUS_SCENARIO, "control_period", reflex_controller_new(bad, root, &c));
  }
  /* Values that parse but cannot be used name their field. */
  strcpy(bad, cfg);
  period = strstr(bad, "control_period: 0.01");
  if (period != NULL) {
    memcpy(period, "control_period: -1.0", 20);
    EXPECT(REFLEX_STATUS_SCENARIO, "control_period", reflex_controller_new(bad, root, &c));
  }
  strcpy(bad, cfg);
  char *rate = strstr(bad, "rate_hz: 30.0");
  if (rate != NULL) {
    memcpy(rate, "rate_hz: -3.0", 13);
    EXPECT(REFLEX_STATUS_SCENARIO, "rate_hz", reflex_controller_new(bad, root, &c));
  }
  strcpy(bad, cfg);
  char *wp = strstr(bad, "[28.6, 60.7, -11.3, 0.0, 40.6, 0.0]");
  if (wp != NULL) {
    memcpy(wp, "[28.6, 60.7, -11.3, 0.0, 40.6]     ", 35);
    EXPECT(REFLEX_STATUS_SCENARIO, "pick", reflex_controller_new(bad, root, &c));
  }

  /* A URDF found nowhere: the message names every path searched (the base folder and its
   * parents, then the current directory). */
  config_text(bad, sizeof bad, "no/such/arm.urdf", "");
  snprintf(expect, sizeof expect, "no/such/arm.urdf|searched|%s/no/such/arm.urdf", root);
  c = SENTINEL_CONTROLLER;
  EXPECT(REFLEX_STATUS_IO, expect, reflex_controller_new(bad, root, &c));
  CHECKED(c == NULL);
  EXPECT(REFLEX_STATUS_IO,
         "/nonexistent/base/no/such/arm.urdf|/nonexistent/no/such/arm.urdf|searched",
         reflex_controller_new(bad, "/nonexistent/base", &c));
  config_text(bad, sizeof bad, "/no/such/arm.urdf", "");
  EXPECT(REFLEX_STATUS_IO, "/no/such/arm.urdf", reflex_controller_new(bad, root, &c));
  CHECKED(c == NULL);

  /* After every refusal a good configuration still gives a controller. */
  c = NULL;
  OK(reflex_controller_new(cfg, root, &c));
  CHECKED(c != NULL);
  reflex_controller_free(c);
}

static void test_controller_open_refusals(void) {
  static char cfg[16384], bad[16384];
  char path[512], urdf[1024], expect[1024];
  reflex_controller *c = SENTINEL_CONTROLLER;
  EXPECT(REFLEX_STATUS_NULL_POINTER, "out", reflex_controller_open("/tmp/x.ron", NULL));
  EXPECT(REFLEX_STATUS_NULL_POINTER, "path", reflex_controller_open(NULL, &c));
  CHECKED(c == NULL);
  c = SENTINEL_CONTROLLER;
  EXPECT(REFLEX_STATUS_INVALID_UTF8, "path|UTF-8", reflex_controller_open(BAD_UTF8, &c));
  CHECKED(c == NULL);
  c = SENTINEL_CONTROLLER;
  EXPECT(REFLEX_STATUS_IO, "/no/such/controller.ron", reflex_controller_open("/no/such/controller.ron", &c));
  CHECKED(c == NULL);

  /* A file: paths resolve against its folder, and its errors name it. */
  snprintf(urdf, sizeof urdf, "%s/%s", root_dir(), urdf_rel);
  snprintf(path, sizeof path, "/tmp/reflex-test-controller-%ld.ron", (long)getpid());
  config_text(bad, sizeof bad, urdf, "    robto: 1,\n");
  write_file(path, bad);
  snprintf(expect, sizeof expect, "%s:%d:|robto", path, line_of(bad, "robto"));
  c = SENTINEL_CONTROLLER;
  EXPECT(REFLEX_STATUS_SCENARIO, expect, reflex_controller_open(path, &c));
  CHECKED(c == NULL);
  config_text(cfg, sizeof cfg, urdf, "");
  write_file(path, cfg);
  c = NULL;
  OK(reflex_controller_open(path, &c));
  CHECKED(c != NULL);
  size_t dof = 0;
  OK(reflex_controller_dof(c, &dof));
  CHECKED(dof == 6);
  reflex_controller_free(c);
  remove(path);
}

/* ---- a controller's arguments ---------------------------------------------------------- */

static void fill(float *depth, size_t n, float value) {
  for (size_t i = 0; i < n; i++) depth[i] = value;
}

static void test_controller_queries(reflex_controller *c) {
  const reflex_status NP = REFLEX_STATUS_NULL_POINTER;
  size_t n = 99;
  OK(reflex_controller_dof(c, &n));
  CHECKED(n == 6);
  EXPECT(NP, "out", reflex_controller_dof(c, NULL));
  reflex_state state = REFLEX_STATE_FAULT;
  OK(reflex_controller_state(c, &state));
  CHECKED(state == REFLEX_STATE_IDLE);
  EXPECT(NP, "out", reflex_controller_state(c, NULL));
  OK(reflex_controller_camera_count(c, &n));
  CHECKED(n == 1);
  EXPECT(NP, "out", reflex_controller_camera_count(c, NULL));

  n = 99;
  OK(reflex_controller_camera_index(c, "kinect", &n));
  CHECKED(n == 0);
  EXPECT(NP, "name", reflex_controller_camera_index(c, NULL, &n));
  EXPECT(NP, "out", reflex_controller_camera_index(c, "kinect", NULL));
  EXPECT(REFLEX_STATUS_INVALID_UTF8, "name|UTF-8", reflex_controller_camera_index(c, BAD_UTF8, &n));
  /* The refusal lists the cameras there are. */
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "nope|kinect", reflex_controller_camera_index(c, "nope", &n));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "kinect", reflex_controller_camera_index(c, "", &n));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "kinect", reflex_controller_camera_index(c, "Kinect", &n));
  CHECKED(n == 0); /* untouched by the refusals */

  uint32_t w = 0, h = 0;
  OK(reflex_controller_camera_size(c, 0, &w, &h));
  CHECKED(w == IMG_W && h == IMG_H);
  EXPECT(NP, "width", reflex_controller_camera_size(c, 0, NULL, &h));
  EXPECT(NP, "height", reflex_controller_camera_size(c, 0, &w, NULL));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 1|1 camera", reflex_controller_camera_size(c, 1, &w, &h));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera", reflex_controller_camera_size(c, SIZE_MAX, &w, &h));

  double q[MAX_DOF];
  for (int i = 0; i < MAX_DOF; i++) q[i] = 42.0;
  OK(reflex_controller_setpoint(c, q, 6));
  for (int i = 0; i < 6; i++) CHECKED(q[i] == 0.0); /* the task's start: quiet_cell's zeros */
  CHECKED(q[6] == 42.0);
  EXPECT(NP, "q", reflex_controller_setpoint(c, NULL, 6));
  EXPECT(NP, "q", reflex_controller_setpoint(c, NULL, 0));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "len is 5|6 joints", reflex_controller_setpoint(c, q, 5));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "len is 7", reflex_controller_setpoint(c, q, 7));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "len is 0", reflex_controller_setpoint(c, q, 0));

  /* No event yet: *available false, *out left alone, no JSON. */
  reflex_event ev, sentinel;
  memset(&ev, 0x5a, sizeof ev);
  memcpy(&sentinel, &ev, sizeof ev);
  bool available = true;
  EXPECT(NP, "out", reflex_controller_next_event(c, NULL, &available));
  EXPECT(NP, "available", reflex_controller_next_event(c, &ev, NULL));
  OK(reflex_controller_next_event(c, &ev, &available));
  CHECKED(!available);
  CHECKED(memcmp(&ev, &sentinel, sizeof ev) == 0);
  char buf[16] = "untouched";
  CHECKED(reflex_controller_event_json(c, NULL, 0) == 0);
  CHECKED(reflex_controller_event_json(c, buf, sizeof buf) == 0);
  CHECKED(buf[0] == '\0');
}

/* Bad baselines; none replaces anything. `frame` holds PIXELS values. */
static void refuse_baselines(reflex_controller *c, const float *frame, const double *joints) {
  const size_t dof = 6;
  double bad[MAX_DOF];
  memcpy(bad, joints, dof * sizeof *bad);
  EXPECT(REFLEX_STATUS_NULL_POINTER, "frames", reflex_controller_set_baseline(c, 0, NULL, 1, PIXELS, joints, dof));
  EXPECT(REFLEX_STATUS_NULL_POINTER, "joints", reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, NULL, dof));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "frame_count|values_per_frame|overflow",
         reflex_controller_set_baseline(c, 0, frame, SIZE_MAX, 2, joints, dof));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "overflow",
         reflex_controller_set_baseline(c, 0, frame, 2, SIZE_MAX / 2 + 1, joints, dof));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "overflow",
         reflex_controller_set_baseline(c, 0, NULL, SIZE_MAX, SIZE_MAX, NULL, 0));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "values_per_frame", reflex_controller_set_baseline(c, 0, frame, 1, 0, joints, dof));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "frame", reflex_controller_set_baseline(c, 0, frame, 0, PIXELS, joints, dof));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "frame", reflex_controller_set_baseline(c, 0, NULL, 0, PIXELS, joints, dof));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 1", reflex_controller_set_baseline(c, 1, frame, 1, PIXELS, joints, dof));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera", reflex_controller_set_baseline(c, SIZE_MAX, frame, 1, PIXELS, joints, dof));
  /* Frames of the wrong size. */
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "baseline|3391", reflex_controller_set_baseline(c, 0, frame, 1, PIXELS - 1, joints, dof));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "baseline", reflex_controller_set_baseline(c, 0, frame, 2, PIXELS / 2, joints, dof));
  /* Joints: the wrong count, NaN, infinite, outside the limits. */
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "joints|5", reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, joints, dof - 1));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "joints|7", reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, bad, dof + 1));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "joints", reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, NULL, 0));
  bad[3] = NAN;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "joint 3", reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, bad, dof));
  bad[3] = -INFINITY;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "joint 3", reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, bad, dof));
  bad[3] = 100.0;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "100", reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, bad, dof));
}

/* Bad joint states before and after a good one at `t` (`last`: the last good time, or NAN). */
static void refuse_joints(reflex_controller *c, double last, double t, const double *q, int after) {
  const size_t dof = 6;
  double bad[MAX_DOF];
  memcpy(bad, q, dof * sizeof *bad);
  bad[dof] = 0.0;
  if (!after) {
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "time|finite", reflex_controller_push_joints(c, NAN, q, dof));
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "time|finite", reflex_controller_push_joints(c, INFINITY, q, dof));
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "time|finite", reflex_controller_push_joints(c, -INFINITY, q, dof));
    EXPECT(REFLEX_STATUS_NULL_POINTER, "q", reflex_controller_push_joints(c, t, NULL, dof));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "5|6 joints", reflex_controller_push_joints(c, t, q, dof - 1));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "7|6 joints", reflex_controller_push_joints(c, t, bad, dof + 1));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "0|6 joints", reflex_controller_push_joints(c, t, NULL, 0));
    bad[2] = NAN;
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "joint 2", reflex_controller_push_joints(c, t, bad, dof));
    bad[2] = INFINITY;
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "joint 2", reflex_controller_push_joints(c, t, bad, dof));
    bad[2] = 100.0; /* outside the URDF limits */
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "100", reflex_controller_push_joints(c, t, bad, dof));
  }
  if (!isnan(last))
    EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "before the last", reflex_controller_push_joints(c, last - 0.001, q, dof));
  if (after) {
    EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "before the last", reflex_controller_push_joints(c, t - 0.001, q, dof));
    EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "before the last", reflex_controller_push_joints(c, -1e300, q, dof));
  }
}

/* Bad frames of camera `camera` arriving at `t` with stamp `stamp`; `cam_last`: the camera's
 * last stamp (NAN: none); `tick_last`: the last tick (NAN: none). `depth` has PIXELS + 1
 * values. */
static void refuse_frames(reflex_controller *c, size_t camera, double t, double stamp, double cam_last,
                          double tick_last, const float *depth) {
  bool accepted = true;
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 1", reflex_controller_push_frame(c, 1, t, stamp, depth, PIXELS, &accepted));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera", reflex_controller_push_frame(c, SIZE_MAX, t, stamp, depth, PIXELS, &accepted));
  EXPECT(REFLEX_STATUS_NULL_POINTER, "depth", reflex_controller_push_frame(c, camera, t, stamp, NULL, PIXELS, &accepted));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "finite", reflex_controller_push_frame(c, camera, NAN, stamp, depth, PIXELS, &accepted));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "finite", reflex_controller_push_frame(c, camera, t, NAN, depth, PIXELS, &accepted));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "finite", reflex_controller_push_frame(c, camera, INFINITY, stamp, depth, PIXELS, &accepted));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "finite", reflex_controller_push_frame(c, camera, t, -INFINITY, depth, PIXELS, &accepted));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "finite", reflex_controller_push_frame(c, camera, INFINITY, INFINITY, depth, PIXELS, &accepted));
  /* A stamp after its arrival. */
  EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "after its arrival", reflex_controller_push_frame(c, camera, t, t + 0.25, depth, PIXELS, &accepted));
  /* A stamp older than the camera's last. */
  if (!isnan(cam_last))
    EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "before the camera's last",
           reflex_controller_push_frame(c, camera, t, cam_last - 0.005, depth, PIXELS, &accepted));
  /* An arrival before the last tick (with a stamp neither after it nor before the camera's last). */
  if (!isnan(tick_last)) {
    double arrival = tick_last - 0.001;
    double s = isnan(cam_last) ? arrival - 0.01 : cam_last;
    if (s <= arrival)
      EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "before the last tick",
             reflex_controller_push_frame(c, camera, arrival, s, depth, PIXELS, &accepted));
    else
      EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "camera", reflex_controller_push_frame(c, camera, arrival, s, depth, PIXELS, &accepted));
  }
  CHECKED(accepted); /* untouched by the refusals */
}

/* Frames of the wrong size: refused with WRONG_LENGTH. `depth` has PIXELS + 1 values. */
static void refuse_frame_sizes(reflex_controller *c, size_t camera, double t, double stamp, const float *depth) {
  bool accepted = true;
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "3391|3392", reflex_controller_push_frame(c, camera, t, stamp, depth, PIXELS - 1, &accepted));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "3393|3392", reflex_controller_push_frame(c, camera, t, stamp, depth, PIXELS + 1, &accepted));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "3392", reflex_controller_push_frame(c, camera, t, stamp, NULL, 0, &accepted));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "3392", reflex_controller_push_frame(c, camera, t, stamp, depth, 1, NULL));
  CHECKED(accepted);
}

/* Bad ticks at `t` (`last`: the last tick, or NAN); `setpoint` has MAX_DOF values. */
static void refuse_ticks(reflex_controller *c, double last, double t, double *setpoint, int after) {
  reflex_command cmd;
  memset(&cmd, 0x5a, sizeof cmd);
  reflex_command sentinel = cmd;
  if (!after) {
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "tick time|finite", reflex_controller_tick(c, NAN, &cmd, setpoint, 6));
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "tick time|finite", reflex_controller_tick(c, INFINITY, &cmd, setpoint, 6));
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "tick time|finite", reflex_controller_tick(c, -INFINITY, &cmd, NULL, 0));
    EXPECT(REFLEX_STATUS_NULL_POINTER, "out", reflex_controller_tick(c, t, NULL, setpoint, 6));
    EXPECT(REFLEX_STATUS_NULL_POINTER, "setpoint", reflex_controller_tick(c, t, &cmd, NULL, 6));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "setpoint_len is 5|6 joints", reflex_controller_tick(c, t, &cmd, setpoint, 5));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "setpoint_len is 7", reflex_controller_tick(c, t, &cmd, setpoint, 7));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "setpoint_len is 0", reflex_controller_tick(c, t, &cmd, setpoint, 0));
  }
  if (!isnan(last)) {
    EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "not after the last tick", reflex_controller_tick(c, last, &cmd, setpoint, 6));
    EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "not after the last tick", reflex_controller_tick(c, last - 1.0, &cmd, NULL, 0));
  }
  if (after) {
    EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "not after the last tick", reflex_controller_tick(c, t, &cmd, setpoint, 6));
    EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "not after the last tick", reflex_controller_tick(c, t - 0.005, &cmd, setpoint, 6));
  }
  CHECKED(memcmp(&cmd, &sentinel, sizeof cmd) == 0); /* no refusal wrote *out */
}

/* The order rules on a controller of its own, with the messages that name them. */
static void test_controller_order_rules(void) {
  reflex_controller *c = config_controller();
  if (c == NULL) return;
  test_controller_queries(c);
  static float frame[PIXELS + 1];
  fill(frame, PIXELS + 1, 2.0f); /* a wall 2 m away */
  double q[MAX_DOF] = {0}, setpoint[MAX_DOF] = {0};

  refuse_baselines(c, frame, q);
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "no baseline yet|set one first",
         reflex_controller_add_baseline_view(c, 0, frame, 1, PIXELS, q, 6));
  OK(reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, q, 6));
  OK(reflex_controller_set_baseline(c, 0, frame, 1, PIXELS, q, 6)); /* replaces it */
  refuse_baselines(c, frame, q);
  /* A view at another pose adds to it; the refusals of set_baseline hold for views too. */
  double other[MAX_DOF] = {0.3, -0.2, 0.4, 0.0, 0.2, 0.0};
  OK(reflex_controller_add_baseline_view(c, 0, frame, 1, PIXELS, other, 6));
  EXPECT(REFLEX_STATUS_NULL_POINTER, "frames", reflex_controller_add_baseline_view(c, 0, NULL, 1, PIXELS, other, 6));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "frame", reflex_controller_add_baseline_view(c, 0, frame, 0, PIXELS, other, 6));
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "overflow",
         reflex_controller_add_baseline_view(c, 0, frame, SIZE_MAX, 2, other, 6));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 1", reflex_controller_add_baseline_view(c, 1, frame, 1, PIXELS, other, 6));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "baseline", reflex_controller_add_baseline_view(c, 0, frame, 1, PIXELS - 1, other, 6));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "joints|5", reflex_controller_add_baseline_view(c, 0, frame, 1, PIXELS, other, 5));
  other[3] = NAN;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "joint 3", reflex_controller_add_baseline_view(c, 0, frame, 1, PIXELS, other, 6));

  refuse_joints(c, NAN, 1.0, q, 0);
  OK(reflex_controller_push_joints(c, 1.0, q, 6));
  refuse_joints(c, NAN, 1.0, q, 1);
  OK(reflex_controller_push_joints(c, 1.0, q, 6)); /* the same time again is not backwards */

  bool accepted = false;
  refuse_frames(c, 0, 1.0, 0.98, NAN, NAN, frame);
  refuse_frame_sizes(c, 0, 1.0, 0.98, frame);
  OK(reflex_controller_push_frame(c, 0, 1.0, 0.98, frame, PIXELS, &accepted));
  CHECKED(accepted);
  refuse_frames(c, 0, 1.0, 0.99, 0.98, NAN, frame);
  EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "0.97|before the camera's last|0.98",
         reflex_controller_push_frame(c, 0, 1.0, 0.97, frame, PIXELS, &accepted));
  EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "1.5|after its arrival",
         reflex_controller_push_frame(c, 0, 1.0, 1.5, frame, PIXELS, &accepted));
  OK(reflex_controller_push_frame(c, 0, 1.0, 1.0, frame, PIXELS, NULL)); /* accepted may be NULL */

  refuse_ticks(c, NAN, 1.0, setpoint, 0);
  reflex_command cmd;
  OK(reflex_controller_tick(c, 1.0, &cmd, setpoint, 6));
  CHECKED(cmd.t == 1.0);
  refuse_ticks(c, 1.0, 1.0, setpoint, 1);
  EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "1|not after the last tick", reflex_controller_tick(c, 1.0, &cmd, NULL, 0));
  /* A frame arriving before the last tick. */
  EXPECT(REFLEX_STATUS_OUT_OF_ORDER, "0.999|before the last tick",
         reflex_controller_push_frame(c, 0, 0.999, 0.999, frame, PIXELS, &accepted));
  OK(reflex_controller_tick(c, 1.01, &cmd, NULL, 0)); /* NULL with 0 skips the setpoint */
  CHECKED(cmd.t == 1.01);
  reflex_controller_free(c);
}

/* ---- a simulator's arguments ----------------------------------------------------------- */

static void test_sim_open_refusals(void) {
  char path[1024], bad_path[512], expect[1024];
  scenario_path(path, sizeof path);
  reflex_sim_options o = small_options();
  reflex_sim *sim = SENTINEL_SIM;
  EXPECT(REFLEX_STATUS_NULL_POINTER, "out", reflex_sim_open(path, &o, NULL));
  EXPECT(REFLEX_STATUS_NULL_POINTER, "scenario_path", reflex_sim_open(NULL, &o, &sim));
  CHECKED(sim == NULL);
  sim = SENTINEL_SIM;
  EXPECT(REFLEX_STATUS_INVALID_UTF8, "scenario_path|UTF-8", reflex_sim_open(BAD_UTF8, &o, &sim));
  CHECKED(sim == NULL);
  sim = SENTINEL_SIM;
  EXPECT(REFLEX_STATUS_IO, "/no/such/scenario.ron", reflex_sim_open("/no/such/scenario.ron", &o, &sim));
  CHECKED(sim == NULL);

  snprintf(bad_path, sizeof bad_path, "/tmp/reflex-test-controller-%ld-scenario.ron", (long)getpid());
  write_file(bad_path, "(\n  name: \"x\",\n  robto: 1,\n)\n");
  snprintf(expect, sizeof expect, "%s:3:|robto", bad_path);
  sim = SENTINEL_SIM;
  EXPECT(REFLEX_STATUS_SCENARIO, expect, reflex_sim_open(bad_path, &o, &sim));
  CHECKED(sim == NULL);
  remove(bad_path);

  /* Options: both sizes or neither, durations and rates finite and not negative. */
  reflex_sim_options b = o;
  b.camera_height = 0;
  sim = SENTINEL_SIM;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "camera_width|camera_height|64 x 0", reflex_sim_open(path, &b, &sim));
  CHECKED(sim == NULL);
  b = o;
  b.camera_width = 0;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "camera_height|0 x 53", reflex_sim_open(path, &b, &sim));
  b = o;
  b.duration = -1.0;
  sim = SENTINEL_SIM;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "duration|-1", reflex_sim_open(path, &b, &sim));
  CHECKED(sim == NULL);
  b.duration = NAN;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "duration", reflex_sim_open(path, &b, &sim));
  b.duration = INFINITY;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "duration", reflex_sim_open(path, &b, &sim));
  b = o;
  b.max_camera_rate_hz = -5.0;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "max_camera_rate_hz", reflex_sim_open(path, &b, &sim));
  b.max_camera_rate_hz = NAN;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "max_camera_rate_hz", reflex_sim_open(path, &b, &sim));
  b.max_camera_rate_hz = INFINITY;
  EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "max_camera_rate_hz", reflex_sim_open(path, &b, &sim));
  CHECKED(sim == NULL);

  /* NULL options: the scenario's own settings. */
  sim = NULL;
  OK(reflex_sim_open(path, NULL, &sim));
  CHECKED(sim != NULL);
  if (sim != NULL) {
    reflex_sim_info info;
    uint32_t w = 0, h = 0;
    OK(reflex_sim_get_info(sim, &info));
    CHECKED(info.total_steps == 1200 && info.seed == 1 && info.camera_count == 1);
    OK(reflex_sim_camera_size(sim, 0, &w, &h));
    CHECKED(w == 512 && h == 424);
  }
  reflex_sim_free(sim);
}

static void test_sim_queries(reflex_sim *sim) {
  const reflex_status NP = REFLEX_STATUS_NULL_POINTER;
  reflex_sim_info info;
  EXPECT(NP, "out", reflex_sim_get_info(sim, NULL));
  OK(reflex_sim_get_info(sim, &info));
  CHECKED(info.dof == 6 && info.camera_count == 1 && info.total_steps == 50 && info.seed == 1);
  CHECKED(fabs(info.time_step - 0.01) < 1e-12);

  double q[MAX_DOF];
  for (int i = 0; i < MAX_DOF; i++) q[i] = 42.0;
  EXPECT(NP, "q", reflex_sim_start_joints(sim, NULL, 6));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "q|len is 5|6", reflex_sim_start_joints(sim, q, 5));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "len is 7", reflex_sim_start_joints(sim, q, 7));
  EXPECT(REFLEX_STATUS_WRONG_LENGTH, "len is 0", reflex_sim_start_joints(sim, q, 0));
  CHECKED(q[0] == 42.0);
  OK(reflex_sim_start_joints(sim, q, 6));
  for (int i = 0; i < 6; i++) CHECKED(q[i] == 0.0);

  char name[16];
  size_t name_len = 0;
  EXPECT(NP, "name_len", reflex_sim_camera_name(sim, 0, name, sizeof name, NULL));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 1|1 camera", reflex_sim_camera_name(sim, 1, name, sizeof name, &name_len));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera", reflex_sim_camera_name(sim, SIZE_MAX, name, sizeof name, &name_len));
  OK(reflex_sim_camera_name(sim, 0, NULL, 0, &name_len)); /* the size only */
  CHECKED(name_len == 6);
  name_len = 0;
  OK(reflex_sim_camera_name(sim, 0, NULL, sizeof name, &name_len));
  CHECKED(name_len == 6);
  memset(name, 'x', sizeof name);
  OK(reflex_sim_camera_name(sim, 0, name, 3, &name_len)); /* truncated */
  CHECKED(name_len == 6 && strcmp(name, "ki") == 0);
  OK(reflex_sim_camera_name(sim, 0, name, sizeof name, &name_len));
  CHECKED(name_len == 6 && strcmp(name, "kinect") == 0);

  uint32_t w = 0, h = 0;
  EXPECT(NP, "width", reflex_sim_camera_size(sim, 0, NULL, &h));
  EXPECT(NP, "height", reflex_sim_camera_size(sim, 0, &w, NULL));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 1", reflex_sim_camera_size(sim, 1, &w, &h));
  EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera", reflex_sim_camera_size(sim, SIZE_MAX, &w, &h));
  OK(reflex_sim_camera_size(sim, 0, &w, &h));
  CHECKED(w == IMG_W && h == IMG_H);

  EXPECT(NP, "out", reflex_controller_from_scenario(sim, NULL));
  EXPECT(NP, "available", reflex_sim_next_event(sim, NULL));
}

/* Bad calls of one step: `phase` 0 before begin_step, 1 after it (before set_joints), 2 after
 * the capture that delivered `count` frames, 3 before end_step. */
static void refuse_sim(reflex_sim *sim, int phase, size_t count, const double *q, float *depth) {
  const reflex_status NP = REFLEX_STATUS_NULL_POINTER;
  double bad[MAX_DOF];
  memcpy(bad, q, 6 * sizeof *bad);
  bad[6] = 0.0;
  size_t camera = 77;
  double stamp = -7.0;
  if (phase == 0) {
    EXPECT(NP, "t", reflex_sim_begin_step(sim, NULL));
    test_sim_queries(sim);
    EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "delivery|the last capture delivered",
           reflex_sim_delivered(sim, count, &camera, &stamp, NULL, 0));
  }
  if (phase == 1) {
    EXPECT(NP, "q", reflex_sim_set_joints(sim, NULL, 6));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "5 joint values|6", reflex_sim_set_joints(sim, q, 5));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "7 joint values", reflex_sim_set_joints(sim, bad, 7));
    EXPECT(REFLEX_STATUS_WRONG_LENGTH, "0 joint values", reflex_sim_set_joints(sim, NULL, 0));
    bad[4] = NAN;
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "not finite", reflex_sim_set_joints(sim, bad, 6));
    bad[4] = -INFINITY;
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "not finite", reflex_sim_set_joints(sim, bad, 6));
    bad[4] = 100.0;
    EXPECT(REFLEX_STATUS_INVALID_ARGUMENT, "100|outside", reflex_sim_set_joints(sim, bad, 6));
    /* begin_step cleared the last step's deliveries. */
    EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "delivery 0", reflex_sim_delivered(sim, 0, &camera, &stamp, NULL, 0));
  }
  if (phase == 1 || phase == 3) {
    EXPECT(NP, "count", reflex_sim_capture(sim, NULL));
  }
  if (phase == 2) {
    EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "delivery|delivered", reflex_sim_delivered(sim, count, &camera, &stamp, NULL, 0));
    EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "delivery", reflex_sim_delivered(sim, count + 1, &camera, &stamp, depth, PIXELS));
    EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "delivery", reflex_sim_delivered(sim, SIZE_MAX, &camera, &stamp, NULL, 0));
    EXPECT(NP, "camera", reflex_sim_delivered(sim, 0, NULL, &stamp, NULL, 0));
    EXPECT(NP, "stamp", reflex_sim_delivered(sim, 0, &camera, NULL, NULL, 0));
    if (count > 0) {
      EXPECT(NP, "depth", reflex_sim_delivered(sim, 0, &camera, &stamp, NULL, PIXELS));
      EXPECT(REFLEX_STATUS_WRONG_LENGTH, "depth|3391|3392", reflex_sim_delivered(sim, 0, &camera, &stamp, depth, PIXELS - 1));
      EXPECT(REFLEX_STATUS_WRONG_LENGTH, "depth|3393", reflex_sim_delivered(sim, 0, &camera, &stamp, depth, PIXELS + 1));
      EXPECT(REFLEX_STATUS_WRONG_LENGTH, "depth|len is 0|3392", reflex_sim_delivered(sim, 0, &camera, &stamp, depth, 0));
    }
    CHECKED(camera == 77 && stamp == -7.0); /* no refusal wrote them */
  }
  if (phase == 3) {
    EXPECT(NP, "out", reflex_sim_end_step(sim, NULL));
    EXPECT(NP, "available", reflex_sim_next_event(sim, NULL));
  }
}

/* ---- the loop: a clean run against runs with bad calls injected ---------------------- */

enum {
  INJ_SIM = 1 << 0,
  INJ_JOINTS = 1 << 1,
  INJ_FRAMES = 1 << 2,
  INJ_TICK = 1 << 3,
  INJ_QUERIES = 1 << 4,
  INJ_BASELINE = 1 << 5,
  INJ_FRAME_SIZE = 1 << 6,
};
#define INJ_PURE (INJ_SIM | INJ_JOINTS | INJ_FRAMES | INJ_TICK | INJ_QUERIES | INJ_BASELINE)

static const char *injection_name(unsigned inject) {
  switch (inject) {
  case INJ_SIM: return "simulator calls";
  case INJ_JOINTS: return "joint states";
  case INJ_FRAMES: return "frames";
  case INJ_TICK: return "ticks";
  case INJ_QUERIES: return "queries and events";
  case INJ_BASELINE: return "baselines";
  case INJ_FRAME_SIZE: return "frames of the wrong size";
  default: return "all refusals";
  }
}

static char *json_buf = NULL;
static size_t json_cap = 0;

static const char *fetch_json(size_t (*get)(void *, char *, size_t), void *object) {
  size_t n = get(object, NULL, 0);
  if (n + 1 > json_cap) {
    json_cap = 2 * (n + 1);
    json_buf = realloc(json_buf, json_cap);
    if (json_buf == NULL) abort();
  }
  size_t m = get(object, json_buf, json_cap);
  CHECKED(m == n && strlen(json_buf) == n);
  return json_buf;
}

static size_t sim_json(void *s, char *b, size_t l) { return reflex_sim_event_json((reflex_sim *)s, b, l); }
static size_t controller_json(void *c, char *b, size_t l) {
  return reflex_controller_event_json((reflex_controller *)c, b, l);
}

static void drain_sim(reflex_sim *sim, text *trace, unsigned inject) {
  for (;;) {
    bool available = false;
    if (inject & INJ_SIM) EXPECT(REFLEX_STATUS_NULL_POINTER, "available", reflex_sim_next_event(sim, NULL));
    if (!OK(reflex_sim_next_event(sim, &available)) || !available) return;
    const char *json = fetch_json(sim_json, sim);
    if (inject & INJ_SIM) {
      char small[6];
      CHECKED(reflex_sim_event_json(sim, small, sizeof small) == strlen(json));
      CHECKED(strlen(small) == (strlen(json) < 5 ? strlen(json) : 5));
    }
    text_add(trace, "sim %s\n", json);
  }
}

static void drain_controller(reflex_controller *c, text *trace, unsigned inject) {
  for (;;) {
    reflex_event e;
    bool available = false;
    if (inject & INJ_QUERIES) {
      EXPECT(REFLEX_STATUS_NULL_POINTER, "out", reflex_controller_next_event(c, NULL, &available));
      EXPECT(REFLEX_STATUS_NULL_POINTER, "available", reflex_controller_next_event(c, &e, NULL));
    }
    if (!OK(reflex_controller_next_event(c, &e, &available)) || !available) return;
    const char *json = fetch_json(controller_json, c);
    if (inject & INJ_QUERIES) {
      char small[6];
      CHECKED(reflex_controller_event_json(c, small, sizeof small) == strlen(json));
      CHECKED(strlen(small) == (strlen(json) < 5 ? strlen(json) : 5));
    }
    if (e.kind == REFLEX_EVENT_KIND_STATE_CHANGED) {
      char reason[128];
      snprintf(reason, sizeof reason, "\"reason\":\"%s\"", reflex_reason_name((uint32_t)e.reason));
      CHECKED(strstr(json, reason) != NULL);
      CHECKED(strstr(json, "\"event\":\"state_changed\"") != NULL);
    }
    text_add(trace, "controller %s | kind %d t %.17g from %d to %d reason %d min %.17g scale %.17g wp %u n %llu\n",
             json, (int)e.kind, e.t, (int)e.from, (int)e.to, (int)e.reason, e.min_distance, e.speed_scale,
             e.waypoint, (unsigned long long)e.count);
  }
}

static void trace_command(text *trace, const reflex_command *m, const double *setpoint) {
  const reflex_separation *s = &m->separation;
  text_add(trace,
           "tick t %.17g state %d reason %d scale %.17g target %.17g stop %d new %d detour %d done %d "
           "min %.17g sep %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g setpoint",
           m->t, (int)m->state, (int)m->reason, m->speed_scale, m->target_scale, m->stop, m->new_path,
           m->on_detour, m->task_done, m->min_distance, s->valid, s->s_p, s->s_h, s->s_r, s->s_s, s->c,
           s->z_d, s->z_r, s->obstacle_speed, s->robot_speed);
  for (int i = 0; i < 6; i++) text_add(trace, " %.17g", setpoint[i]);
  text_add(trace, "\n");
}

/* The good queries of the injection runs: answers equal to what the loop knows. */
static void check_queries(reflex_controller *c, const reflex_command *cmd, const double *setpoint) {
  size_t n = 0;
  reflex_state state;
  uint32_t w = 0, h = 0;
  double q[MAX_DOF];
  OK(reflex_controller_dof(c, &n));
  CHECKED(n == 6);
  OK(reflex_controller_state(c, &state));
  CHECKED(state == cmd->state);
  OK(reflex_controller_camera_count(c, &n));
  CHECKED(n == 1);
  OK(reflex_controller_camera_index(c, "kinect", &n));
  CHECKED(n == 0);
  OK(reflex_controller_camera_size(c, 0, &w, &h));
  CHECKED(w == IMG_W && h == IMG_H);
  OK(reflex_controller_setpoint(c, q, 6));
  CHECKED(memcmp(q, setpoint, 6 * sizeof *q) == 0);
}

/* One run of the whole loop (as host_loop.c). `from_config`: the controller comes from
 * configuration text and takes its baseline from the first delivered frame, else from
 * reflex_controller_from_scenario. Every event, frame verdict, command and setpoint goes to
 * `trace`. Returns 0 when the run could not be set up. */
static int run_loop(int from_config, unsigned inject, text *trace) {
  reflex_sim *sim = small_sim();
  if (sim == NULL) return 0;
  reflex_sim_info info;
  reflex_controller *c = NULL;
  if (!OK(reflex_sim_get_info(sim, &info))) goto fail;
  CHECKED(info.dof == 6);
  if (from_config) {
    c = config_controller();
  } else {
    OK(reflex_controller_from_scenario(sim, &c));
  }
  if (c == NULL) goto fail;

  static float depth[PIXELS + 1], baseline[PIXELS + 1];
  double q[MAX_DOF] = {0}, setpoint[MAX_DOF] = {0};
  double last_tick = NAN, last_joint = NAN, cam_last = NAN;
  OK(reflex_controller_setpoint(c, q, 6));
  drain_sim(sim, trace, inject);
  fill(baseline, PIXELS + 1, 2.0f);

  reflex_ground_truth truth;
  memset(&truth, 0, sizeof truth);
  int steps = 0, accepted_frames = 0;
  size_t delivered = 0;
  while (!truth.done && steps < 1000) {
    double t = -1.0;
    if (inject & INJ_SIM) refuse_sim(sim, 0, delivered, q, depth);
    if (!OK(reflex_sim_begin_step(sim, &t))) break;
    steps++;
    if (inject & INJ_SIM) refuse_sim(sim, 1, 0, q, depth);
    OK(reflex_sim_set_joints(sim, q, 6));
    delivered = 0;
    OK(reflex_sim_capture(sim, &delivered));
    if (inject & INJ_SIM) refuse_sim(sim, 2, delivered, q, depth);
    drain_sim(sim, trace, inject);

    if (inject & INJ_BASELINE) refuse_baselines(c, baseline, q);
    if (from_config && steps == 1) {
      /* The empty cell with the robot at its start: the baseline. */
      size_t camera = 9;
      double stamp = 0.0;
      CHECKED(delivered == 1);
      OK(reflex_sim_delivered(sim, 0, &camera, &stamp, baseline, PIXELS));
      CHECKED(camera == 0);
      OK(reflex_controller_set_baseline(c, 0, baseline, 1, PIXELS, q, 6));
      if (inject & INJ_BASELINE) refuse_baselines(c, baseline, q);
    }

    if (inject & INJ_JOINTS) refuse_joints(c, last_joint, t, q, 0);
    OK(reflex_controller_push_joints(c, t, q, 6));
    last_joint = t;
    if (inject & INJ_JOINTS) refuse_joints(c, last_joint, t, q, 1);

    for (size_t k = 0; k < delivered; k++) {
      size_t camera = 9;
      double stamp = NAN;
      uint32_t w = 0, h = 0;
      OK(reflex_sim_delivered(sim, k, &camera, &stamp, NULL, 0));
      OK(reflex_sim_camera_size(sim, camera, &w, &h));
      CHECKED((size_t)w * h == PIXELS);
      OK(reflex_sim_delivered(sim, k, &camera, &stamp, depth, PIXELS));
      CHECKED(camera == 0 && stamp <= t);
      if (inject & INJ_FRAMES) refuse_frames(c, camera, t, stamp, cam_last, last_tick, depth);
      if (inject & INJ_FRAME_SIZE) refuse_frame_sizes(c, camera, t, stamp, depth);
      bool accepted = false;
      OK(reflex_controller_push_frame(c, camera, t, stamp, depth, PIXELS, &accepted));
      cam_last = stamp;
      accepted_frames += accepted;
      text_add(trace, "frame camera %zu t %.17g stamp %.17g accepted %d\n", camera, t, stamp, accepted);
      if (inject & INJ_FRAMES) refuse_frames(c, camera, t, stamp, cam_last, last_tick, depth);
    }

    if (inject & INJ_TICK) refuse_ticks(c, last_tick, t, setpoint, 0);
    reflex_command cmd;
    if (!OK(reflex_controller_tick(c, t, &cmd, setpoint, 6))) break;
    last_tick = t;
    trace_command(trace, &cmd, setpoint);
    if (inject & INJ_TICK) refuse_ticks(c, last_tick, t, setpoint, 1);
    if (inject & INJ_QUERIES) {
      check_queries(c, &cmd, setpoint);
      size_t n = 0;
      uint32_t w = 0, h = 0;
      double sp[MAX_DOF];
      EXPECT(REFLEX_STATUS_NULL_POINTER, "out", reflex_controller_dof(c, NULL));
      EXPECT(REFLEX_STATUS_NULL_POINTER, "out", reflex_controller_state(c, NULL));
      EXPECT(REFLEX_STATUS_NULL_POINTER, "out", reflex_controller_camera_count(c, NULL));
      EXPECT(REFLEX_STATUS_NULL_POINTER, "name", reflex_controller_camera_index(c, NULL, &n));
      EXPECT(REFLEX_STATUS_INVALID_UTF8, "name", reflex_controller_camera_index(c, BAD_UTF8, &n));
      EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "nope|kinect", reflex_controller_camera_index(c, "nope", &n));
      EXPECT(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 1", reflex_controller_camera_size(c, 1, &w, &h));
      EXPECT(REFLEX_STATUS_NULL_POINTER, "width", reflex_controller_camera_size(c, 0, NULL, &h));
      EXPECT(REFLEX_STATUS_NULL_POINTER, "q", reflex_controller_setpoint(c, NULL, 6));
      EXPECT(REFLEX_STATUS_WRONG_LENGTH, "len", reflex_controller_setpoint(c, sp, 5));
      check_queries(c, &cmd, setpoint);
    }
    drain_controller(c, trace, inject);

    if (inject & INJ_SIM) refuse_sim(sim, 3, delivered, q, depth);
    if (!OK(reflex_sim_end_step(sim, &truth))) break;
    text_add(trace, "truth t %.17g step %llu min %.17g contacts %llu done %d\n", truth.time,
             (unsigned long long)truth.step, truth.min_distance, (unsigned long long)truth.contacts, truth.done);
    drain_sim(sim, trace, inject);
    memcpy(q, setpoint, 6 * sizeof *q);
  }
  CHECKED(steps == 50);
  CHECKED(accepted_frames >= 10);
  CHECKED(truth.contacts == 0);

  /* After the last step: OUT_OF_RANGE, and the simulation still answers. */
  double t = -1.0;
  EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "after the last", reflex_sim_begin_step(sim, &t));
  EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "after the last", reflex_sim_begin_step(sim, &t));
  OK(reflex_sim_get_info(sim, &info));
  CHECKED(info.total_steps == 50);
  drain_sim(sim, trace, inject);

  reflex_controller_free(c);
  reflex_sim_free(sim);
  return 1;
fail:
  reflex_controller_free(c);
  reflex_sim_free(sim);
  return 0;
}

static void compare_runs(int from_config, const text *clean, unsigned inject) {
  text injected = {0};
  if (run_loop(from_config, inject, &injected)) {
    char what[160];
    snprintf(what, sizeof what, "%s controller, %s injected", from_config ? "configured" : "scenario",
             injection_name(inject));
    int same = strcmp(text_str(clean), text_str(&injected)) == 0;
    if (!same) report_difference(what, clean, &injected);
    CHECKED(same);
    /* All together differ: find which. */
    if (!same && inject == INJ_PURE) {
      for (unsigned bit = INJ_SIM; bit <= INJ_BASELINE; bit <<= 1) compare_runs(from_config, clean, bit);
    }
  }
  text_free(&injected);
}

static void test_refused_calls_change_nothing(int from_config) {
  text clean = {0};
  if (!run_loop(from_config, 0, &clean)) {
    CHECKED(!"the clean run");
    return;
  }
  /* The run does something: the controller starts, and frames are seen. */
  CHECKED(strstr(text_str(&clean), "\"event\":\"state_changed\"") != NULL);
  CHECKED(strstr(text_str(&clean), "\"reason\":\"start\"") != NULL);
  CHECKED(strstr(text_str(&clean), "accepted 1") != NULL);
  /* The same inputs give the same run, bit for bit. */
  text again = {0};
  if (run_loop(from_config, 0, &again)) {
    int same = strcmp(text_str(&clean), text_str(&again)) == 0;
    if (!same) report_difference("two clean runs", &clean, &again);
    CHECKED(same);
  }
  text_free(&again);
  compare_runs(from_config, &clean, INJ_PURE);
  /* Frames of the wrong size are refused (WRONG_LENGTH, checked in refuse_frame_sizes) and,
     since issue 15, also fault their camera until a good frame comes (a protective stop, see
     crates/simulator/tests/fault_table.rs): the run with them must go on, not stay the same. */
  if (!from_config) {
    text injected = {0};
    CHECKED(run_loop(from_config, INJ_FRAME_SIZE, &injected));
    CHECKED(strstr(text_str(&injected), "accepted 1") != NULL);
    text_free(&injected);
  }
  text_free(&clean);
}

/* Calls in an odd order or after the end: never a crash or a panic. */
static void test_sim_odd_orders(void) {
  reflex_sim *sim = small_sim();
  if (sim == NULL) return;
  size_t count = 0, camera = 0;
  double stamp = 0.0, t = 0.0, q[MAX_DOF] = {0};
  reflex_ground_truth truth;
  EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "delivery 0", reflex_sim_delivered(sim, 0, &camera, &stamp, NULL, 0));
  reflex_status s = reflex_sim_end_step(sim, &truth); /* before any step */
  CHECKED(s != REFLEX_STATUS_PANIC && s != REFLEX_STATUS_INTERNAL);
  s = reflex_sim_capture(sim, &count); /* before any step */
  CHECKED(s != REFLEX_STATUS_PANIC && s != REFLEX_STATUS_INTERNAL);
  OK(reflex_sim_begin_step(sim, &t));
  OK(reflex_sim_capture(sim, &count));
  s = reflex_sim_capture(sim, &count); /* twice */
  CHECKED(s != REFLEX_STATUS_PANIC && s != REFLEX_STATUS_INTERNAL);
  OK(reflex_sim_end_step(sim, &truth));
  s = reflex_sim_end_step(sim, &truth); /* twice */
  CHECKED(s != REFLEX_STATUS_PANIC && s != REFLEX_STATUS_INTERNAL);
  while (reflex_sim_begin_step(sim, &t) == REFLEX_STATUS_OK) {
  }
  EXPECT(REFLEX_STATUS_OUT_OF_RANGE, "after the last", reflex_sim_begin_step(sim, &t));
  /* After the end the rest still answers. */
  OK(reflex_sim_set_joints(sim, q, 6));
  s = reflex_sim_capture(sim, &count);
  CHECKED(s != REFLEX_STATUS_PANIC && s != REFLEX_STATUS_INTERNAL);
  s = reflex_sim_end_step(sim, &truth);
  CHECKED(s != REFLEX_STATUS_PANIC && s != REFLEX_STATUS_INTERNAL);
  reflex_sim_info info;
  OK(reflex_sim_get_info(sim, &info));
  reflex_controller *c = NULL;
  OK(reflex_controller_from_scenario(sim, &c));
  CHECKED(c != NULL);
  reflex_controller_free(c);
  reflex_sim_free(sim);
}

/* A panic inside a controller or a simulation is caught (PANIC, with its message); the
 * object then refuses every call with POISONED and a message, frees cleanly, and other
 * objects are untouched. */
static void test_calls_after_a_panic(void) {
  reflex_sim *sim = small_sim();
  reflex_sim *other = small_sim();
  CHECKED(sim != NULL && other != NULL);
  if (sim == NULL || other == NULL) {
    reflex_sim_free(sim);
    reflex_sim_free(other);
    return;
  }
  reflex_controller *c = NULL;
  OK(reflex_controller_from_scenario(sim, &c));
  EXPECT(REFLEX_STATUS_PANIC, "panic inside Reflex|reflex_controller_debug_panic", reflex_controller_debug_panic(c));
  size_t n = 0, camera = 0;
  double t = 0.0, stamp = 0.0;
  double q[MAX_DOF] = {0};
  float depth[PIXELS];
  fill(depth, PIXELS, 2.0f);
  uint32_t w = 0, h = 0;
  reflex_state state;
  reflex_command cmd;
  reflex_event event;
  bool more = false;
  const char *poisoned = "panicked in an earlier call|free it";
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_dof(c, &n));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_state(c, &state));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_camera_count(c, &n));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_camera_index(c, "kinect", &n));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_camera_size(c, 0, &w, &h));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_set_baseline(c, 0, depth, 1, PIXELS, q, 6));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_push_joints(c, 0.01, q, 6));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_push_frame(c, 0, 0.01, 0.01, depth, PIXELS, NULL));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_tick(c, 0.01, &cmd, q, 6));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_setpoint(c, q, 6));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_next_event(c, &event, &more));
  reflex_controller_free(c);

  EXPECT(REFLEX_STATUS_PANIC, "reflex_sim_debug_panic", reflex_sim_debug_panic(sim));
  reflex_sim_info info;
  reflex_ground_truth truth;
  char name[64];
  reflex_controller *c2 = (reflex_controller *)1;
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_get_info(sim, &info));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_start_joints(sim, q, 6));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_camera_name(sim, 0, name, sizeof name, &n));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_camera_size(sim, 0, &w, &h));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_controller_from_scenario(sim, &c2));
  CHECKED(c2 == NULL);
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_begin_step(sim, &t));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_set_joints(sim, q, 6));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_capture(sim, &n));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_delivered(sim, 0, &camera, &stamp, NULL, 0));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_end_step(sim, &truth));
  EXPECT(REFLEX_STATUS_POISONED, poisoned, reflex_sim_next_event(sim, &more));
  reflex_sim_free(sim);

  /* The other simulation was never touched: it still steps. */
  OK(reflex_sim_begin_step(other, &t));
  OK(reflex_sim_end_step(other, &truth));
  reflex_sim_free(other);
}

int main(void) {
  verbose = getenv("REFLEX_TEST_VERBOSE") != NULL;
  test_names();
  test_free_null_and_json_of_null();
  test_null_handles();
  test_controller_new_refusals();
  test_controller_open_refusals();
  test_controller_order_rules();
  test_sim_open_refusals();
  {
    reflex_sim *sim = small_sim();
    if (sim != NULL) test_sim_queries(sim);
    reflex_sim_free(sim);
  }
  test_sim_odd_orders();
  test_refused_calls_change_nothing(0);
  test_refused_calls_change_nothing(1);
  test_calls_after_a_panic();
  free(json_buf);
  if (failures) {
    fprintf(stderr, "test_controller: %d of %d check(s) failed\n", failures, checks);
    return 1;
  }
  printf("test_controller: all checks passed (%d checks)\n", checks);
  return 0;
}
