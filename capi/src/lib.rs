//! The C ABI of the mmrl runtime (`include/mmrl.h`): a character played from an exported
//! bundle (`mmrl export`), for engines that load a C library.
//!
//! Every function checks its pointers and numbers and answers [`MMRL_OK`] or an error code,
//! the error's text kept in the handle ([`mmrl_last_error`]); no panic crosses the boundary
//! (one is caught and turned into an error, after which the handle only answers errors). A
//! handle holds all its state: handles are independent, and each is used from one thread at
//! a time.

use glam::Vec2;
use mmrl::runtime::{Character, PoseFrame, SharedBundle};
use mmrl::tasks::obstacles::boxes::MovingBox;
use mmrl::tasks::path::shapes::MAX_GIVEN_POINTS;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

pub const MMRL_OK: i32 = 0;
/// The call failed; [`mmrl_last_error`] says why.
pub const MMRL_ERROR: i32 = -1;
/// The handle was NULL.
pub const MMRL_NULL_HANDLE: i32 = -2;

/// The most boxes one [`mmrl_set_boxes`] may hand in: a count beyond it is a caller's
/// mistake, refused before the memory it names is read.
pub const MAX_BOXES: usize = 1 << 16;

/// The most still boxes [`mmrl_set_static_boxes`] may hand in (a level).
pub const MAX_STATIC_BOXES: usize = 1 << 20;

/// A character and the text of its last error.
pub struct MmrlCharacter {
    character: Character,
    names: Vec<CString>,
    /// The boxes of the last [`mmrl_set_boxes`], in slots kept from call to call.
    boxes: Vec<MovingBox>,
    error: CString,
    /// A panic was caught: the character's state is unknown, so it refuses every call.
    broken: bool,
}

/// An obstacle: an oriented box on the ground, moving at constant velocity (m, m/s, rad).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct MmrlBox {
    pub center_x: f32,
    pub center_z: f32,
    /// Half its length (along `heading`) and half its width.
    pub half_length: f32,
    pub half_width: f32,
    /// The direction of its length, radians about +Y (0: along +Z).
    pub heading: f32,
    pub velocity_x: f32,
    pub velocity_z: f32,
}

/// What [`mmrl_get_state`] reports.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct MmrlState {
    pub time_s: f64,
    pub root_x: f32,
    pub root_z: f32,
    /// Radians about +Y, 0 facing +Z.
    pub heading: f32,
    /// 1 while walking to a goal (a goal reached is cleared), else 0.
    pub has_goal: i32,
    pub goal_x: f32,
    pub goal_z: f32,
    pub goals_reached: u64,
    pub collisions: u64,
    pub database_frame: i64,
}

/// Copies `text` into the caller's buffer of `len` bytes, cut to fit, always terminated.
unsafe fn write_text(text: &str, buffer: *mut c_char, len: usize) {
    if buffer.is_null() || len == 0 {
        return;
    }
    let bytes = text.as_bytes();
    let n = bytes.len().min(len - 1);
    std::ptr::copy_nonoverlapping(bytes.as_ptr().cast::<c_char>(), buffer, n);
    *buffer.add(n) = 0;
}

fn c_string(text: &str) -> CString {
    CString::new(text.replace('\0', " ")).expect("no NUL left")
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown".into())
}

/// Runs `f` on the handle's character, keeping its error; a panic breaks the handle.
unsafe fn with(
    handle: *mut MmrlCharacter,
    f: impl FnOnce(&mut MmrlCharacter) -> Result<(), String>,
) -> i32 {
    let Some(h) = handle.as_mut() else {
        return MMRL_NULL_HANDLE;
    };
    if h.broken {
        h.error = c_string("the character stopped after an internal error: destroy it");
        return MMRL_ERROR;
    }
    match catch_unwind(AssertUnwindSafe(|| f(&mut *h))) {
        Ok(Ok(())) => MMRL_OK,
        Ok(Err(e)) => {
            h.error = c_string(&e);
            MMRL_ERROR
        }
        Err(payload) => {
            h.broken = true;
            h.error = c_string(&format!("internal error: {}", panic_text(&*payload)));
            MMRL_ERROR
        }
    }
}

/// `len` floats at `ptr`, or an error naming the call and the argument.
unsafe fn floats<'a>(ptr: *const f32, len: usize, what: [&str; 2]) -> Result<&'a [f32], String> {
    if ptr.is_null() {
        return Err(format!("{}: {} is NULL", what[0], what[1]));
    }
    Ok(std::slice::from_raw_parts(ptr, len))
}

unsafe fn floats_mut<'a>(
    ptr: *mut f32,
    len: usize,
    what: [&str; 2],
) -> Result<&'a mut [f32], String> {
    floats(ptr.cast_const(), len, what)?;
    Ok(std::slice::from_raw_parts_mut(ptr, len))
}

/// The library's version, e.g. "0.1.0".
#[no_mangle]
pub extern "C" fn mmrl_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// Runs `make` with panics caught: its value, or NULL with the reason in `error`.
unsafe fn made_or_null<T>(
    make: impl FnOnce() -> Result<T, String>,
    error: *mut c_char,
    error_len: usize,
) -> *mut T {
    match catch_unwind(AssertUnwindSafe(make)) {
        Ok(Ok(made)) => Box::into_raw(Box::new(made)),
        Ok(Err(e)) => {
            write_text(&e, error, error_len);
            std::ptr::null_mut()
        }
        Err(payload) => {
            write_text(
                &format!("internal error: {}", panic_text(&*payload)),
                error,
                error_len,
            );
            std::ptr::null_mut()
        }
    }
}

/// The folder `bundle_dir` names.
unsafe fn folder<'a>(bundle_dir: *const c_char) -> Result<&'a Path, String> {
    if bundle_dir.is_null() {
        return Err("the bundle folder is NULL".to_string());
    }
    let dir = CStr::from_ptr(bundle_dir)
        .to_str()
        .map_err(|_| "the bundle folder is not UTF-8".to_string())?;
    Ok(Path::new(dir))
}

fn handle(character: Character) -> MmrlCharacter {
    let names = character
        .skeleton()
        .names
        .iter()
        .map(|n| c_string(n))
        .collect();
    MmrlCharacter {
        character,
        names,
        boxes: Vec::new(),
        error: CString::default(),
        broken: false,
    }
}

/// Loads the bundle in the folder `bundle_dir` and places the character at the origin
/// facing +Z. NULL on failure, with the reason in `error` (`error_len` bytes, may be NULL).
///
/// # Safety
/// `bundle_dir` is NULL or a NUL-terminated string; `error` is NULL or `error_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn mmrl_create(
    bundle_dir: *const c_char,
    error: *mut c_char,
    error_len: usize,
) -> *mut MmrlCharacter {
    let make = || Ok(handle(Character::load(folder(bundle_dir)?)?));
    made_or_null(make, error, error_len)
}

/// A bundle loaded once for many characters ([`mmrl_create_from_bundle`]), which share its
/// motion. Immutable: its characters may each run on a thread of their own.
pub struct MmrlBundle {
    bundle: SharedBundle,
}

/// Loads and checks the bundle in `bundle_dir`. NULL on failure, with the reason in
/// `error`, as [`mmrl_create`].
///
/// # Safety
/// As [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_load_bundle(
    bundle_dir: *const c_char,
    error: *mut c_char,
    error_len: usize,
) -> *mut MmrlBundle {
    let make = || {
        Ok(MmrlBundle {
            bundle: SharedBundle::load(folder(bundle_dir)?)?,
        })
    };
    made_or_null(make, error, error_len)
}

/// A character of a loaded bundle, at the origin facing +Z: a few hundred kB and a couple
/// of milliseconds, where [`mmrl_create`] loads the whole bundle again. The bundle may be
/// freed before its characters.
///
/// # Safety
/// `bundle` is NULL or from [`mmrl_load_bundle`]; `error` is NULL or `error_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn mmrl_create_from_bundle(
    bundle: *const MmrlBundle,
    error: *mut c_char,
    error_len: usize,
) -> *mut MmrlCharacter {
    let make = || {
        let bundle = bundle.as_ref().ok_or("the bundle is NULL")?;
        Ok(handle(Character::from_shared(&bundle.bundle)?))
    };
    made_or_null(make, error, error_len)
}

/// Frees the bundle (NULL is ignored); its characters keep what they share of it.
///
/// # Safety
/// `bundle` is NULL or from [`mmrl_load_bundle`], and not used again.
#[no_mangle]
pub unsafe extern "C" fn mmrl_free_bundle(bundle: *mut MmrlBundle) {
    if !bundle.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(bundle))));
    }
}

/// Frees the character (NULL is ignored).
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`], and not used again.
#[no_mangle]
pub unsafe extern "C" fn mmrl_destroy(handle: *mut MmrlCharacter) {
    if !handle.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(handle))));
    }
}

/// The last error's text, owned by the handle until its next failing call ("" if none).
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_last_error(handle: *const MmrlCharacter) -> *const c_char {
    match handle.as_ref() {
        Some(h) => h.error.as_ptr(),
        None => c"the handle is NULL".as_ptr(),
    }
}

/// Places the character at ground `(x, z)` facing `heading` in database frame `frame`
/// (negative: the calmest), with no goal and no boxes.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_reset(
    handle: *mut MmrlCharacter,
    x: f32,
    z: f32,
    heading: f32,
    frame: i64,
) -> i32 {
    with(handle, |h| {
        let frame = usize::try_from(frame).ok();
        h.character.reset(x, z, heading, frame)
    })
}

/// Walks to ground `(x, z)`.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_set_goal(handle: *mut MmrlCharacter, x: f32, z: f32) -> i32 {
    with(handle, |h| h.character.set_goal(x, z))
}

/// The path task: follows the path through `count` points (`2 * count` floats, x then z
/// of each) at `speed` m/s from where the character stands. Its end counts as a goal.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`]; `points` holds `2 * count` floats.
#[no_mangle]
pub unsafe extern "C" fn mmrl_set_path(
    handle: *mut MmrlCharacter,
    points: *const f32,
    count: usize,
    speed: f32,
) -> i32 {
    with(handle, |h| {
        if count > MAX_GIVEN_POINTS {
            return Err(format!(
                "set_path: the path has {count} points, more than {MAX_GIVEN_POINTS}"
            ));
        }
        let numbers = floats(points, 2 * count, ["set_path", "points"])?;
        let points: Vec<[f32; 2]> = numbers.chunks_exact(2).map(|p| [p[0], p[1]]).collect();
        h.character.set_path(&points, speed)
    })
}

/// Stops walking: the character stands where it is.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_clear_goal(handle: *mut MmrlCharacter) -> i32 {
    with(handle, |h| {
        h.character.clear_goal();
        Ok(())
    })
}

/// The obstacle task: replaces the boxes (`count` at `boxes`; `boxes` may be NULL when
/// `count` is 0). They move at their velocities until the next call.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`]; `boxes` holds `count` boxes.
#[no_mangle]
pub unsafe extern "C" fn mmrl_set_boxes(
    handle: *mut MmrlCharacter,
    boxes: *const MmrlBox,
    count: usize,
) -> i32 {
    with(handle, |h| {
        read_boxes("set_boxes", boxes, count, MAX_BOXES, &mut h.boxes)?;
        h.character.set_boxes(&h.boxes)
    })
}

/// The obstacle task: the level's still boxes (velocity 0), handed over once; replaces the
/// previous level and is kept across resets. The character sees and collides with those near
/// it beside the moving boxes of [`mmrl_set_boxes`].
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`]; `boxes` holds `count` boxes.
#[no_mangle]
pub unsafe extern "C" fn mmrl_set_static_boxes(
    handle: *mut MmrlCharacter,
    boxes: *const MmrlBox,
    count: usize,
) -> i32 {
    with(handle, |h| {
        read_boxes(
            "set_static_boxes",
            boxes,
            count,
            MAX_STATIC_BOXES,
            &mut h.boxes,
        )?;
        h.character.set_static_boxes(&h.boxes)
    })
}

/// Reads `count` boxes at `boxes` (at most `most`; NULL only with 0) into `out`.
///
/// # Safety
/// `boxes` holds `count` boxes.
unsafe fn read_boxes(
    what: &str,
    boxes: *const MmrlBox,
    count: usize,
    most: usize,
    out: &mut Vec<MovingBox>,
) -> Result<(), String> {
    if count > most {
        return Err(format!(
            "{what}: {count} boxes, more than the {most} a call may hand in"
        ));
    }
    let given: &[MmrlBox] = match (boxes.is_null(), count) {
        (_, 0) => &[],
        (true, _) => return Err(format!("{what}: boxes is NULL")),
        (false, n) => std::slice::from_raw_parts(boxes, n),
    };
    out.clear();
    out.extend(given.iter().map(|b| MovingBox {
        center: Vec2::new(b.center_x, b.center_z),
        axis: Vec2::new(b.heading.sin(), b.heading.cos()),
        half_extents: Vec2::new(b.half_length, b.half_width),
        velocity: Vec2::new(b.velocity_x, b.velocity_z),
    }));
    Ok(())
}

/// Advances the clock by `dt` seconds (0 to 1), playing the frames that fall in it.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_step(handle: *mut MmrlCharacter, dt: f32) -> i32 {
    with(handle, |h| h.character.step(dt))
}

/// Numbers in the policy's input ([`mmrl_observe`]); 0 for a NULL handle.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_observation_size(handle: *const MmrlCharacter) -> usize {
    handle.as_ref().map_or(0, |h| h.character.observe().len())
}

/// Numbers in an action ([`mmrl_step_with_action`]); 0 for a NULL handle.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_action_size(handle: *const MmrlCharacter) -> usize {
    handle
        .as_ref()
        .map_or(0, |h| h.character.manifest().action.size)
}

/// Writes the policy's input now into `out` (`len` must be [`mmrl_observation_size`]).
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`]; `out` holds `len` floats.
#[no_mangle]
pub unsafe extern "C" fn mmrl_observe(
    handle: *mut MmrlCharacter,
    out: *mut f32,
    len: usize,
) -> i32 {
    with(handle, |h| {
        let obs = h.character.observe();
        if len != obs.len() {
            return Err(format!(
                "observe: the observation has {} numbers, not {len}",
                obs.len()
            ));
        }
        floats_mut(out, len, ["observe", "out"])?.copy_from_slice(obs);
        Ok(())
    })
}

/// Plays one whole control step with `action` (`len` numbers, from the engine's own run of
/// policy.onnx on [`mmrl_observe`]'s numbers).
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`]; `action` holds `len` floats.
#[no_mangle]
pub unsafe extern "C" fn mmrl_step_with_action(
    handle: *mut MmrlCharacter,
    action: *const f32,
    len: usize,
) -> i32 {
    with(handle, |h| {
        let action = floats(action, len, ["step_with_action", "action"])?;
        h.character.step_with_action(action)
    })
}

/// Joints of the skeleton; 0 for a NULL handle.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_joint_count(handle: *const MmrlCharacter) -> usize {
    handle.as_ref().map_or(0, |h| h.names.len())
}

/// Joint `joint`'s name, owned by the handle; NULL if out of range.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_joint_name(
    handle: *const MmrlCharacter,
    joint: usize,
) -> *const c_char {
    handle
        .as_ref()
        .and_then(|h| h.names.get(joint))
        .map_or(std::ptr::null(), |n| n.as_ptr())
}

/// Joint `joint`'s parent: -1 for the top joint (its parent is the root), -2 if out of range.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_joint_parent(handle: *const MmrlCharacter, joint: usize) -> i32 {
    let Some(h) = handle.as_ref() else { return -2 };
    match h.character.skeleton().parents.get(joint) {
        Some(Some(p)) => *p as i32,
        Some(None) => -1,
        None => -2,
    }
}

/// The pose shown now: the root's position (3) and rotation (4, x y z w), and each joint's
/// local rotation (4 per joint) and translation (3 per joint; may be NULL), the top joint's
/// relative to the root. `joints` must be [`mmrl_joint_count`].
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`]; the buffers hold what is said above.
#[no_mangle]
pub unsafe extern "C" fn mmrl_get_pose(
    handle: *mut MmrlCharacter,
    root_position: *mut f32,
    root_rotation: *mut f32,
    local_rotations: *mut f32,
    local_translations: *mut f32,
    joints: usize,
) -> i32 {
    let buffers = PoseBuffers {
        root_position,
        root_rotation,
        local_rotations,
        local_translations,
        joints,
    };
    buffers.fill(handle, "get_pose", |c| c.pose())
}

/// As [`mmrl_get_pose`], the pose one motion frame behind the clock blended between the
/// last two frames shown: it moves at any render rate, where the pose shown changes at the
/// motion's frame rate.
///
/// # Safety
/// As [`mmrl_get_pose`].
#[no_mangle]
pub unsafe extern "C" fn mmrl_get_interpolated_pose(
    handle: *mut MmrlCharacter,
    root_position: *mut f32,
    root_rotation: *mut f32,
    local_rotations: *mut f32,
    local_translations: *mut f32,
    joints: usize,
) -> i32 {
    let buffers = PoseBuffers {
        root_position,
        root_rotation,
        local_rotations,
        local_translations,
        joints,
    };
    buffers.fill(handle, "get_interpolated_pose", |c| c.interpolated_pose())
}

/// The caller's buffers a pose is written into.
struct PoseBuffers {
    root_position: *mut f32,
    root_rotation: *mut f32,
    local_rotations: *mut f32,
    local_translations: *mut f32,
    joints: usize,
}

impl PoseBuffers {
    /// Fills the buffers with the pose `pick` reads of the handle's character.
    unsafe fn fill(
        &self,
        handle: *mut MmrlCharacter,
        call: &str,
        pick: impl FnOnce(&mut Character) -> &PoseFrame,
    ) -> i32 {
        with(handle, |h| self.write(call, pick(&mut h.character)))
    }

    /// Fills the buffers from `pose`, or names (after `call`) the one that is wrong.
    unsafe fn write(&self, call: &str, pose: &PoseFrame) -> Result<(), String> {
        let n = pose.local_rotations.len();
        if self.joints != n {
            return Err(format!(
                "{call}: the skeleton has {n} joints, not {}",
                self.joints
            ));
        }
        let position = floats_mut(self.root_position, 3, [call, "root_position"])?;
        position.copy_from_slice(&pose.root_position.to_array());
        let rotation = floats_mut(self.root_rotation, 4, [call, "root_rotation"])?;
        rotation.copy_from_slice(&pose.root_rotation.to_array());
        let rotations = floats_mut(self.local_rotations, 4 * n, [call, "local_rotations"])?;
        for (out, q) in rotations.chunks_exact_mut(4).zip(&pose.local_rotations) {
            out.copy_from_slice(&q.to_array());
        }
        if !self.local_translations.is_null() {
            let translations = floats_mut(self.local_translations, 3 * n, [call, ""])?;
            for (out, t) in translations
                .chunks_exact_mut(3)
                .zip(&pose.local_translations)
            {
                out.copy_from_slice(&t.to_array());
            }
        }
        Ok(())
    }
}

/// The clock, the root, the goal and the counters.
///
/// # Safety
/// `handle` is NULL or from [`mmrl_create`]; `out` is NULL or points to an `MmrlState`.
#[no_mangle]
pub unsafe extern "C" fn mmrl_get_state(handle: *mut MmrlCharacter, out: *mut MmrlState) -> i32 {
    with(handle, |h| {
        let out = out.as_mut().ok_or("get_state: out is NULL")?;
        let s = h.character.state();
        let goal = s.goal.unwrap_or([0.0, 0.0]);
        *out = MmrlState {
            time_s: s.time_s,
            root_x: s.root[0],
            root_z: s.root[1],
            heading: s.heading,
            has_goal: i32::from(s.goal.is_some()),
            goal_x: goal[0],
            goal_z: goal[1],
            goals_reached: s.goals_reached,
            collisions: s.collisions,
            database_frame: s.database_frame as i64,
        };
        Ok(())
    })
}
