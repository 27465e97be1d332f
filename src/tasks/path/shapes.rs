//! The paths to follow: drawn at random for training and evaluation (chains of straights, arcs
//! and corners), or given as a file of polylines (`--paths FILE`, `data/paths/`).
//!
//! ```
//! use mmrl::tasks::path::shapes::parse_paths;
//! let given = parse_paths(r#"[{"points": [[0, 0], [0, 5], [3, 5]], "speed": 1.3}]"#, "inline", 20.0).unwrap();
//! assert_eq!(given[0].way.length(), 8.0);
//! assert!(parse_paths(r#"[{"points": [[0, 0]], "speed": 1.3}]"#, "inline", 20.0).is_err());
//! ```

use super::config::PathConfig;
use crate::tasks::route::Polyline;
use glam::Vec2;
use rand::Rng;
use serde::Deserialize;
use std::f32::consts::PI;

/// Random paths and given ones are resampled to a point every this many metres.
pub const SAMPLE_SPACING_M: f32 = 0.1;
/// The most points a given path may have (a drawn one has a few hundred).
pub const MAX_GIVEN_POINTS: usize = 10_000;
/// The gentlest limits of the curvature curriculum: corners up to this many degrees, arcs
/// no tighter than this radius (m).
const GENTLE_CORNER_DEG: f32 = 30.0;
const GENTLE_RADIUS_M: f32 = 8.0;

/// A path to follow at a speed.
#[derive(Debug, Clone, PartialEq)]
pub struct GivenPath {
    pub name: String,
    /// Resampled every [`SAMPLE_SPACING_M`].
    pub way: Polyline,
    /// Target speed (m/s).
    pub speed: f32,
    /// Drawn with sharp corners (random paths; given ones: whether they turn by more than
    /// 60 degrees within a metre anywhere).
    pub cornered: bool,
}

/// A path as written in a paths file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PathEntry {
    #[serde(default)]
    name: Option<String>,
    points: Vec<[f64; 2]>,
    speed: f64,
}

/// The paths file: one path or a list of them.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum PathsFile {
    One(PathEntry),
    Many(Vec<PathEntry>),
}

/// Reads a paths file's text (`origin` names it in errors): a JSON object `{"points": [[x, z],
/// ...], "speed": v, "name": "..."}` or a list of them, each point inside `half_area` (m) of
/// the origin.
pub fn parse_paths(text: &str, origin: &str, half_area: f32) -> Result<Vec<GivenPath>, String> {
    let file: PathsFile = serde_json::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
    let entries = match file {
        PathsFile::One(entry) => vec![entry],
        PathsFile::Many(entries) => entries,
    };
    if entries.is_empty() {
        return Err(format!("{origin}: holds no path"));
    }
    entries
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            let name = e.name.unwrap_or_else(|| format!("path {i}"));
            given_path(&e.points, e.speed, half_area)
                .map(|mut p| {
                    p.name = name;
                    p
                })
                .map_err(|why| format!("{origin}: path {i}: {why}"))
        })
        .collect()
}

/// A path from raw points and a speed, checked: at least two points and at most
/// [`MAX_GIVEN_POINTS`], all finite and within `half_area` (m) of the origin, some length, a
/// speed in (0, 10] m/s. The error says what is wrong.
pub fn given_path(points: &[[f64; 2]], speed: f64, half_area: f32) -> Result<GivenPath, String> {
    if points.len() < 2 {
        return Err(format!("needs at least 2 points, got {}", points.len()));
    }
    if points.len() > MAX_GIVEN_POINTS {
        return Err(format!(
            "has {} points, more than {MAX_GIVEN_POINTS}",
            points.len()
        ));
    }
    if !(speed.is_finite() && speed > 0.0 && speed <= 10.0) {
        return Err(format!("speed must be in (0, 10] m/s, got {speed}"));
    }
    let mut way = Polyline::with_capacity(points.len());
    for (k, &[x, z]) in points.iter().enumerate() {
        if !(x.is_finite() && z.is_finite()) {
            return Err(format!("point {k} is not finite"));
        }
        let limit = half_area as f64;
        if x.abs() > limit || z.abs() > limit {
            return Err(format!(
                "point {k} ({x}, {z}) is beyond the coordinates' limit (|x|, |z| <= {limit} m)"
            ));
        }
        way.push(Vec2::new(x as f32, z as f32));
    }
    if way.length() < 2.0 * SAMPLE_SPACING_M {
        return Err(format!(
            "is {:.2} m long: too short to follow",
            way.length()
        ));
    }
    let way = way.resampled(SAMPLE_SPACING_M);
    let cornered = !corners(&way).is_empty();
    Ok(GivenPath {
        name: String::new(),
        way,
        speed: speed as f32,
        cornered,
    })
}

/// A corner of a path: where it turns by more than [`CORNER_DEG`] within a metre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// Arc length (m) of the sharpest point of the turn.
    pub s: f32,
    /// The turn's sign: of `before.perp_dot(after)` for the directions before and after it
    /// (-1 for a turn from +z towards +x).
    pub side: f32,
}

/// The turn (degrees) over [`CORNER_ARC_M`] that counts as a corner.
pub const CORNER_DEG: f32 = 60.0;
const CORNER_ARC_M: f32 = 1.0;

/// The signed turn (radians) of `way` from `s - 0.5` m to `s + 0.5` m.
fn turn_at(way: &Polyline, s: f32) -> f32 {
    let a = way.direction_at(s - 0.5 * CORNER_ARC_M);
    let b = way.direction_at(s + 0.5 * CORNER_ARC_M);
    a.perp_dot(b).atan2(a.dot(b))
}

/// The corners of `way`: each run of arc where it turns by more than [`CORNER_DEG`] within
/// [`CORNER_ARC_M`], at the run's middle (a sharp corner's vertex).
pub fn corners(way: &Polyline) -> Vec<Corner> {
    let threshold = CORNER_DEG.to_radians();
    let mut found = Vec::new();
    // (first s, last s, sum of turns) of the run so far.
    let mut run: Option<(f32, f32, f32)> = None;
    let close = |(first, last, turn): (f32, f32, f32)| Corner {
        s: 0.5 * (first + last),
        side: turn.signum(),
    };
    let steps = (way.length() / SAMPLE_SPACING_M) as usize;
    for k in 0..=steps {
        let s = k as f32 * SAMPLE_SPACING_M;
        let turn = turn_at(way, s);
        if turn.abs() > threshold {
            let (first, _, sum) = run.unwrap_or((s, s, 0.0));
            run = Some((first, s, sum + turn));
        } else if let Some(done) = run.take() {
            found.push(close(done));
        }
    }
    found.extend(run.map(close));
    found
}

/// Draws a random path from `start` heading `heading` (radians about +y: 0 is +z) for the
/// curvature curriculum at `sharpness` (0 gentle, 1 the config's limits), inside `half_area`
/// of the origin when a few draws allow.
pub fn random_path(
    config: &PathConfig,
    start: Vec2,
    heading: f32,
    sharpness: f32,
    half_area: f32,
    rng: &mut impl Rng,
) -> GivenPath {
    let run = rng.random::<f32>() < config.run_share;
    let [low, high] = if run {
        config.run_speed
    } else {
        config.walk_speed
    };
    let speed = rng.random_range(low..=high);
    let cornered = rng.random::<f32>() < config.corner_share;
    let mut way = Polyline::default();
    for _ in 0..20 {
        way = random_way(config, speed, cornered, start, heading, sharpness, rng);
        let inside = way
            .points()
            .iter()
            .all(|p| p.x.abs() <= half_area && p.y.abs() <= half_area);
        if inside {
            break;
        }
    }
    GivenPath {
        name: if cornered { "corners" } else { "smooth" }.into(),
        way,
        speed,
        cornered,
    }
}

/// One draw of [`random_path`]'s way: a first straight, then arcs and straights (and, when
/// `cornered`, sharp corners between them) until the drawn length.
fn random_way(
    config: &PathConfig,
    speed: f32,
    cornered: bool,
    start: Vec2,
    heading: f32,
    sharpness: f32,
    rng: &mut impl Rng,
) -> Polyline {
    let [low, high] = config.length_m;
    let length = rng.random_range(low..=high);
    let lerp = |gentle: f32, limit: f32| gentle + (limit - gentle) * sharpness;
    let max_corner = lerp(GENTLE_CORNER_DEG, config.max_corner_deg).to_radians();
    let min_radius = lerp(GENTLE_RADIUS_M, config.min_radius_m)
        .max(speed * speed / config.arc_lateral_accel)
        .min(GENTLE_RADIUS_M);
    let mut pen = Pen {
        way: Polyline::default(),
        at: start,
        heading,
    };
    pen.way.push(start);
    pen.straight(rng.random_range(1.0..4.0));
    while pen.way.length() < length {
        if cornered && rng.random::<f32>() < 0.5 {
            let turn = rng.random_range(CORNER_DEG.to_radians().min(max_corner)..=max_corner);
            pen.heading += if rng.random() { turn } else { -turn };
            pen.straight(rng.random_range(2.0..6.0));
        } else if rng.random() {
            let radius = rng.random_range(min_radius..=GENTLE_RADIUS_M.max(min_radius) + 2.0);
            let angle = rng.random_range(30f32.to_radians()..PI);
            pen.arc(radius, if rng.random() { angle } else { -angle });
        } else {
            pen.straight(rng.random_range(2.0..8.0));
        }
    }
    let mut cut = Polyline::with_capacity(pen.way.points().len());
    for k in 0..=((length / SAMPLE_SPACING_M) as usize) {
        cut.push(pen.way.point_at(k as f32 * SAMPLE_SPACING_M));
    }
    cut
}

/// Draws a way piece by piece, a point every [`SAMPLE_SPACING_M`].
struct Pen {
    way: Polyline,
    at: Vec2,
    /// Radians about +y (0 is +z, positive turns towards +x).
    heading: f32,
}

impl Pen {
    fn direction(&self) -> Vec2 {
        Vec2::new(self.heading.sin(), self.heading.cos())
    }

    fn straight(&mut self, length: f32) {
        let n = (length / SAMPLE_SPACING_M).ceil() as usize;
        let step = self.direction() * (length / n as f32);
        for _ in 0..n {
            self.at += step;
            self.way.push(self.at);
        }
    }

    /// An arc of `radius` (m) through `angle` radians (positive: towards +x).
    fn arc(&mut self, radius: f32, angle: f32) {
        let n = (radius * angle.abs() / SAMPLE_SPACING_M).ceil().max(1.0) as usize;
        let turn = angle / n as f32;
        let chord = 2.0 * radius * (0.5 * turn.abs()).sin();
        for _ in 0..n {
            self.heading += 0.5 * turn;
            self.at += self.direction() * chord;
            self.heading += 0.5 * turn;
            self.way.push(self.at);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn random_paths_have_their_length_speed_and_corners() {
        let config = PathConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut with, mut without) = (0, 0);
        for _ in 0..100 {
            let p = random_path(&config, Vec2::ZERO, 0.3, 1.0, 20.0, &mut rng);
            let length = p.way.length();
            assert!((19.8..=40.2).contains(&length), "{length}");
            let [w, r] = [config.walk_speed, config.run_speed];
            let walk = (w[0]..=w[1]).contains(&p.speed);
            assert!(walk || (r[0]..=r[1]).contains(&p.speed), "{}", p.speed);
            if p.cornered {
                with += !corners(&p.way).is_empty() as usize;
            } else {
                without += corners(&p.way).is_empty() as usize;
            }
        }
        assert!(with > 30 && without > 30, "{with} {without}");
    }

    #[test]
    fn a_square_has_four_corners_and_a_circle_none() {
        let square = given_path(
            &[[0.0, 0.0], [0.0, 4.0], [4.0, 4.0], [4.0, 0.0], [0.0, 0.0]],
            1.0,
            20.0,
        )
        .unwrap();
        let found = corners(&square.way);
        assert_eq!(found.len(), 3, "{found:?}");
        assert!(found.iter().all(|c| c.side == found[0].side));
        assert!((found[0].s - 4.0).abs() < 0.15, "{found:?}");
        let circle: Vec<[f64; 2]> = (0..=64)
            .map(|k| {
                let a = k as f64 / 64.0 * std::f64::consts::TAU;
                [5.0 * a.sin(), 5.0 * a.cos()]
            })
            .collect();
        assert!(!given_path(&circle, 1.0, 20.0).unwrap().cornered);
    }

    #[test]
    fn bad_paths_are_refused_with_the_reason() {
        let why = |points: &[[f64; 2]], speed: f64| given_path(points, speed, 20.0).unwrap_err();
        assert!(why(&[[0.0, 0.0]], 1.0).contains("at least 2 points"));
        assert!(why(&[[0.0, 0.0], [f64::NAN, 1.0]], 1.0).contains("point 1 is not finite"));
        assert!(why(&[[0.0, 0.0], [30.0, 1.0]], 1.0).contains("beyond the coordinates' limit"));
        assert!(why(&[[0.0, 0.0], [0.0, 5.0]], 0.0).contains("speed"));
        assert!(why(&[[0.0, 0.0], [0.0, 0.01]], 1.0).contains("too short"));
        let many = vec![[0.0, 0.0]; MAX_GIVEN_POINTS + 1];
        assert!(why(&many, 1.0).contains("more than"));
        let e = parse_paths("[]", "p.json", 20.0).unwrap_err();
        assert!(e.contains("p.json") && e.contains("no path"), "{e}");
        let e = parse_paths("{\"points\": 3}", "p.json", 20.0).unwrap_err();
        assert!(e.starts_with("p.json:"), "{e}");
    }
}
