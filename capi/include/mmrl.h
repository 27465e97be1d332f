/* mmrl runtime: a character steered by its exported policy through motion matching.
 *
 * Load a bundle written by `mmrl export`, place the character, give it goals or paths (and,
 * for the obstacle task, its boxes), step it by the game's frame time, and read its pose.
 * Lengths are metres, Y is up (right-handed), the character faces +Z at heading 0, headings are radians
 * about +Y, quaternions are (x, y, z, w). See docs/engine.md.
 *
 * Every call but the getters of sizes and names returns MMRL_OK or an error code; after
 * MMRL_ERROR, mmrl_last_error(handle) says why. Handles are independent; use each from one
 * thread at a time. */
#ifndef MMRL_H
#define MMRL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MMRL_OK 0
#define MMRL_ERROR (-1)
#define MMRL_NULL_HANDLE (-2)

typedef struct MmrlCharacter MmrlCharacter;

/* An obstacle: an oriented box on the ground moving at constant velocity. */
typedef struct MmrlBox {
    float center_x, center_z;
    float half_length, half_width; /* half_length along `heading` */
    float heading;                 /* direction of its length; 0: along +Z */
    float velocity_x, velocity_z;  /* m/s */
} MmrlBox;

typedef struct MmrlState {
    double time_s;          /* played since the last reset */
    float root_x, root_z;   /* the root on the ground */
    float heading;
    int32_t has_goal;       /* 1 while walking to a goal; a goal reached is cleared */
    float goal_x, goal_z;
    uint64_t goals_reached;
    uint64_t collisions;    /* contacts with a box; the character carries on */
    int64_t database_frame; /* the motion database frame shown */
} MmrlState;

/* "0.1.0" */
const char *mmrl_version(void);

/* Loads the bundle folder and places the character at the origin facing +Z, standing.
 * NULL on failure, with the reason written into `error` (`error_len` bytes; may be NULL). */
MmrlCharacter *mmrl_create(const char *bundle_dir, char *error, size_t error_len);
void mmrl_destroy(MmrlCharacter *character);

/* Many characters of one bundle: load it once, then create each from it (a couple of ms and
 * a few hundred kB each, where mmrl_create loads the whole bundle, ~60 MB, again). The
 * bundle is immutable and may be freed before its characters; characters of one bundle
 * may each run on a thread of their own. */
typedef struct MmrlBundle MmrlBundle;
MmrlBundle *mmrl_load_bundle(const char *bundle_dir, char *error, size_t error_len);
MmrlCharacter *mmrl_create_from_bundle(const MmrlBundle *bundle, char *error, size_t error_len);
void mmrl_free_bundle(MmrlBundle *bundle);
/* The last error's text, owned by the handle ("" if none). */
const char *mmrl_last_error(const MmrlCharacter *character);

/* Coordinates: the character is played anywhere; resets, goals, path points and box
 * centres must be finite with |x|, |z| <= 100,000 m (MMRL_ERROR beyond: an f32 position
 * there is coarser than 8 mm). A character walks the same relative to where it was reset
 * wherever that is. A goal farther than the policy's training goals (~14 m) is walked
 * towards as to the farthest of them; the way round boxes is planned in a 40 m window
 * that moves with the character, and on beyond it in a straight line. */
#define MMRL_MAX_COORDINATE_M 100000.0f

/* Places the character at (x, z) facing `heading` in motion frame `frame` (negative: the
 * calmest frame), with no goal and no moving boxes (the level's still boxes stay). */
int mmrl_reset(MmrlCharacter *character, float x, float z, float heading, int64_t frame);
int mmrl_set_goal(MmrlCharacter *character, float x, float z);
int mmrl_clear_goal(MmrlCharacter *character);
/* Path task: follows the path through `count` points (x0, z0, x1, z1, ...; at most 10,000)
 * at `speed` m/s (0 to 10) from where the character stands; its end counts as a goal
 * reached. A goal set with mmrl_set_goal is a straight path at the last path's speed
 * (1.3 m/s before any). */
int mmrl_set_path(MmrlCharacter *character, const float *points, size_t count, float speed);
/* Obstacle task: replaces the boxes (at most 65,536); they move on in straight lines at
 * their velocities until the next call (through the character: a touch counts in
 * MmrlState.collisions). */
int mmrl_set_boxes(MmrlCharacter *character, const MmrlBox *boxes, size_t count);
/* Obstacle task: the level's still boxes (velocity 0; at most 1,048,576), handed over once:
 * walls, crates, buildings. Replaces the previous level, kept across resets. The character
 * sees and collides with those near it beside the moving boxes of mmrl_set_boxes, so a step
 * costs what the boxes near it cost however large the level; hand only moving boxes to
 * mmrl_set_boxes each frame. */
int mmrl_set_static_boxes(MmrlCharacter *character, const MmrlBox *boxes, size_t count);
/* Advances the clock by dt seconds (0 to 1). The policy is queried every control step
 * (0.2 s); the pose shown changes at the motion's frame rate (30 fps): for a game that
 * renders faster, read mmrl_get_interpolated_pose. */
int mmrl_step(MmrlCharacter *character, float dt);

/* For engines that run policy.onnx themselves: the observation to feed it, and one whole
 * control step with the action it gave. */
size_t mmrl_observation_size(const MmrlCharacter *character);
size_t mmrl_action_size(const MmrlCharacter *character);
int mmrl_observe(MmrlCharacter *character, float *out, size_t len);
int mmrl_step_with_action(MmrlCharacter *character, const float *action, size_t len);

/* The skeleton: names (owned by the handle) and parents (-1: the top joint, whose parent
 * is the root; -2: out of range). */
size_t mmrl_joint_count(const MmrlCharacter *character);
const char *mmrl_joint_name(const MmrlCharacter *character, size_t joint);
int32_t mmrl_joint_parent(const MmrlCharacter *character, size_t joint);

/* The pose shown now, into caller-owned buffers: root position [3] and rotation [4], joint
 * local rotations [4 * joints] and translations [3 * joints] (may be NULL); the top joint's
 * are relative to the root. `joints` must be mmrl_joint_count(). */
int mmrl_get_pose(MmrlCharacter *character, float root_position[3], float root_rotation[4],
                  float *local_rotations, float *local_translations, size_t joints);
/* The same, blended between the last two frames shown at the clock one motion frame ago:
 * smooth at any render rate (mmrl_get_pose changes 30 times a second), 1/30 s behind. */
int mmrl_get_interpolated_pose(MmrlCharacter *character, float root_position[3],
                               float root_rotation[4], float *local_rotations,
                               float *local_translations, size_t joints);
int mmrl_get_state(MmrlCharacter *character, MmrlState *out);

#ifdef __cplusplus
}
#endif

#endif /* MMRL_H */
