/* Threading contract: distinct engines may run in parallel threads; each engine is used by one
 * thread at a time. Four threads each own an engine and process frames concurrently, and must
 * all get the same answers as a single thread does. */
#include <pthread.h>

#include "common.h"

#define THREADS 4
#define FRAMES 20

struct job {
  int index;
  int ok;
  double min_distance;
};

static void *worker(void *arg) {
  struct job *job = arg;
  job->ok = 0;
  reflex_engine *engine = new_engine();
  if (engine == NULL) return NULL;
  reflex_camera c = down_camera();
  uint32_t id;
  static _Thread_local float depth[CAM_W * CAM_H];
  int good = reflex_engine_add_camera(engine, &c, &id) == REFLEX_STATUS_OK;
  floor_frame(depth);
  good = good && reflex_engine_capture_baseline(engine, id, depth, CAM_W * CAM_H) == REFLEX_STATUS_OK;
  add_patch(depth, 0.45, 0.0, 0.85, 0.10);
  for (int f = 0; good && f < FRAMES; f++) {
    reflex_report report;
    good = reflex_engine_process_frame(engine, id, depth, CAM_W * CAM_H, &report) == REFLEX_STATUS_OK;
    good = good && report.state == REFLEX_DETECTION_NEAR_MISS;
    job->min_distance = report.min_distance;
  }
  /* A failure on this thread leaves its message on this thread only. */
  reflex_engine_set_joint_positions(engine, NULL, 6);
  good = good && last_error_contains("positions");
  reflex_engine_free(engine);
  job->ok = good;
  return NULL;
}

int main(void) {
  pthread_t threads[THREADS];
  struct job jobs[THREADS];
  for (int i = 0; i < THREADS; i++) {
    jobs[i].index = i;
    CHECK(pthread_create(&threads[i], NULL, worker, &jobs[i]) == 0);
  }
  for (int i = 0; i < THREADS; i++) pthread_join(threads[i], NULL);
  for (int i = 0; i < THREADS; i++) {
    CHECK(jobs[i].ok);
    CHECK(jobs[i].min_distance == jobs[0].min_distance); /* bit for bit */
  }
  /* The main thread's last error is untouched by the workers' failures. */
  CHECK(reflex_last_error(NULL, 0) == 0);
  if (failures) {
    fprintf(stderr, "test_threads: %d check(s) failed\n", failures);
    return 1;
  }
  printf("test_threads: %d engines in parallel agree\n", THREADS);
  return 0;
}
