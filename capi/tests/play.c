/* Plays bundles through the C API and walks every error path (run by tests/c_api.rs):
 *
 *   play GOAL_BUNDLE OBSTACLE_BUNDLE PATH_BUNDLE BAD_BUNDLES_DIR GOALS
 *
 * BAD_BUNDLES_DIR holds damaged copies of the goal bundle: damaged/ (a byte of the motion
 * flipped), version/ (a manifest of another version), truncated/ (policy.onnx cut short).
 * Prints one line per part and exits non-zero if any check failed. With --roots (see
 * roots() below) it prints the root path of a walk through given goals instead. */
#include "mmrl.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0;

#define CHECK(cond, ...)                                                  \
    do {                                                                  \
        if (!(cond)) {                                                    \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);          \
            fprintf(stderr, __VA_ARGS__);                                 \
            fputc('\n', stderr);                                          \
            failures++;                                                   \
        }                                                                 \
    } while (0)

static uint64_t rng_state = 7;

/* Uniform in [0, 1): a PCG-style LCG, so the goals are the same on every machine. */
static float uniform(void) {
    rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
    return (float)((rng_state >> 40) / 16777216.0);
}

static int unit(const float *q) {
    float n = sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    return fabsf(n - 1.0f) < 1e-4f;
}

typedef int (*GetPose)(MmrlCharacter *, float *, float *, float *, float *, size_t);

/* Checks the pose now, as shown and as interpolated: finite, unit quaternions. */
static void check_pose(MmrlCharacter *c, size_t joints, float *rotations, float *translations) {
    GetPose getters[2] = {mmrl_get_pose, mmrl_get_interpolated_pose};
    for (int g = 0; g < 2; g++) {
        float position[3], rotation[4];
        CHECK(getters[g](c, position, rotation, rotations, translations, joints) == MMRL_OK,
              "get_pose (%d): %s", g, mmrl_last_error(c));
        CHECK(isfinite(position[0]) && isfinite(position[2]), "root not finite");
        CHECK(unit(rotation), "root rotation not unit");
        for (size_t j = 0; j < joints; j++) {
            CHECK(unit(rotations + 4 * j), "joint %zu rotation not unit", j);
            CHECK(isfinite(translations[3 * j]), "joint %zu translation not finite", j);
        }
    }
}

/* A game rendering at 120 Hz: the pose shown changes on one frame in four, the interpolated
 * pose on every one, in steps no larger than half the shown pose's jumps. */
static void render_faster(MmrlCharacter *c) {
    size_t joints = mmrl_joint_count(c);
    float *rotations = malloc(4 * joints * sizeof(float));
    float shown[3], smooth[3], last_shown[3], last_smooth[3], r[4];
    CHECK(mmrl_reset(c, 0.0f, 0.0f, 0.0f, -1) == MMRL_OK, "reset: %s", mmrl_last_error(c));
    CHECK(mmrl_set_goal(c, 0.0f, 9.0f) == MMRL_OK, "set_goal: %s", mmrl_last_error(c));
    int still_shown = 0, still_smooth = 0, steps = 0;
    float largest_shown = 0.0f, largest_smooth = 0.0f;
    for (int frame = 0; frame < 120 * 3; frame++) {
        CHECK(mmrl_step(c, 1.0f / 120.0f) == MMRL_OK, "step: %s", mmrl_last_error(c));
        mmrl_get_pose(c, shown, r, rotations, NULL, joints);
        mmrl_get_interpolated_pose(c, smooth, r, rotations, NULL, joints);
        if (frame >= 120) { /* walking by then */
            float ds = hypotf(shown[0] - last_shown[0], shown[2] - last_shown[2]);
            float di = hypotf(smooth[0] - last_smooth[0], smooth[2] - last_smooth[2]);
            still_shown += ds < 1e-5f;
            still_smooth += di < 1e-5f;
            largest_shown = fmaxf(largest_shown, ds);
            largest_smooth = fmaxf(largest_smooth, di);
            steps++;
        }
        memcpy(last_shown, shown, sizeof shown);
        memcpy(last_smooth, smooth, sizeof smooth);
    }
    printf("120 Hz: the pose shown stood still on %d of %d frames, the interpolated on %d; "
           "largest move %.4f vs %.4f m\n",
           still_shown, steps, still_smooth, largest_shown, largest_smooth);
    CHECK(still_shown >= steps * 7 / 10, "the pose shown moved on %d of %d frames",
          steps - still_shown, steps);
    CHECK(still_smooth == 0, "the interpolated pose stood still on %d frames", still_smooth);
    CHECK(largest_smooth <= 0.5f * largest_shown, "interpolated moves of %f m", largest_smooth);
    free(rotations);
}

/* Walks to `goals` goals drawn like the goal task's (within 10 m, at least 1 m away), each
 * from a reset at the origin with a random heading; returns how many were reached. */
static int play_goals(MmrlCharacter *c, int goals) {
    size_t joints = mmrl_joint_count(c);
    float *rotations = malloc(4 * joints * sizeof(float));
    float *translations = malloc(3 * joints * sizeof(float));
    int reached = 0;
    double seconds = 0.0;
    for (int i = 0; i < goals; i++) {
        float heading = uniform() * 6.2831853f - 3.1415927f;
        float x, z;
        do {
            x = uniform() * 20.0f - 10.0f;
            z = uniform() * 20.0f - 10.0f;
        } while (x * x + z * z < 1.0f);
        CHECK(mmrl_reset(c, 0.0f, 0.0f, heading, -1) == MMRL_OK, "reset: %s", mmrl_last_error(c));
        CHECK(mmrl_set_goal(c, x, z) == MMRL_OK, "set_goal: %s", mmrl_last_error(c));
        MmrlState s;
        for (int frame = 0; frame < 60 * 60; frame++) {
            CHECK(mmrl_step(c, 1.0f / 60.0f) == MMRL_OK, "step: %s", mmrl_last_error(c));
            if (frame % 15 == 0) {
                check_pose(c, joints, rotations, translations);
            }
            mmrl_get_state(c, &s);
            if (!s.has_goal) {
                break;
            }
        }
        /* The goal is cleared with the frame shown that reaches it. */
        int reported = !s.has_goal && s.goals_reached == 1;
        float dx = s.root_x - x, dz = s.root_z - z;
        if (reported && dx * dx + dz * dz < 0.25f) {
            reached++;
        }
        seconds += s.time_s;
    }
    printf("goal task: %d of %d goals reached, %.0f s played\n", reached, goals, seconds);
    free(rotations);
    free(translations);
    return reached;
}

static void expect_refused(const char *dir, const char *words) {
    char error[512];
    MmrlCharacter *c = mmrl_create(dir, error, sizeof error);
    CHECK(c == NULL, "%s loaded", dir);
    CHECK(strstr(error, words) != NULL, "%s: the error \"%s\" does not say \"%s\"", dir, error, words);
    mmrl_destroy(c);
}

static void bad_bundles(const char *bad) {
    char path[1024];
    expect_refused(NULL, "NULL");
    snprintf(path, sizeof path, "%s/missing", bad);
    expect_refused(path, "manifest.json");
    snprintf(path, sizeof path, "%s/damaged", bad);
    expect_refused(path, "motion.safetensors: is damaged");
    snprintf(path, sizeof path, "%s/version", bad);
    expect_refused(path, "version");
    snprintf(path, sizeof path, "%s/truncated", bad);
    expect_refused(path, "policy.onnx");
    /* A short error buffer is cut, and terminated; no buffer at all is fine. */
    char tiny[8];
    snprintf(path, sizeof path, "%s/missing", bad);
    CHECK(mmrl_create(path, tiny, sizeof tiny) == NULL && strlen(tiny) == 7, "tiny buffer");
    CHECK(mmrl_create(path, NULL, 0) == NULL, "no buffer");
    printf("bad bundles: refused with their reasons\n");
}

static void null_handle(void) {
    float f[16] = {0};
    MmrlState s;
    MmrlBox b = {0};
    CHECK(mmrl_reset(NULL, 0, 0, 0, -1) == MMRL_NULL_HANDLE, "reset");
    CHECK(mmrl_set_goal(NULL, 1, 1) == MMRL_NULL_HANDLE, "set_goal");
    CHECK(mmrl_clear_goal(NULL) == MMRL_NULL_HANDLE, "clear_goal");
    CHECK(mmrl_set_path(NULL, f, 2, 1.0f) == MMRL_NULL_HANDLE, "set_path");
    CHECK(mmrl_set_boxes(NULL, &b, 1) == MMRL_NULL_HANDLE, "set_boxes");
    CHECK(mmrl_step(NULL, 0.1f) == MMRL_NULL_HANDLE, "step");
    CHECK(mmrl_observe(NULL, f, 16) == MMRL_NULL_HANDLE, "observe");
    CHECK(mmrl_step_with_action(NULL, f, 12) == MMRL_NULL_HANDLE, "step_with_action");
    CHECK(mmrl_get_pose(NULL, f, f, f, f, 1) == MMRL_NULL_HANDLE, "get_pose");
    CHECK(mmrl_get_interpolated_pose(NULL, f, f, f, f, 1) == MMRL_NULL_HANDLE,
          "get_interpolated_pose");
    CHECK(mmrl_get_state(NULL, &s) == MMRL_NULL_HANDLE, "get_state");
    CHECK(mmrl_observation_size(NULL) == 0 && mmrl_action_size(NULL) == 0, "sizes");
    CHECK(mmrl_joint_count(NULL) == 0 && mmrl_joint_name(NULL, 0) == NULL, "joints");
    CHECK(mmrl_joint_parent(NULL, 0) == -2, "parent");
    CHECK(strlen(mmrl_last_error(NULL)) > 0, "last_error");
    mmrl_destroy(NULL);
    printf("NULL handle: every call refuses\n");
}

/* Every refusal of a live handle, which stays usable after each. */
static void misuse(MmrlCharacter *c) {
    size_t n = mmrl_observation_size(c), a = mmrl_action_size(c), joints = mmrl_joint_count(c);
    float obs[64], action[12] = {0}, p[3], r[4];
    float *rotations = malloc(4 * joints * sizeof(float));
    MmrlBox wall = {0.0f, 3.0f, 2.0f, 0.2f, 1.5707964f, 0.0f, 0.0f};
    CHECK(n == 17 && a == 12, "sizes %zu %zu", n, a);
    CHECK(mmrl_step(c, -0.1f) == MMRL_ERROR && strstr(mmrl_last_error(c), "dt"), "negative dt");
    CHECK(mmrl_step(c, NAN) == MMRL_ERROR, "NaN dt");
    CHECK(mmrl_step(c, 5.0f) == MMRL_ERROR, "dt of 5 s");
    CHECK(mmrl_reset(c, NAN, 0, 0, -1) == MMRL_ERROR, "NaN reset");
    CHECK(mmrl_reset(c, 0, 0, 0, 1000000000) == MMRL_ERROR &&
              strstr(mmrl_last_error(c), "frame"), "frame out of range");
    CHECK(mmrl_set_goal(c, INFINITY, 0) == MMRL_ERROR, "infinite goal");
    CHECK(mmrl_set_boxes(c, &wall, 1) == MMRL_ERROR &&
              strstr(mmrl_last_error(c), "no obstacles"), "boxes for the goal task");
    CHECK(mmrl_set_path(c, action, 2, 1.0f) == MMRL_ERROR &&
              strstr(mmrl_last_error(c), "follows no path"), "a path for the goal task");
    CHECK(mmrl_observe(c, obs, n + 1) == MMRL_ERROR, "observe length");
    CHECK(mmrl_observe(c, NULL, n) == MMRL_ERROR, "observe NULL");
    CHECK(mmrl_step_with_action(c, action, a - 1) == MMRL_ERROR, "action length");
    CHECK(mmrl_step_with_action(c, NULL, a) == MMRL_ERROR, "action NULL");
    action[3] = NAN;
    CHECK(mmrl_step_with_action(c, action, a) == MMRL_ERROR, "NaN action");
    action[3] = 0.0f;
    CHECK(mmrl_get_pose(c, p, r, rotations, NULL, joints + 1) == MMRL_ERROR, "pose joints");
    CHECK(mmrl_get_pose(c, NULL, r, rotations, NULL, joints) == MMRL_ERROR, "pose NULL");
    CHECK(mmrl_get_interpolated_pose(c, p, r, rotations, NULL, joints + 1) == MMRL_ERROR &&
              strstr(mmrl_last_error(c), "get_interpolated_pose"), "interpolated joints");
    CHECK(mmrl_get_interpolated_pose(c, p, r, NULL, NULL, joints) == MMRL_ERROR &&
              strstr(mmrl_last_error(c), "local_rotations"), "interpolated NULL");
    CHECK(mmrl_get_state(c, NULL) == MMRL_ERROR, "state NULL");
    CHECK(mmrl_joint_name(c, joints) == NULL && mmrl_joint_parent(c, joints) == -2, "joint range");
    CHECK(mmrl_joint_name(c, 0) != NULL && mmrl_joint_parent(c, 0) == -1, "top joint");
    /* Still usable: the engine's own policy step (here a zero action) moves the clock. */
    MmrlState s;
    CHECK(mmrl_reset(c, 0, 0, 0, -1) == MMRL_OK, "reset after errors: %s", mmrl_last_error(c));
    CHECK(mmrl_observe(c, obs, n) == MMRL_OK, "observe: %s", mmrl_last_error(c));
    CHECK(mmrl_step_with_action(c, action, a) == MMRL_OK, "step_with_action: %s", mmrl_last_error(c));
    mmrl_get_state(c, &s);
    CHECK(fabs(s.time_s - 0.2) < 1e-3, "one control step is 0.2 s, got %f", s.time_s);
    free(rotations);
    printf("misuse: every bad argument refused, the handle still plays\n");
}

/* The obstacle policy between a wall and its goal, far from the origin: the wall is the
 * level (handed over once), a drifting box is handed in every control step. */
static void obstacles(const char *bundle) {
    char error[512];
    MmrlCharacter *c = mmrl_create(bundle, error, sizeof error);
    CHECK(c != NULL, "obstacle bundle: %s", error);
    if (c == NULL) {
        return;
    }
    CHECK(mmrl_observation_size(c) == 2 * 16 * 16 + 17, "obstacle observation %zu",
          mmrl_observation_size(c));
    CHECK(mmrl_set_goal(c, 2e5f, 0.0f) == MMRL_ERROR && strstr(mmrl_last_error(c), "100000"),
          "a goal past the coordinates' limit");
    CHECK(mmrl_set_goal(c, 100.0f, 0.0f) == MMRL_OK, "a goal 100 m away: %s", mmrl_last_error(c));
    const float x0 = 5000.0f, z0 = -3000.0f;
    CHECK(mmrl_reset(c, x0, z0, 0, -1) == MMRL_OK, "reset far away: %s", mmrl_last_error(c));
    MmrlBox wall = {x0, z0 + 3.0f, 2.5f, 0.25f, 1.5707964f, 0.0f, 0.0f}; /* 5 m across the way */
    MmrlBox boxes[1] = {
        {x0 + 4.0f, z0 + 8.0f, 1.0f, 0.3f, 0.0f, -0.3f, 0.0f}, /* a box drifting by */
    };
    MmrlBox moving_wall = wall;
    moving_wall.velocity_x = 0.1f;
    CHECK(mmrl_set_static_boxes(c, &moving_wall, 1) == MMRL_ERROR &&
              strstr(mmrl_last_error(c), "moves"),
          "a moving box in the level");
    CHECK(mmrl_set_static_boxes(c, &wall, 1) == MMRL_OK, "set_static_boxes: %s",
          mmrl_last_error(c));
    CHECK(mmrl_set_boxes(c, NULL, 1) == MMRL_ERROR, "NULL boxes");
    CHECK(mmrl_set_boxes(c, boxes, (size_t)-1) == MMRL_ERROR && strstr(mmrl_last_error(c), "more than"),
          "a count no buffer holds");
    MmrlBox bad = boxes[0];
    bad.half_width = NAN;
    CHECK(mmrl_set_boxes(c, &bad, 1) == MMRL_ERROR, "NaN box");
    CHECK(mmrl_set_goal(c, x0, z0 + 7.0f) == MMRL_OK, "set_goal: %s", mmrl_last_error(c));
    MmrlState s;
    for (int step = 0; step < 150; step++) {
        boxes[0].center_x += boxes[0].velocity_x * 0.2f;
        CHECK(mmrl_set_boxes(c, boxes, 1) == MMRL_OK, "set_boxes: %s", mmrl_last_error(c));
        CHECK(mmrl_step(c, 0.2f) == MMRL_OK, "step: %s", mmrl_last_error(c));
        mmrl_get_state(c, &s);
        if (!s.has_goal) {
            break;
        }
    }
    printf("obstacle task: goal behind a wall %s in %.1f s, %llu collisions\n",
           s.goals_reached ? "reached" : "not reached", s.time_s,
           (unsigned long long)s.collisions);
    CHECK(s.goals_reached == 1, "the goal behind the wall was not reached");
    mmrl_destroy(c);
}

/* The distance (m) from (x, z) to the polyline through `n` points (x0, z0, x1, z1, ...). */
static float distance_to(const float *points, int n, float x, float z) {
    float best = INFINITY;
    for (int i = 0; i + 1 < n; i++) {
        float ax = points[2 * i], az = points[2 * i + 1];
        float dx = points[2 * i + 2] - ax, dz = points[2 * i + 3] - az;
        float t = ((x - ax) * dx + (z - az) * dz) / (dx * dx + dz * dz);
        t = fminf(fmaxf(t, 0.0f), 1.0f);
        best = fminf(best, hypotf(x - ax - t * dx, z - az - t * dz));
    }
    return best;
}

/* Walks `path` (n points) at `speed` from where the character stands, at 60 Hz; returns
 * the seconds it took (negative if its end was not reached in 60 s). */
static double walk_path(MmrlCharacter *c, const float *path, int n, float speed,
                        float *mean_deviation, float *max_deviation) {
    MmrlState s;
    mmrl_get_state(c, &s);
    double start = s.time_s, sum = 0.0;
    uint64_t reached = s.goals_reached;
    int frames = 0;
    *max_deviation = 0.0f;
    CHECK(mmrl_set_path(c, path, (size_t)n, speed) == MMRL_OK, "set_path: %s", mmrl_last_error(c));
    for (; frames < 60 * 60; frames++) {
        CHECK(mmrl_step(c, 1.0f / 60.0f) == MMRL_OK, "step: %s", mmrl_last_error(c));
        mmrl_get_state(c, &s);
        float d = distance_to(path, n, s.root_x, s.root_z);
        sum += d;
        *max_deviation = fmaxf(*max_deviation, d);
        if (!s.has_goal) {
            break;
        }
    }
    *mean_deviation = (float)(sum / (frames + 1));
    float dx = s.root_x - path[2 * n - 2], dz = s.root_z - path[2 * n - 1];
    int arrived = s.goals_reached == reached + 1 && dx * dx + dz * dz < 0.25f;
    return arrived ? s.time_s - start : -1.0;
}

/* The path policy along an L and back, and what set_path refuses. */
static void paths(const char *bundle) {
    char error[512];
    MmrlCharacter *c = mmrl_create(bundle, error, sizeof error);
    CHECK(c != NULL, "path bundle: %s", error);
    if (c == NULL) {
        return;
    }
    float ell[6] = {0.0f, 0.5f, 0.0f, 6.0f, 4.0f, 6.0f}, nan_point[4] = {0, 0, NAN, 2};
    MmrlBox b = {0};
    CHECK(mmrl_set_path(c, NULL, 3, 1.3f) == MMRL_ERROR && strstr(mmrl_last_error(c), "points"),
          "NULL points");
    CHECK(mmrl_set_path(c, ell, (size_t)-1 / 2, 1.3f) == MMRL_ERROR &&
              strstr(mmrl_last_error(c), "more than"), "a count no buffer holds");
    CHECK(mmrl_set_path(c, ell, 1, 1.3f) == MMRL_ERROR && strstr(mmrl_last_error(c), "2 points"),
          "one point");
    CHECK(mmrl_set_path(c, ell, 3, 0.0f) == MMRL_ERROR && strstr(mmrl_last_error(c), "speed"),
          "speed 0");
    CHECK(mmrl_set_path(c, ell, 3, NAN) == MMRL_ERROR, "NaN speed");
    CHECK(mmrl_set_path(c, nan_point, 2, 1.3f) == MMRL_ERROR, "NaN point");
    CHECK(mmrl_set_boxes(c, &b, 1) == MMRL_ERROR && strstr(mmrl_last_error(c), "(path)"),
          "boxes for the path task");
    CHECK(mmrl_set_goal(c, 0.05f, 0.0f) == MMRL_ERROR && strstr(mmrl_last_error(c), "set_goal"),
          "a goal too near to walk to");
    float mean, max;
    double seconds = walk_path(c, ell, 3, 1.3f, &mean, &max);
    printf("path task: an L of 9.5 m at 1.3 m/s %s in %.1f s, mean deviation %.3f m, max %.3f m\n",
           seconds > 0 ? "followed" : "not followed", seconds, mean, max);
    CHECK(seconds > 0 && seconds < 1.3 * 9.5 / 1.3 + 2.0, "the L took %.1f s", seconds);
    CHECK(mean < 0.2f && max < 1.0f, "strayed: mean %f, max %f m", mean, max);
    /* A goal is a straight path at the last path's speed; then it stands at the end. */
    MmrlState s;
    CHECK(mmrl_set_goal(c, 4.0f, 1.0f) == MMRL_OK, "set_goal: %s", mmrl_last_error(c));
    for (int frame = 0; frame < 60 * 30; frame++) {
        mmrl_step(c, 1.0f / 60.0f);
        mmrl_get_state(c, &s);
        if (!s.has_goal) {
            break;
        }
    }
    CHECK(s.goals_reached == 2 && hypotf(s.root_x - 4.0f, s.root_z - 1.0f) < 0.5f,
          "the goal at (4, 1): %llu reached, at (%f, %f)", (unsigned long long)s.goals_reached,
          s.root_x, s.root_z);
    /* It comes to a stop (from 1.3 m/s) within 2 s, and stays. */
    float x = s.root_x, z = s.root_z, stop_x = 0.0f, stop_z = 0.0f;
    for (int frame = 1; frame <= 60 * 5; frame++) {
        mmrl_step(c, 1.0f / 60.0f);
        mmrl_get_state(c, &s);
        if (frame == 60 * 2) {
            stop_x = s.root_x;
            stop_z = s.root_z;
        }
    }
    float stopping = hypotf(stop_x - x, stop_z - z), after = hypotf(s.root_x - stop_x, s.root_z - stop_z);
    float from_goal = hypotf(s.root_x - 4.0f, s.root_z - 1.0f);
    printf("path task: the goal set after it reached; stopped %.2f m on, %.2f m from the goal, "
           "then moved %.2f m in 3 s\n", stopping, from_goal, after);
    CHECK(stopping < 1.5f && from_goal < 1.0f && after < 0.2f, "it walked off after its path");
    mmrl_destroy(c);
}

typedef struct Walker {
    MmrlCharacter *character;
    float goal_x, goal_z;
    float end_x, end_z;
    int reached;
} Walker;

/* Walks one character to its goal, 15 s at 60 Hz (the body of a thread). */
static void *walk(void *arg) {
    Walker *w = arg;
    MmrlState s;
    mmrl_set_goal(w->character, w->goal_x, w->goal_z);
    for (int frame = 0; frame < 60 * 15; frame++) {
        mmrl_step(w->character, 1.0f / 60.0f);
    }
    mmrl_get_state(w->character, &s);
    w->end_x = s.root_x;
    w->end_z = s.root_z;
    w->reached = (int)s.goals_reached;
    return NULL;
}

#define CROWD 12
#define THREADS 4

/* Characters of one loaded bundle: a crowd, each to its own goal, then some on threads of
 * their own, which end where the same walks end one after another. */
static void crowd(const char *goal_bundle, const char *bad) {
    char error[512], path[1024];
    CHECK(mmrl_load_bundle(NULL, error, sizeof error) == NULL && strstr(error, "NULL"),
          "load_bundle(NULL)");
    snprintf(path, sizeof path, "%s/damaged", bad);
    CHECK(mmrl_load_bundle(path, error, sizeof error) == NULL && strstr(error, "is damaged"),
          "a damaged bundle loaded");
    CHECK(mmrl_create_from_bundle(NULL, error, sizeof error) == NULL &&
              strstr(error, "bundle is NULL"), "create_from_bundle(NULL)");
    mmrl_free_bundle(NULL);
    MmrlBundle *bundle = mmrl_load_bundle(goal_bundle, error, sizeof error);
    CHECK(bundle != NULL, "load_bundle: %s", error);
    if (bundle == NULL) {
        return;
    }
    Walker walkers[CROWD], threaded[THREADS];
    for (int i = 0; i < CROWD; i++) {
        walkers[i] = (Walker){mmrl_create_from_bundle(bundle, error, sizeof error),
                              6.0f * sinf(0.5236f * i), 6.0f * cosf(0.5236f * i), 0, 0, 0};
        CHECK(walkers[i].character != NULL, "create_from_bundle: %s", error);
    }
    for (int i = 0; i < THREADS; i++) {
        threaded[i] = walkers[i];
        threaded[i].character = mmrl_create_from_bundle(bundle, error, sizeof error);
    }
    mmrl_free_bundle(bundle); /* its characters keep what they share */
    int reached = 0;
    for (int i = 0; i < CROWD; i++) {
        walk(&walkers[i]);
        reached += walkers[i].reached;
    }
    pthread_t threads[THREADS];
    for (int i = 0; i < THREADS; i++) {
        CHECK(pthread_create(&threads[i], NULL, walk, &threaded[i]) == 0, "pthread_create");
    }
    int same = 0;
    for (int i = 0; i < THREADS; i++) {
        pthread_join(threads[i], NULL);
        same += threaded[i].end_x == walkers[i].end_x && threaded[i].end_z == walkers[i].end_z;
        mmrl_destroy(threaded[i].character);
    }
    for (int i = 0; i < CROWD; i++) {
        mmrl_destroy(walkers[i].character);
    }
    printf("one bundle: %d of %d characters reached their goals; %d of %d on threads of their "
           "own ended where they did one after another\n", reached, CROWD, same, THREADS);
    CHECK(reached == CROWD, "only %d of %d reached", reached, CROWD);
    CHECK(same == THREADS, "threads changed the walks");
}

/* play --roots BUNDLE FRAME X Z HEADING SECONDS GX GZ [GX GZ ...]: from that start, walks to
 * each goal in turn (the next one set once the last is reached), stepping at 30 Hz, and
 * prints the root's ground position "x z" at every frame. */
static int roots(int argc, char **argv) {
    char error[512];
    MmrlCharacter *c = mmrl_create(argv[2], error, sizeof error);
    if (c == NULL) {
        fprintf(stderr, "%s\n", error);
        return 1;
    }
    if (mmrl_reset(c, strtof(argv[4], NULL), strtof(argv[5], NULL), strtof(argv[6], NULL),
                   strtoll(argv[3], NULL, 10)) != MMRL_OK) {
        fprintf(stderr, "%s\n", mmrl_last_error(c));
        return 1;
    }
    int frames = (int)(strtof(argv[7], NULL) * 30.0f + 0.5f), next = 8;
    size_t joints = mmrl_joint_count(c);
    float *rotations = malloc(4 * joints * sizeof(float));
    float position[3], rotation[4];
    MmrlState s;
    for (int frame = 0; frame < frames; frame++) {
        mmrl_get_state(c, &s);
        if (!s.has_goal && next + 1 < argc) {
            mmrl_set_goal(c, strtof(argv[next], NULL), strtof(argv[next + 1], NULL));
            next += 2;
        }
        if (mmrl_step(c, 1.0f / 30.0f) != MMRL_OK) {
            fprintf(stderr, "%s\n", mmrl_last_error(c));
            return 1;
        }
        mmrl_get_pose(c, position, rotation, rotations, NULL, joints);
        printf("%.6f %.6f\n", position[0], position[2]);
    }
    free(rotations);
    mmrl_destroy(c);
    return 0;
}

int main(int argc, char **argv) {
    if (argc >= 10 && strcmp(argv[1], "--roots") == 0) {
        return roots(argc, argv);
    }
    if (argc != 6) {
        fprintf(stderr, "usage: play GOAL_BUNDLE OBSTACLE_BUNDLE PATH_BUNDLE BAD_BUNDLES_DIR GOALS\n");
        return 2;
    }
    int goals = atoi(argv[5]);
    printf("mmrl %s\n", mmrl_version());
    null_handle();
    bad_bundles(argv[4]);
    char error[512];
    MmrlCharacter *c = mmrl_create(argv[1], error, sizeof error);
    CHECK(c != NULL, "goal bundle: %s", error);
    if (c == NULL) {
        return 1;
    }
    misuse(c);
    int reached = play_goals(c, goals);
    render_faster(c);
    CHECK(reached >= goals * 98 / 100, "only %d of %d goals reached", reached, goals);
    /* Two handles at once are independent. */
    MmrlCharacter *other = mmrl_create(argv[1], error, sizeof error);
    CHECK(other != NULL && other != c, "a second handle: %s", error);
    mmrl_destroy(other);
    mmrl_destroy(c);
    obstacles(argv[2]);
    paths(argv[3]);
    crowd(argv[1], argv[4]);
    printf("%s\n", failures ? "FAILED" : "passed");
    return failures ? 1 : 0;
}
