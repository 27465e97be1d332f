//! `mmrl bench runtime`: a bundle played through the runtime the C library wraps, on the
//! episodes `mmrl eval` plays (same starts, goals and boxes), timed step by step.

use crate::cli::bench_level::LevelOptions;
use crate::cli::{CliError, CliResult};
use glam::Vec3;
use mmrl::export::bundle::Bundle;
use mmrl::motion::block_search::BlockSearch;
use mmrl::rl::env::Env;
use mmrl::runtime::{BoxMotion, Character, SharedBundle};
use mmrl::tasks::baseline::episode_seed;
use mmrl::tasks::task_env::TaskEnv;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

#[derive(serde::Serialize)]
struct RuntimeBench {
    task: String,
    /// Loading the bundle: reading and hashing its files, building the search (ms).
    load_ms: f64,
    episodes: usize,
    /// Goals reached with no box touched, within the task's step limit, as `mmrl eval`
    /// counts them; on the path task, paths followed to their end within that limit (where
    /// eval also fails a path strayed from or walked too slowly).
    success_rate: f32,
    collision_rate: f32,
    timeout_rate: f32,
    control_steps: u64,
    /// One control step through `Character::step`: the policy, the search, the frames'
    /// poses, the boxes and the sensor (us).
    step_us_mean: f64,
    step_us_p99: f64,
    /// The policy's forward pass alone (us).
    policy_us: f64,
    /// Resident memory one `Character::load` added (MB; Linux only).
    own_load_mb: Option<f64>,
    crowd: Option<Crowd>,
}

/// Characters of one [`SharedBundle`], each walking to its own goal.
#[derive(serde::Serialize)]
struct Crowd {
    characters: usize,
    /// `SharedBundle::load` (ms), and the resident memory it added (MB; Linux only).
    shared_load_ms: f64,
    shared_load_mb: Option<f64>,
    /// One more character of it: `Character::from_shared` (ms), its resident memory (kB).
    create_ms_each: f64,
    memory_kb_each: Option<f64>,
    /// One 60 Hz game frame of one character, averaged over 10 s of all of them (us).
    frame_us_each: f64,
    goals_reached: usize,
}

/// The process's resident memory (MB), where `/proc` tells it.
fn resident_mb() -> Option<f64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: f64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096.0 / 1e6)
}

fn grown(before: Option<f64>, after: Option<f64>, per: usize) -> Option<f64> {
    Some((after? - before?) / per as f64)
}

/// `n` characters of one load of `bundle`, walking for 10 s at 60 Hz, each to a goal 8 m
/// off in its own direction.
fn crowd(bundle: &Path, n: usize) -> Result<Crowd, String> {
    let memory = resident_mb();
    let start = Instant::now();
    let shared = SharedBundle::load(bundle)?;
    let shared_load_ms = start.elapsed().as_secs_f64() * 1e3;
    let loaded = resident_mb();
    let start = Instant::now();
    let mut characters = (0..n)
        .map(|_| Character::from_shared(&shared))
        .collect::<Result<Vec<_>, _>>()?;
    let create_ms_each = start.elapsed().as_secs_f64() * 1e3 / n as f64;
    let created = resident_mb();
    for (i, c) in characters.iter_mut().enumerate() {
        let angle = i as f32 * std::f32::consts::TAU / n as f32;
        c.set_goal(8.0 * angle.sin(), 8.0 * angle.cos())?;
    }
    let frames = 600;
    let start = Instant::now();
    for _ in 0..frames {
        for c in &mut characters {
            c.step(1.0 / 60.0)?;
        }
    }
    let frame_us_each = start.elapsed().as_secs_f64() * 1e6 / (frames * n) as f64;
    Ok(Crowd {
        characters: n,
        shared_load_ms,
        shared_load_mb: grown(memory, loaded, 1),
        create_ms_each,
        memory_kb_each: grown(loaded, created, n).map(|mb| mb * 1e3),
        frame_us_each,
        goals_reached: characters
            .iter()
            .filter(|c| c.state().goals_reached > 0)
            .count(),
    })
}

pub fn runtime(
    bundle: &Path,
    episodes: usize,
    seed: u64,
    crowd_size: usize,
    json: bool,
) -> CliResult {
    if episodes == 0 {
        return Err(CliError::input("--episodes must be at least 1"));
    }
    let memory = resident_mb();
    let start = Instant::now();
    let mut character = Character::load(bundle)?;
    let load_ms = start.elapsed().as_secs_f64() * 1e3;
    // The boxes of eval's episodes, handed in once, move as eval moves them.
    character.set_box_motion(BoxMotion::AsTrained);
    let own_load_mb = grown(memory, resident_mb(), 1);
    let Bundle {
        experiment,
        database,
        mut policy,
        manifest,
    } = Bundle::load(bundle)?;
    let db = Arc::new(database);
    let search = Arc::new(BlockSearch::new(&db));
    let mut reference = TaskEnv::new(db, search, &experiment.motion, &experiment.task);
    let mut obs = vec![0f32; reference.observation_spec().size()];
    let (mut successes, mut collisions, mut times) = (0, 0, Vec::new());
    for i in 0..episodes {
        reference.reset(episode_seed(seed, i), &mut obs);
        let g = reference.goal_env();
        let facing = g.matcher.root_rotation * Vec3::Z;
        let root = g.matcher.root_position;
        let (frame, goal) = (g.matcher.frame, g.goal);
        character.reset(root.x, root.z, facing.x.atan2(facing.z), Some(frame))?;
        if let Some(o) = reference.obstacles() {
            character.set_boxes(&o.boxes)?;
        }
        match reference.path_task() {
            Some(p) => {
                let points: Vec<[f32; 2]> =
                    p.path.way.points().iter().map(|v| v.to_array()).collect();
                character.set_path(&points, p.path.speed)?
            }
            None => character.set_goal(goal.x, goal.z)?,
        }
        for _ in 0..experiment.task.max_steps {
            let t = Instant::now();
            character.step(manifest.control_step_s)?;
            times.push(t.elapsed().as_secs_f64() * 1e6);
            let s = character.state();
            if s.collisions > 0 {
                collisions += 1;
                break;
            }
            if s.goals_reached > 0 {
                successes += 1;
                break;
            }
        }
    }
    let mut action = vec![0f32; manifest.action.size];
    let observation = character.observe().to_vec();
    let t = Instant::now();
    for _ in 0..1000 {
        policy.act(&observation, &mut action);
    }
    let policy_us = t.elapsed().as_secs_f64() * 1e3;
    let control_steps = times.len() as u64;
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    times.sort_by(f64::total_cmp);
    let p99 = times.get(times.len() * 99 / 100).copied().unwrap_or(0.0);
    let n = episodes as f32;
    let report = RuntimeBench {
        task: manifest.task,
        load_ms,
        episodes,
        success_rate: successes as f32 / n,
        collision_rate: collisions as f32 / n,
        timeout_rate: (episodes - successes - collisions) as f32 / n,
        control_steps,
        step_us_mean: mean,
        step_us_p99: p99,
        policy_us,
        own_load_mb,
        crowd: match crowd_size {
            0 => None,
            n => Some(crowd(bundle, n)?),
        },
    };
    if json {
        println!("{}", serde_json::to_string(&report).expect("JSON"));
    } else {
        println!(
            "{} bundle: loaded in {:.0} ms; {} episodes: success {:.3}, collisions {:.3}, timeouts {:.3}\n\
             one control step {:.1} us (p99 {:.1} us) over {} steps; the policy alone {:.1} us",
            report.task,
            report.load_ms,
            report.episodes,
            report.success_rate,
            report.collision_rate,
            report.timeout_rate,
            report.step_us_mean,
            report.step_us_p99,
            report.control_steps,
            report.policy_us
        );
        let mb = |m: Option<f64>| m.map_or("?".into(), |m| format!("{m:.1} MB"));
        println!("one Character::load: {}", mb(report.own_load_mb));
        if let Some(c) = &report.crowd {
            println!(
                "a crowd of {} sharing one load ({:.0} ms, {}): {:.2} ms and {:.0} kB each; \
                 a 60 Hz frame {:.1} us each; {} of {} reached their goal in 10 s",
                c.characters,
                c.shared_load_ms,
                mb(c.shared_load_mb),
                c.create_ms_each,
                c.memory_kb_each.unwrap_or(f64::NAN),
                c.frame_us_each,
                c.goals_reached,
                c.characters
            );
        }
    }
    Ok(())
}

/// `mmrl bench runtime --level` (see [`crate::cli::bench_level`]).
pub fn level(bundle: &Path, options: &LevelOptions, json: bool) -> CliResult {
    if options.characters == 0 || options.goals == 0 {
        return Err(CliError::input(
            "--characters and --goals must be at least 1",
        ));
    }
    let report = crate::cli::bench_level::level(bundle, options)?;
    if json {
        println!("{}", serde_json::to_string(&report).expect("JSON"));
    } else {
        report.print();
    }
    Ok(())
}
