//! Where training time goes: thread-seconds per named section, summed over every thread.
//!
//! Off unless a benchmark turns it on (`mmrl bench train`): then each [`time`] reads the clock
//! twice and adds to one atomic counter; off, it costs one relaxed load. Sections nest (the
//! teacher's searches inside the teacher), so a parent's time includes its children's.
//!
//! ```
//! use mmrl::profile::{self, Section};
//! profile::enable(true);
//! let x = profile::time(Section::Sensor, || 2 + 2);
//! let totals = profile::take();
//! assert_eq!(x, 4);
//! assert_eq!(totals.calls(Section::Sensor), 1);
//! ```

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

/// What a span of time was spent on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// The policy's and value's forward passes during rollouts.
    Inference,
    /// `Env::step`, everything in it.
    EnvStep,
    /// `Env::reset`: new episodes (box layouts drawn and checked).
    EnvReset,
    /// `Env::teacher_action` (and its mirror), everything in it.
    Teacher,
    /// The PPO update: minibatches, losses, gradients, optimizer.
    Update,
    /// In an env step: playback and its searches (box motion excluded).
    Matching,
    /// In an env step: boxes moving and collision checks, every frame.
    Boxes,
    /// In an env step: rasterizing the sensor grid.
    Sensor,
    /// In an env step: the path distances of the progress reward.
    PathField,
    /// In the teacher: the database searches of its play-outs.
    TeacherSearch,
    /// In the teacher: the time-to-goal field among the moving boxes.
    SpaceTime,
    /// In the teacher: the path distances around every box.
    TeacherPaths,
}

impl Section {
    pub const ALL: [Section; 12] = [
        Section::Inference,
        Section::EnvStep,
        Section::EnvReset,
        Section::Teacher,
        Section::Update,
        Section::Matching,
        Section::Boxes,
        Section::Sensor,
        Section::PathField,
        Section::TeacherSearch,
        Section::SpaceTime,
        Section::TeacherPaths,
    ];
}

const N: usize = Section::ALL.len();
static ENABLED: AtomicBool = AtomicBool::new(false);
static NANOS: [AtomicU64; N] = [const { AtomicU64::new(0) }; N];
static CALLS: [AtomicU64; N] = [const { AtomicU64::new(0) }; N];

/// Turns timing on or off (for the whole process).
pub fn enable(on: bool) {
    ENABLED.store(on, Ordering::Relaxed);
}

/// Runs `f`, adding its duration to `section` when timing is on.
#[inline]
pub fn time<R>(section: Section, f: impl FnOnce() -> R) -> R {
    if !ENABLED.load(Ordering::Relaxed) {
        return f();
    }
    let start = Instant::now();
    let r = f();
    add(section, start);
    r
}

/// Times from [`Span::start`] until dropped, for code that a closure would make awkward.
pub struct Span {
    section: Section,
    start: Option<Instant>,
}

impl Span {
    #[inline]
    pub fn start(section: Section) -> Span {
        let start = ENABLED.load(Ordering::Relaxed).then(Instant::now);
        Span { section, start }
    }
}

impl Drop for Span {
    #[inline]
    fn drop(&mut self) {
        if let Some(start) = self.start {
            add(self.section, start);
        }
    }
}

#[inline]
fn add(section: Section, start: Instant) {
    let i = section as usize;
    NANOS[i].fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
    CALLS[i].fetch_add(1, Ordering::Relaxed);
}

/// The times so far, each section's thread-seconds and calls.
#[derive(Debug, Clone, Copy, Default)]
pub struct Totals {
    nanos: [u64; N],
    calls: [u64; N],
}

impl Totals {
    pub fn seconds(&self, s: Section) -> f64 {
        self.nanos[s as usize] as f64 * 1e-9
    }
    pub fn calls(&self, s: Section) -> u64 {
        self.calls[s as usize]
    }
}

/// The totals so far, resetting them to zero.
pub fn take() -> Totals {
    let mut t = Totals::default();
    for i in 0..N {
        t.nanos[i] = NANOS[i].swap(0, Ordering::Relaxed);
        t.calls[i] = CALLS[i].swap(0, Ordering::Relaxed);
    }
    t
}
