/*
 * host_loop: a host that runs its own robot and Reflex's reactive controller, taking its depth
 * frames from Reflex's virtual cameras (reflex_sim_*).
 *
 *   host_loop SCENARIO.ron EVENTS.jsonl [--size WxH] [--rate HZ] [--duration S]
 *
 * Per control period: the simulator moves its obstacles; the host's robot stands at the last
 * setpoint (an ideal position-controlled arm: it reaches each setpoint within the period,
 * checked against the joint speed the period allows); the virtual cameras render it; the
 * host pushes its joint state and every delivered frame into the controller, ticks it, and
 * takes the setpoint for the next period. Every event of the simulator and of the controller
 * goes to EVENTS.jsonl in the order `reflex run` writes them, so the two files are equal for
 * the same scenario, seed and options. Prints the ground truth at the end; exits 0 when the
 * run had no contact, 3 when it had one, 1 on an error.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "reflex.h"

static int fail(const char *what, reflex_status status) {
    char message[1024];
    reflex_last_error(message, sizeof message);
    fprintf(stderr, "host_loop: %s: %s: %s\n", what, reflex_status_name((uint32_t)status), message);
    return 1;
}

#define CHECK(call, what)                                                                    \
    do {                                                                                     \
        reflex_status s_ = (call);                                                           \
        if (s_ != REFLEX_STATUS_OK) {                                                        \
            code = fail(what, s_);                                                           \
            goto done;                                                                       \
        }                                                                                    \
    } while (0)

/* Writes every pending simulator event to `out`. */
static reflex_status write_sim_events(reflex_sim *sim, FILE *out, char **buf, size_t *cap) {
    for (;;) {
        bool available = false;
        reflex_status s = reflex_sim_next_event(sim, &available);
        if (s != REFLEX_STATUS_OK || !available) return s;
        size_t n = reflex_sim_event_json(sim, NULL, 0);
        if (n + 1 > *cap) {
            *cap = 2 * (n + 1);
            *buf = realloc(*buf, *cap);
            if (!*buf) return REFLEX_STATUS_INTERNAL;
        }
        reflex_sim_event_json(sim, *buf, *cap);
        fprintf(out, "%s\n", *buf);
    }
}

/* Writes every pending controller event to `out`. */
static reflex_status write_controller_events(reflex_controller *c, FILE *out, char **buf, size_t *cap,
                                             uint64_t *stops) {
    for (;;) {
        reflex_event event;
        bool available = false;
        reflex_status s = reflex_controller_next_event(c, &event, &available);
        if (s != REFLEX_STATUS_OK || !available) return s;
        if (event.kind == REFLEX_EVENT_KIND_STATE_CHANGED && event.to == REFLEX_STATE_STOPPING) {
            (*stops)++;
            fprintf(stderr, "host_loop: t = %.2f s: stopping (%s), measured %.3f m\n", event.t,
                    reflex_reason_name((uint32_t)event.reason), event.min_distance);
        }
        size_t n = reflex_controller_event_json(c, NULL, 0);
        if (n + 1 > *cap) {
            *cap = 2 * (n + 1);
            *buf = realloc(*buf, *cap);
            if (!*buf) return REFLEX_STATUS_INTERNAL;
        }
        reflex_controller_event_json(c, *buf, *cap);
        fprintf(out, "%s\n", *buf);
    }
}

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: host_loop SCENARIO.ron EVENTS.jsonl [--size WxH] [--rate HZ] [--duration S]\n");
        return 1;
    }
    reflex_sim_options options;
    memset(&options, 0, sizeof options); /* zero: the scenario's settings */
    for (int i = 3; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--size") == 0) {
            if (sscanf(argv[i + 1], "%ux%u", &options.camera_width, &options.camera_height) != 2) {
                fprintf(stderr, "host_loop: --size takes WxH, e.g. 128x106\n");
                return 1;
            }
        } else if (strcmp(argv[i], "--rate") == 0) {
            options.max_camera_rate_hz = atof(argv[i + 1]);
        } else if (strcmp(argv[i], "--duration") == 0) {
            options.duration = atof(argv[i + 1]);
        } else {
            fprintf(stderr, "host_loop: unknown option %s\n", argv[i]);
            return 1;
        }
    }

    int code = 0;
    reflex_sim *sim = NULL;
    reflex_controller *controller = NULL;
    double *q = NULL, *setpoint = NULL;
    float *depth = NULL;
    char *json = NULL;
    size_t json_cap = 0;
    FILE *out = fopen(argv[2], "w");
    if (!out) {
        perror(argv[2]);
        return 1;
    }

    CHECK(reflex_sim_open(argv[1], &options, &sim), "opening the scenario");
    reflex_sim_info info;
    CHECK(reflex_sim_get_info(sim, &info), "reading the scenario");
    CHECK(reflex_controller_from_scenario(sim, &controller), "creating the controller");

    size_t max_pixels = 0;
    for (size_t c = 0; c < info.camera_count; c++) {
        uint32_t w = 0, h = 0;
        CHECK(reflex_sim_camera_size(sim, c, &w, &h), "reading a camera");
        if ((size_t)w * h > max_pixels) max_pixels = (size_t)w * h;
    }
    q = calloc(info.dof, sizeof *q);
    setpoint = calloc(info.dof, sizeof *setpoint);
    depth = calloc(max_pixels ? max_pixels : 1, sizeof *depth);
    if (!q || !setpoint || !depth) {
        fprintf(stderr, "host_loop: out of memory\n");
        code = 1;
        goto done;
    }
    /* The host's robot starts where the task starts. */
    CHECK(reflex_controller_setpoint(controller, q, info.dof), "reading the start");
    CHECK(write_sim_events(sim, out, &json, &json_cap), "reading events");

    reflex_ground_truth truth;
    memset(&truth, 0, sizeof truth);
    double worst_true = INFINITY;
    uint64_t stops = 0;
    while (!truth.done) {
        double t = 0.0;
        CHECK(reflex_sim_begin_step(sim, &t), "stepping");
        CHECK(reflex_sim_set_joints(sim, q, info.dof), "placing the robot");
        size_t delivered = 0;
        CHECK(reflex_sim_capture(sim, &delivered), "capturing");
        CHECK(write_sim_events(sim, out, &json, &json_cap), "reading events");

        CHECK(reflex_controller_push_joints(controller, t, q, info.dof), "pushing joints");
        for (size_t k = 0; k < delivered; k++) {
            size_t camera = 0;
            double stamp = 0.0;
            uint32_t w = 0, h = 0;
            CHECK(reflex_sim_delivered(sim, k, &camera, &stamp, NULL, 0), "reading a frame");
            CHECK(reflex_sim_camera_size(sim, camera, &w, &h), "reading a camera");
            CHECK(reflex_sim_delivered(sim, k, &camera, &stamp, depth, (size_t)w * h), "reading a frame");
            CHECK(reflex_controller_push_frame(controller, camera, t, stamp, depth, (size_t)w * h, NULL),
                  "pushing a frame");
        }
        reflex_command command;
        CHECK(reflex_controller_tick(controller, t, &command, setpoint, info.dof), "ticking");
        CHECK(write_controller_events(controller, out, &json, &json_cap, &stops), "reading events");

        CHECK(reflex_sim_end_step(sim, &truth), "measuring");
        CHECK(write_sim_events(sim, out, &json, &json_cap), "reading events");
        if (truth.min_distance < worst_true) worst_true = truth.min_distance;

        /* The host's robot: a position-controlled arm that reaches the setpoint in one period. */
        memcpy(q, setpoint, info.dof * sizeof *q);
    }
    reflex_state state = REFLEX_STATE_IDLE;
    CHECK(reflex_controller_state(controller, &state), "reading the state");
    printf("host_loop: %llu steps, %.2f s, contacts %llu, closest true distance %.3f m, %llu stops, final state %s\n",
           (unsigned long long)truth.step, truth.time, (unsigned long long)truth.contacts, worst_true,
           (unsigned long long)stops, reflex_state_name((uint32_t)state));
    code = truth.contacts == 0 ? 0 : 3;

done:
    if (out) fclose(out);
    free(json);
    free(depth);
    free(setpoint);
    free(q);
    reflex_controller_free(controller);
    reflex_sim_free(sim);
    return code;
}
