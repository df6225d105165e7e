/* A minimal Reflex host: load a robot, add a camera, read depth frames from disk, capture a
 * baseline, process frames and print the reports.
 *
 *   host --urdf FILE --camera W,H,FOV_DEG,radial|planar --pose M00,...,M33
 *        --baseline FILE.f32 --frame FILE.f32 [--frame ...]
 *   host --self-test URDF [SCENARIO]
 *        (writes its own frames to a temporary folder and runs them; then runs the scenario,
 *         if given, through a session to its end)
 *
 * Depth files are raw little-endian float32 metres, row-major (what `reflex render --raw`
 * writes). Build against an installed Reflex:
 *
 *   cc -std=c11 -o host host.c $(pkg-config --cflags --libs reflex) -lm
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <reflex.h>

static int fail(const char *what, reflex_status status) {
  char msg[1024];
  reflex_last_error(msg, sizeof msg);
  fprintf(stderr, "host: %s: %s: %s\n", what, reflex_status_name(status), msg);
  return 1;
}

static float *read_depth(const char *path, size_t expected) {
  FILE *f = fopen(path, "rb");
  if (f == NULL) {
    fprintf(stderr, "host: cannot open %s\n", path);
    return NULL;
  }
  float *depth = malloc(expected * sizeof *depth);
  size_t got = depth ? fread(depth, sizeof *depth, expected, f) : 0;
  int extra = fgetc(f) != EOF;
  fclose(f);
  if (got != expected || extra) {
    fprintf(stderr, "host: %s does not hold exactly %zu float32 values\n", path, expected);
    free(depth);
    return NULL;
  }
  return depth;
}

static int write_depth(const char *path, const float *depth, size_t n) {
  FILE *f = fopen(path, "wb");
  if (f == NULL) return 0;
  size_t put = fwrite(depth, sizeof *depth, n, f);
  return fclose(f) == 0 && put == n;
}

static int parse_numbers(const char *text, double *out, int count) {
  char *end;
  for (int i = 0; i < count; i++) {
    out[i] = strtod(text, &end);
    if (end == text) return 0;
    text = end;
    if (i + 1 < count) {
      if (*text != ',') return 0;
      text++;
    }
  }
  return *text == '\0';
}

static const char *state_name(reflex_detection s) {
  return s == REFLEX_DETECTION_COLLISION ? "collision" : s == REFLEX_DETECTION_NEAR_MISS ? "near_miss" : "clear";
}

/* Runs the engine on files; returns 0 on success. */
static int run(const char *urdf, reflex_camera camera, const char *baseline, const char **frames, int nframes,
               int *near_misses) {
  reflex_engine_config config;
  reflex_engine_config_default(&config);
  config.urdf_path = urdf;
  reflex_engine *engine = NULL;
  reflex_status s = reflex_engine_new(&config, &engine);
  if (s != REFLEX_STATUS_OK) return fail("loading the robot", s);
  int rc = 0;
  uint32_t id = 0;
  size_t n = (size_t)camera.width * camera.height;
  float *depth = NULL;
  if ((s = reflex_engine_add_camera(engine, &camera, &id)) != REFLEX_STATUS_OK) {
    rc = fail("adding the camera", s);
    goto done;
  }
  if ((depth = read_depth(baseline, n)) == NULL) {
    rc = 1;
    goto done;
  }
  if ((s = reflex_engine_capture_baseline(engine, id, depth, n)) != REFLEX_STATUS_OK) {
    rc = fail("capturing the baseline", s);
    goto done;
  }
  for (int i = 0; i < nframes; i++) {
    free(depth);
    if ((depth = read_depth(frames[i], n)) == NULL) {
      rc = 1;
      goto done;
    }
    reflex_report r;
    if ((s = reflex_engine_process_frame(engine, id, depth, n, &r)) != REFLEX_STATUS_OK) {
      rc = fail(frames[i], s);
      goto done;
    }
    char link[64] = "-";
    if (r.link_index >= 0) reflex_engine_link_name(engine, (size_t)r.link_index, link, sizeof link);
    printf("%s: %s, %zu points -> %zu after robot filter -> %zu after static filter -> %zu obstacle points; "
           "min distance %.4f m (%s), %.3f ms\n",
           frames[i], state_name(r.state), r.points_generated, r.after_robot_filter, r.after_static_filter,
           r.obstacle_points, r.min_distance, link, r.seconds * 1e3);
    if (r.state != REFLEX_DETECTION_CLEAR) (*near_misses)++;
  }
done:
  free(depth);
  reflex_engine_free(engine);
  return rc;
}

/* The camera of the self test: 160 x 120, 60 degrees across, planar, 2.5 m above the floor. */
static reflex_camera self_test_camera(void) {
  reflex_camera c;
  memset(&c, 0, sizeof c);
  c.width = 160;
  c.height = 120;
  c.fov_deg = 60.0;
  c.fov_axis = REFLEX_FOV_AXIS_HORIZONTAL;
  c.depth_kind = REFLEX_DEPTH_KIND_PLANAR;
  c.min_range = 0.3;
  c.max_range = 5.0;
  double pose[16] = {1, 0, 0, 0.3, 0, -1, 0, 0, 0, 0, -1, 2.5, 0, 0, 0, 1};
  memcpy(c.camera_to_world, pose, sizeof pose);
  return c;
}

/* Runs a scenario file through a session to its end and prints where it stands. */
static int run_session(const char *scenario) {
  reflex_session *session = NULL;
  reflex_status s = reflex_session_open(scenario, &session);
  if (s != REFLEX_STATUS_OK) return fail("opening the scenario", s);
  reflex_session_status st;
  int stops = 0, last_state = -1;
  do {
    if ((s = reflex_session_step(session, &st)) != REFLEX_STATUS_OK) {
      reflex_session_free(session);
      return fail("stepping the scenario", s);
    }
    if ((int)st.state != last_state && st.state == REFLEX_STATE_STOPPING) stops++;
    last_state = (int)st.state;
  } while (!st.done);
  printf("%s: %.2f s in %llu steps, final state %d, %d stop(s), %llu contact step(s), "
         "closest true distance now %.3f m\n",
         scenario, st.time, (unsigned long long)st.step, (int)st.state, stops, (unsigned long long)st.contacts,
         st.true_min_distance);
  reflex_session_free(session);
  return 0;
}

static int self_test(const char *urdf) {
  reflex_camera c = self_test_camera();
  size_t n = (size_t)c.width * c.height;
  float *depth = malloc(n * sizeof *depth);
  if (depth == NULL) return 1;
  for (size_t i = 0; i < n; i++) depth[i] = 2.5f; /* the floor */
  char base[] = "/tmp/reflex-host-baseline.f32", frame[] = "/tmp/reflex-host-frame.f32";
  int ok = write_depth(base, depth, n);
  /* A 10 cm object 5 cm above the arm's wrist at its zero pose. */
  double f = (c.width / 2.0) / tan(30.0 * 3.14159265358979323846 / 180.0);
  double cx = (c.width - 1) / 2.0, cy = (c.height - 1) / 2.0, d = 2.5 - 0.85;
  for (uint32_t v = 0; v < c.height; v++)
    for (uint32_t u = 0; u < c.width; u++) {
      double xw = 0.3 + (v - cy) / f * d, yw = -((cx - u) / f * d);
      if (fabs(xw - 0.45) <= 0.05 && fabs(yw) <= 0.05) depth[v * c.width + u] = (float)d;
    }
  ok = ok && write_depth(frame, depth, n);
  free(depth);
  if (!ok) {
    fprintf(stderr, "host: cannot write the self-test frames to /tmp\n");
    return 1;
  }
  const char *frames[] = {base, frame};
  int near = 0;
  int rc = run(urdf, c, base, frames, 2, &near);
  remove(base);
  remove(frame);
  if (rc == 0 && near != 1) {
    fprintf(stderr, "host: self test expected exactly one near miss, got %d\n", near);
    rc = 1;
  }
  if (rc == 0) printf("host: self test passed (reflex %s, ABI %u)\n", reflex_version(), reflex_abi_version());
  return rc;
}

int main(int argc, char **argv) {
  if (reflex_abi_version() != REFLEX_ABI_VERSION) {
    fprintf(stderr, "host: built for ABI %d, library has %u\n", REFLEX_ABI_VERSION, reflex_abi_version());
    return 1;
  }
  if ((argc == 3 || argc == 4) && strcmp(argv[1], "--self-test") == 0) {
    int rc = self_test(argv[2]);
    if (rc == 0 && argc == 4) rc = run_session(argv[3]);
    return rc;
  }

  const char *urdf = NULL, *baseline = NULL, *frames[64];
  int nframes = 0;
  reflex_camera c;
  memset(&c, 0, sizeof c);
  int have_camera = 0, have_pose = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (strcmp(argv[i], "--urdf") == 0) {
      urdf = argv[i + 1];
    } else if (strcmp(argv[i], "--baseline") == 0) {
      baseline = argv[i + 1];
    } else if (strcmp(argv[i], "--frame") == 0 && nframes < 64) {
      frames[nframes++] = argv[i + 1];
    } else if (strcmp(argv[i], "--camera") == 0) {
      unsigned w, h;
      double fov;
      char kind[16];
      have_camera = sscanf(argv[i + 1], "%u,%u,%lf,%15s", &w, &h, &fov, kind) == 4;
      c.width = w;
      c.height = h;
      c.fov_deg = fov;
      c.fov_axis = REFLEX_FOV_AXIS_DIAGONAL;
      c.depth_kind = strcmp(kind, "planar") == 0 ? REFLEX_DEPTH_KIND_PLANAR : REFLEX_DEPTH_KIND_RADIAL;
    } else if (strcmp(argv[i], "--pose") == 0) {
      have_pose = parse_numbers(argv[i + 1], c.camera_to_world, 16);
    } else {
      fprintf(stderr, "host: unknown option %s\n", argv[i]);
      return 2;
    }
  }
  if (urdf == NULL || baseline == NULL || nframes == 0 || !have_camera || !have_pose) {
    fprintf(stderr, "usage: host --urdf FILE --camera W,H,FOV_DEG,radial|planar --pose M00,...,M33 "
                    "--baseline FILE.f32 --frame FILE.f32 [--frame ...]\n       host --self-test URDF [SCENARIO]\n");
    return 2;
  }
  int near = 0;
  return run(urdf, c, baseline, frames, nframes, &near);
}
