//! `mmrl bench`: search and environment speed, measured in one run.

use crate::cli::commands::{
    load_database, load_experiment, needs_motion_task, print_report, report_scripted, taught_env,
};
use crate::cli::{CliError, CliResult, ConfigArgs};
use mmrl::motion::envelope::trajectory_bounds;
use mmrl::motion::features::{Feature, TRAJECTORY_DIM};
use mmrl::motion::search::{agree, squared_distance, BruteForce, KdSearch, Match};
use mmrl::rl::env::{Done, Env};
use mmrl::rl::imitation::{fit_teacher, FitTeacherOptions};
use mmrl::tasks::baseline::episode_seed;
use mmrl::tasks::goal::{GoalEnv, OBSERVATION_SIZE};
use mmrl::tasks::goal_chain::{play_goal_chain, GoalChainReport};
use mmrl::tasks::live::{LiveSim, PolicyFn};
use mmrl::tasks::obstacles::reachability::Reachability;
use mmrl::tasks::obstacles::{ground, ObstacleEnv};
use mmrl::tasks::scripted::{trajectory_towards, Sight};
use mmrl::tasks::task_env::TaskEnv;
use mmrl::tasks::TaskKind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

#[derive(serde::Serialize)]
struct SearchBench {
    frames: usize,
    searchable_frames: usize,
    queries: usize,
    /// Plain nearest-neighbour queries.
    kdtree_us_per_query: f64,
    brute_us_per_query: f64,
    speedup: f64,
    /// As the matcher searches: bounded by the cost of the frame playing now.
    kdtree_bounded_us_per_query: f64,
    bounded_speedup: f64,
    /// The bounding-box search the matcher uses: plain and bounded.
    blocks_us_per_query: f64,
    blocks_speedup: f64,
    blocks_bounded_us_per_query: f64,
    blocks_bounded_speedup: f64,
    /// Queries where a k-d tree or block answer (plain or bounded) disagrees with brute force.
    mismatches: usize,
    /// Queries where the block search names another frame than brute force (0: bit-exact).
    blocks_frame_differences: usize,
}

pub fn search(config: &ConfigArgs, queries: usize, json: bool) -> CliResult {
    let exp = load_experiment(config)?;
    let (db, search) = load_database(&exp)?;
    let mut rng = ChaCha8Rng::seed_from_u64(exp.experiment.seed);
    // Half the queries: searchable frames' features with noise; half: the scripted
    // controller's own. Each comes with the frame "playing" when it is asked.
    let mut qs: Vec<(Feature, usize)> = (0..queries / 2)
        .map(|_| {
            let frame = db.searchable[rng.random_range(0..db.searchable.len())] as usize;
            let f = db.features[frame];
            (
                std::array::from_fn(|d| f[d] + 0.3 * (rng.random::<f32>() - 0.5)),
                frame,
            )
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
        qs.push((env.matcher.query(&traj), env.matcher.frame));
        if env.step(&traj, &mut obs).done != Done::No {
            episode += 1;
            env.reset(episode_seed(exp.experiment.seed, episode), &mut obs);
        }
    }
    let bounds: Vec<f32> = qs
        .iter()
        .map(|(q, frame)| squared_distance(q, &db.features[*frame]))
        .collect();
    let brute = BruteForce::new(&db);
    let kdtree = KdSearch::new(&db);
    // Each search answers every query, timed: plain, then bounded as the matcher asks.
    let answer = |search: &dyn Fn(&Feature) -> Match| {
        timed(|| qs.iter().map(|(q, _)| search(q)).collect::<Vec<_>>())
    };
    let answer_within = |search: &dyn Fn(&Feature, f32) -> Option<Match>| {
        timed(|| {
            qs.iter()
                .zip(&bounds)
                .map(|((q, _), b)| search(q, *b))
                .collect::<Vec<_>>()
        })
    };
    let (kd, kd_s) = answer(&|q| kdtree.nearest(q));
    let (bounded, bounded_s) = answer_within(&|q, b| kdtree.nearest_within(q, b));
    let (bl, bl_s) = answer(&|q| search.nearest(q));
    let (bl_bounded, bl_bounded_s) = answer_within(&|q, b| search.nearest_within(q, b));
    let (bf, bf_s) = answer(&|q| brute.nearest(q));
    let bounded_ok = |m: &Option<Match>, i: usize| match m {
        Some(m) => agree(m, &bf[i]),
        // Nothing within the bound: brute force must find nothing better either.
        None => bf[i].cost > bounds[i] * (1.0 - 1e-5),
    };
    let mismatches = (0..qs.len())
        .filter(|&i| {
            !agree(&kd[i], &bf[i])
                || !bounded_ok(&bounded[i], i)
                || !agree(&bl[i], &bf[i])
                || !bounded_ok(&bl_bounded[i], i)
        })
        .count();
    let blocks_frame_differences = (0..qs.len())
        .filter(|&i| {
            let within = (bf[i].cost < bounds[i]).then_some(bf[i].frame);
            bl[i].frame != bf[i].frame || bl_bounded[i].map(|m| m.frame) != within
        })
        .count();
    let n = qs.len().max(1) as f64;
    print_report(
        &SearchBench {
            frames: db.frame_count(),
            searchable_frames: db.searchable.len(),
            queries: qs.len(),
            kdtree_us_per_query: kd_s * 1e6 / n,
            brute_us_per_query: bf_s * 1e6 / n,
            speedup: bf_s / kd_s.max(1e-12),
            kdtree_bounded_us_per_query: bounded_s * 1e6 / n,
            bounded_speedup: bf_s / bounded_s.max(1e-12),
            blocks_us_per_query: bl_s * 1e6 / n,
            blocks_speedup: bf_s / bl_s.max(1e-12),
            blocks_bounded_us_per_query: bl_bounded_s * 1e6 / n,
            blocks_bounded_speedup: bf_s / bl_bounded_s.max(1e-12),
            mismatches,
            blocks_frame_differences,
        },
        json,
    );
    Ok(())
}

/// `f()` and the seconds it took.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let start = Instant::now();
    let out = f();
    (out, start.elapsed().as_secs_f64())
}

#[derive(serde::Serialize)]
struct EnvBench {
    steps: u64,
    episodes: u64,
    seconds: f64,
    steps_per_s: f64,
    frames_per_step: usize,
}

pub fn env(config: &ConfigArgs, seconds: f32, random_actions: bool, json: bool) -> CliResult {
    let exp = load_experiment(config)?;
    needs_motion_task(&exp)?;
    let (db, search) = load_database(&exp)?;
    let (low, high) = trajectory_bounds(&db);
    let mut env = TaskEnv::new(db, search, &exp.motion, &exp.task);
    let mut obs = vec![0f32; env.observation_spec().size()];
    let mut traj = [0f32; TRAJECTORY_DIM];
    let mut rng = ChaCha8Rng::seed_from_u64(exp.experiment.seed);
    let (mut steps, mut episodes) = (0u64, 0u64);
    env.reset(episode_seed(exp.experiment.seed, 0), &mut obs);
    let start = Instant::now();
    while start.elapsed().as_secs_f32() < seconds {
        for _ in 0..256 {
            if random_actions {
                for k in 0..TRAJECTORY_DIM {
                    traj[k] = rng.random_range(low[k]..=high[k]);
                }
            } else {
                env.scripted_query(&exp.scripted, Sight::Sensor, &mut traj);
            }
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
            frames_per_step: env.goal_env().matcher.step_frames,
        },
        json,
    );
    Ok(())
}

#[derive(serde::Serialize)]
struct ReachBench {
    episodes: usize,
    speed_m_per_s: f32,
    /// Episodes whose goal the point could reach before the time limit.
    reachable_rate: f32,
    /// Mean over those episodes.
    mean_earliest_arrival_s: f32,
    seconds: f64,
}

/// The experiment of `mmrl bench NAME`, which must be the obstacle task, over `episodes` >= 1.
fn obstacle_experiment(
    config: &ConfigArgs,
    name: &str,
    episodes: usize,
) -> Result<mmrl::config::Experiment, CliError> {
    let exp = load_experiment(config)?;
    if exp.task.kind != TaskKind::Obstacles {
        return Err(CliError::input(format!(
            "bench {name} needs the obstacle task (task.kind = \"obstacles\")"
        )));
    }
    if episodes == 0 {
        return Err(CliError::input("--episodes must be >= 1"));
    }
    Ok(exp)
}

/// Grid cell (m) of the reachability search: a box moves under 2 cm per grid step.
const REACH_CELL_M: f32 = 0.2;

pub fn reach(config: &ConfigArgs, episodes: usize, seed: u64, speed: f32, json: bool) -> CliResult {
    let exp = obstacle_experiment(config, "reach", episodes)?;
    if !(speed.is_finite() && speed > 0.0) {
        return Err(CliError::input(format!("--speed must be > 0, got {speed}")));
    }
    let (db, search) = load_database(&exp)?;
    let task = &exp.task;
    let mut env = ObstacleEnv::new(db, search, &exp.motion, task);
    let mut obs = vec![0f32; env.observation_spec().size()];
    let mut reach = Reachability::new(env.origin, task.area_size / 2.0, REACH_CELL_M);
    let max_s = task.max_steps as f32 * env.inner.step_seconds();
    let start = Instant::now();
    let arrivals: Vec<Option<f32>> = (0..episodes)
        .map(|i| {
            env.reset(episode_seed(seed, i), &mut obs);
            reach.recenter(env.origin);
            reach.earliest_arrival(
                &env.boxes,
                ground(env.inner.matcher.root_position),
                ground(env.inner.goal),
                speed,
                task.character_radius_m,
                task.success_radius_m,
                max_s,
            )
        })
        .collect();
    let reached: Vec<f32> = arrivals.iter().flatten().copied().collect();
    print_report(
        &ReachBench {
            episodes,
            speed_m_per_s: speed,
            reachable_rate: reached.len() as f32 / episodes as f32,
            mean_earliest_arrival_s: reached.iter().sum::<f32>() / reached.len().max(1) as f32,
            seconds: start.elapsed().as_secs_f64(),
        },
        json,
    );
    Ok(())
}

/// The scripted controller with its planner seeing the boxes themselves: `sight` is `all`
/// ([`Sight::All`]) or `range` ([`Sight::Range`]).
pub fn oracle(
    config: &ConfigArgs,
    sight: &str,
    episodes: usize,
    seed: u64,
    json: bool,
) -> CliResult {
    let exp = obstacle_experiment(config, "oracle", episodes)?;
    let sight = if sight == "range" {
        Sight::Range
    } else {
        Sight::All
    };
    report_scripted(&exp, sight, episodes, seed, json)
}

/// `mmrl bench imitation`: [`fit_teacher`] on the config's taught envs and network.
pub fn imitation(
    config: &ConfigArgs,
    states: usize,
    epochs: usize,
    noise: Option<f32>,
    mirror: bool,
    json: bool,
) -> CliResult {
    let exp = load_experiment(config)?;
    if exp.task.kind == TaskKind::PointMass {
        return Err(CliError::input(
            "bench imitation needs a motion task (task.kind = \"goal\" or \"obstacles\")",
        ));
    }
    let noise_std = noise.unwrap_or(exp.policy.init_log_std.exp());
    if !(noise_std.is_finite() && noise_std >= 0.0) {
        return Err(CliError::input(format!(
            "--noise must be >= 0, got {noise_std}"
        )));
    }
    let opts = FitTeacherOptions {
        states,
        epochs,
        minibatch_size: exp.ppo.minibatch_size,
        learning_rate: exp.ppo.learning_rate,
        max_grad_norm: exp.ppo.max_grad_norm,
        noise_std,
        seed: exp.experiment.seed,
        threads: exp.ppo.threads,
        normalize_obs: exp.ppo.normalize_obs,
        mirror,
        ..FitTeacherOptions::default()
    };
    let (db, search) = load_database(&exp)?;
    let envs = (0..exp.ppo.num_envs)
        .map(|_| taught_env(&exp, &db, &search))
        .collect();
    let report = fit_teacher(envs, &exp.policy, &opts)
        .map_err(|why| CliError::input(format!("bench imitation --states {states}: {why}")))?;
    if json {
        print_report(&report, true);
    } else {
        print!("{report}");
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct LiveBench {
    checkpoint: String,
    policy: GoalChainReport,
    /// The scripted planner that sees every box (the obstacle policy's teacher) on the same
    /// goals.
    planner_seeing_every_box: GoalChainReport,
    /// The policy's median time over the planner's.
    median_time_ratio: f32,
    seconds: f64,
}

/// `mmrl bench live`: [`play_goal_chain`] with the checkpoint's policy, then with the planner
/// that sees every box, from the same start and goal seeds.
pub fn live(
    checkpoint: &std::path::Path,
    overrides: &[String],
    goals: usize,
    seed: u64,
    limit_s: f32,
    json: bool,
) -> CliResult {
    if goals == 0 {
        return Err(CliError::input("--goals must be >= 1"));
    }
    if !(limit_s.is_finite() && limit_s > 0.0) {
        return Err(CliError::input(format!(
            "--limit-s must be > 0, got {limit_s}"
        )));
    }
    let (exp, act) = crate::cli::serve::checkpoint_policy(checkpoint, overrides)?;
    needs_motion_task(&exp)?;
    let (db, search) = load_database(&exp)?;
    let started = Instant::now();
    let sim = |policy: Option<PolicyFn>| {
        let env = TaskEnv::new(db.clone(), search.clone(), &exp.motion, &exp.task);
        LiveSim::new(env, policy, exp.scripted, seed)
    };
    let by_policy = play_goal_chain(&mut sim(Some(act)), goals, seed, limit_s);
    let mut planned = sim(None);
    planned.set_scripted_sight(Sight::All);
    let by_planner = play_goal_chain(&mut planned, goals, seed, limit_s);
    print_report(
        &LiveBench {
            checkpoint: checkpoint.display().to_string(),
            median_time_ratio: by_policy.median_time_s / by_planner.median_time_s,
            policy: by_policy,
            planner_seeing_every_box: by_planner,
            seconds: started.elapsed().as_secs_f64(),
        },
        json,
    );
    Ok(())
}
