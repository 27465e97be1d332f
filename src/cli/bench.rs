//! `mmrl bench`: search and environment speed, measured in one run.

use crate::cli::commands::{load_database, load_experiment, print_report};
use crate::cli::{CliResult, ConfigArgs};
use mmrl::motion::features::{Feature, FEATURE_DIM, TRAJECTORY_DIM};
use mmrl::motion::search::{agree, BruteForce};
use mmrl::rl::env::{Done, Env};
use mmrl::tasks::baseline::episode_seed;
use mmrl::tasks::goal::{GoalEnv, OBSERVATION_SIZE};
use mmrl::tasks::scripted::trajectory_towards;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

#[derive(serde::Serialize)]
struct SearchBench {
    frames: usize,
    searchable_frames: usize,
    queries: usize,
    kdtree_us_per_query: f64,
    brute_us_per_query: f64,
    speedup: f64,
    mismatches: usize,
}

pub fn search(config: &ConfigArgs, queries: usize, json: bool) -> CliResult {
    let exp = load_experiment(config)?;
    let (db, search) = load_database(&exp)?;
    let mut rng = ChaCha8Rng::seed_from_u64(exp.experiment.seed);
    // Half the queries: database features with noise; half: the scripted controller's own.
    let mut qs: Vec<Feature> = (0..queries / 2)
        .map(|_| {
            let f = db.features[rng.random_range(0..db.frame_count())];
            std::array::from_fn(|d| f[d] + 0.3 * (rng.random::<f32>() - 0.5))
        })
        .collect();
    let mut env = GoalEnv::new(db.clone(), search.clone(), &exp.motion, &exp.task);
    let mut obs = [0f32; OBSERVATION_SIZE];
    let mut traj = [0f32; TRAJECTORY_DIM];
    let mut episode = 0;
    env.reset(episode_seed(exp.experiment.seed, episode), &mut obs);
    while qs.len() < queries {
        let v = exp
            .scripted
            .desired_velocity(env.matcher.root_position, env.goal);
        trajectory_towards(&env.matcher, v, &exp.scripted, &mut traj);
        qs.push(env.matcher.query(&traj));
        if env.step(&traj, &mut obs).done != Done::No {
            episode += 1;
            env.reset(episode_seed(exp.experiment.seed, episode), &mut obs);
        }
    }
    let brute = BruteForce::new(&db);
    let t = Instant::now();
    let kd: Vec<_> = qs.iter().map(|q| search.nearest(q)).collect();
    let kd_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let bf: Vec<_> = qs.iter().map(|q| brute.nearest(q)).collect();
    let bf_s = t.elapsed().as_secs_f64();
    let mismatches = kd.iter().zip(&bf).filter(|(a, b)| !agree(a, b)).count();
    let n = qs.len().max(1) as f64;
    debug_assert_eq!(FEATURE_DIM, qs.first().map_or(FEATURE_DIM, |q| q.len()));
    print_report(
        &SearchBench {
            frames: db.frame_count(),
            searchable_frames: db.searchable.len(),
            queries: qs.len(),
            kdtree_us_per_query: kd_s * 1e6 / n,
            brute_us_per_query: bf_s * 1e6 / n,
            speedup: bf_s / kd_s.max(1e-12),
            mismatches,
        },
        json,
    );
    Ok(())
}

#[derive(serde::Serialize)]
struct EnvBench {
    steps: u64,
    episodes: u64,
    seconds: f64,
    steps_per_s: f64,
    frames_per_step: usize,
}

pub fn env(config: &ConfigArgs, seconds: f32, json: bool) -> CliResult {
    let exp = load_experiment(config)?;
    let (db, search) = load_database(&exp)?;
    let mut env = GoalEnv::new(db, search, &exp.motion, &exp.task);
    let mut obs = [0f32; OBSERVATION_SIZE];
    let mut traj = [0f32; TRAJECTORY_DIM];
    let (mut steps, mut episodes) = (0u64, 0u64);
    env.reset(episode_seed(exp.experiment.seed, 0), &mut obs);
    let start = Instant::now();
    while start.elapsed().as_secs_f32() < seconds {
        for _ in 0..256 {
            let v = exp
                .scripted
                .desired_velocity(env.matcher.root_position, env.goal);
            trajectory_towards(&env.matcher, v, &exp.scripted, &mut traj);
            steps += 1;
            if env.step(&traj, &mut obs).done != Done::No {
                episodes += 1;
                env.reset(
                    episode_seed(exp.experiment.seed, episodes as usize),
                    &mut obs,
                );
            }
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    print_report(
        &EnvBench {
            steps,
            episodes,
            seconds: elapsed,
            steps_per_s: steps as f64 / elapsed,
            frames_per_step: env.matcher.step_frames,
        },
        json,
    );
    Ok(())
}
