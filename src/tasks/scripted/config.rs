//! `[scripted]`: the scripted controller's settings, and their checks.

use crate::validate::{check_ranges, require, ConfigError, Range};
use serde::{Deserialize, Serialize};

/// Longest play-out (`scripted.horizon_s`).
pub(super) const MAX_PLAY_OUT_S: f32 = 3.0;

/// `[scripted]`: the gamepad-like controller's tuning.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScriptedConfig {
    pub walk_speed: f32,
    pub run_speed: f32,
    /// Farther than this from the goal (m), run.
    pub run_distance: f32,
    /// Within this distance (m) the wanted speed falls linearly to zero at the goal.
    pub slow_distance: f32,
    /// Half-lives (s) of the velocity and facing springs.
    pub velocity_halflife: f32,
    pub rotation_halflife: f32,
    /// How the obstacle task's controller picks its way (see [`Planner`]).
    pub planner: Planner,
    /// `sampled` planner: how far ahead (s) each candidate velocity is played out.
    pub horizon_s: f32,
    /// `sampled` planner: candidate headings (evenly spaced), at each candidate speed.
    pub directions: usize,
    /// Obstacle task: what the planner sees when it teaches a policy (`ppo.teacher_coef`; see
    /// [`Sight`]). The baseline always plans on the sensor grid.
    pub teacher_sight: Sight,
    /// `sampled` planner: how it predicts where a candidate takes the character (see
    /// [`PlayOut`]).
    pub play_out: PlayOut,
    /// Teaching, seeing the boxes (`teacher_sight` all or range): metres of cost a candidate
    /// pays per unit of distance (in normalized query numbers) between its query and the
    /// policy's mean query, so that of dodges about as good the teacher takes the one the
    /// policy leans to. A teacher that flips between a left and a right dodge teaches a mean
    /// between them, straight on. 0: it ignores the policy.
    pub follow_policy: f32,
    /// Seeing the boxes (`teacher_sight` all or range, and `mmrl bench oracle`): metres added
    /// to the character's radius when the planner tests its candidates and solves its time to
    /// the goal. Room for the character's drift from the play-out, and (teaching) for the
    /// policy's, which sees the boxes only through the sensor's cells. Oracle, 200 goals,
    /// synthetic: 0 m 0.595 success with the springs' play-out, 0.05 m 0.655; on the database
    /// (the config) 0.05 m 0.835, 0.1 m 0.84, 0.15 m 0.795.
    pub seeing_margin_m: f32,
    /// Seeing the boxes: control steps the look-ahead planner carries each candidate on for,
    /// after playing its first step on the character (see [`super::lookahead`]); 0: the
    /// sampled planner's one play-out of `horizon_s`.
    pub lookahead_steps: usize,
    /// Look-ahead planner: metres a plan pays whose first step, played on the database,
    /// stands, less the faster it goes (nothing from `walk_speed` up), beyond the
    /// look-ahead's walk of the goal. Where waiting and walking on reach the goal about as
    /// soon, the character walks on.
    pub standing_cost_m: f32,
    /// Look-ahead planner with a route (`task.route_points`): metres of cost a candidate pays
    /// for heading against the route's way (half at right angles, and for standing), so that
    /// of dodges about as good the teacher takes the side the route takes, which the policy
    /// is told.
    pub follow_route: f32,
    /// Path task: which hand-made query follows the path (see [`PathQuery`]); the teacher
    /// and `mmrl baseline`'s first line.
    pub path_query: PathQuery,
}

/// `scripted.path_query`: how the path task's hand-made controller writes its query.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PathQuery {
    /// The springs of the goal task chasing the path's point half a second ahead.
    Springs,
    /// The path's own points and directions at the query's future times, at the target
    /// speed (the authors' hand-made path following).
    Hand,
    /// The same with their corner revision: past a sharp corner the query runs on along the
    /// approach.
    Corner,
}

impl PathQuery {
    pub const ALL: [PathQuery; 3] = [PathQuery::Corner, PathQuery::Hand, PathQuery::Springs];

    pub fn name(self) -> &'static str {
        match self {
            PathQuery::Springs => "springs",
            PathQuery::Hand => "hand",
            PathQuery::Corner => "corner",
        }
    }
}

/// `scripted.play_out`: where the sampled planner expects a candidate velocity to take the
/// character over `horizon_s`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PlayOut {
    /// Where the springs that build the candidate's query go: what the query asks for.
    Springs,
    /// Where the database goes: the frame the matcher would play for the candidate's query,
    /// then that clip's own root motion. What the character would do if it kept asking, turns
    /// it cannot make included.
    Database,
}

/// `scripted.teacher_sight`: what the obstacle task's planner plans with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Sight {
    /// The character's sensor grid, as a game's controller would: the baseline's rival.
    Sensor,
    /// Every box exactly (true places and velocities, the whole area) with the sampled
    /// planner: a privileged teacher (the policy still sees only its sensor), and the
    /// yardstick of `mmrl bench oracle`; not a controller a game could have.
    All,
    /// The boxes that overlap the sensor's square now, exactly (true places, shapes and
    /// velocities), re-planned every step: what the sensor covers without its cells, so a
    /// teacher whose choices the policy's two channels (now and ahead) could explain.
    Range,
}

/// `scripted.planner`: how the controller finds its way through the sensor grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Planner {
    /// Head for the point ~1 m along the shortest grid path to the goal.
    Path,
    /// Play out candidate velocities (standing, walking and running in `directions`
    /// headings) with the same springs that build the query, drop those that run into a cell
    /// occupied now or in the look-ahead channel within `horizon_s`, and take the one that ends
    /// nearest the goal along the grid (a distance-to-goal field around the occupied cells).
    Sampled,
}

impl Default for ScriptedConfig {
    fn default() -> Self {
        Self {
            walk_speed: 1.3,
            run_speed: 3.5,
            run_distance: 4.0,
            slow_distance: 1.0,
            velocity_halflife: 0.27,
            rotation_halflife: 0.27,
            planner: Planner::Sampled,
            horizon_s: 1.0,
            directions: 16,
            teacher_sight: Sight::Sensor,
            play_out: PlayOut::Springs,
            follow_policy: 0.0,
            seeing_margin_m: 0.05,
            lookahead_steps: 0,
            standing_cost_m: 0.0,
            follow_route: 0.0,
            path_query: PathQuery::Corner,
        }
    }
}

/// `[scripted]`'s ranges (see [`Range`]).
pub const RANGES: &[Range] = &[
    Range::above("walk_speed", 0.0, 20.0),
    Range::above("run_speed", 0.0, 20.0),
    Range::above("run_distance", 0.0, 1000.0),
    Range::above("slow_distance", 0.0, 100.0),
    Range::above("velocity_halflife", 0.0, 10.0),
    Range::above("rotation_halflife", 0.0, 10.0),
    Range::above("horizon_s", 0.0, MAX_PLAY_OUT_S as f64),
    Range::closed("directions", 4.0, 256.0),
    Range::closed("follow_policy", 0.0, 1000.0),
    Range::closed("seeing_margin_m", 0.0, 2.0),
    Range::closed("lookahead_steps", 0.0, 25.0),
    Range::closed("standing_cost_m", 0.0, 10.0),
    Range::closed("follow_route", 0.0, 100.0),
];

impl ScriptedConfig {
    /// Whether this teacher can judge a policy's actions ([`Self::query_costs`]): it looks
    /// ahead (`lookahead_steps` > 0) and teaches seeing the boxes (`teacher_sight` all or
    /// range).
    pub fn judges_actions(&self) -> bool {
        self.lookahead_steps > 0 && self.teacher_sight != Sight::Sensor
    }

    /// Every key in its range ([`RANGES`]), and the keys that need each other set alike.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_ranges("scripted", self, RANGES)?;
        let sees = self.teacher_sight != Sight::Sensor;
        require(
            self.follow_policy == 0.0 || sees,
            "scripted.follow_policy",
            || {
                "needs scripted.teacher_sight = \"all\" or \"range\" \
             (the teacher on the sensor does not follow the policy)"
                    .into()
            },
        )?;
        Ok(())
    }
}
