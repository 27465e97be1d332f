//! Property test: random valid configs, drawn from the documented ranges (each section's
//! `RANGES`), run a few steps of each task without a panic, a NaN or a slow step.

use mmrl::config::Experiment;
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::Database;
use mmrl::rl::env::{Done, Env};
use mmrl::tasks::obstacles::ObstacleEnv;
use mmrl::tasks::task_env::TaughtEnv;
use mmrl::validate::Range;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// No env step (with the teacher's planning) and no layout check may take longer.
const STEP_BOUND: Duration = Duration::from_secs(3);
const CHECK_BOUND: Duration = Duration::from_secs(15);

/// A value of `range`: often one of its ends, where bugs live, else anywhere inside.
fn draw(range: &Range, integer: bool, rng: &mut ChaCha8Rng) -> f64 {
    let span = range.max - range.min;
    let low = if range.above_min {
        range.min + span * 1e-3
    } else {
        range.min
    };
    let x = match rng.random_range(0..5) {
        0 => low,
        1 => range.max,
        2 => low + (range.max - low) * rng.random::<f64>().powi(4),
        _ => low + (range.max - low) * rng.random::<f64>(),
    };
    if integer {
        x.round()
            .clamp(range.min.ceil() + range.above_min as u8 as f64, range.max)
    } else {
        x
    }
}

/// `--set` overrides of `share` of the keys in `ranges`, in section `name`, whose defaults
/// are `defaults`.
fn draw_section(
    name: &str,
    defaults: &toml::Value,
    ranges: &[Range],
    share: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<String> {
    let mut sets = Vec::new();
    for range in ranges {
        if !rng.random_bool(share) {
            continue;
        }
        let default = range.key.split('.').try_fold(defaults, |v, k| v.get(k));
        let value = match default {
            Some(toml::Value::Array(items)) => {
                let integer = items.first().is_some_and(|v| v.is_integer());
                let mut xs: Vec<f64> = (0..items.len())
                    .map(|_| draw(range, integer, rng))
                    .collect();
                xs.sort_by(f64::total_cmp);
                let xs: Vec<String> = xs.iter().map(|x| format!("{x:?}")).collect();
                format!("[{}]", xs.join(", "))
            }
            Some(toml::Value::Integer(_)) => format!("{}", draw(range, true, rng) as i64),
            _ => format!("{:?}", draw(range, false, rng)),
        };
        sets.push(format!("{name}.{}={value}", range.key));
    }
    sets
}

fn pick<'a>(options: &[&'a str], rng: &mut ChaCha8Rng) -> &'a str {
    options[rng.random_range(0..options.len())]
}

/// A random valid experiment of `kind` (redrawn while the keys that bound each other
/// disagree), and the overrides that made it.
fn random_experiment(kind: &str, motion: bool, rng: &mut ChaCha8Rng) -> (Experiment, Vec<String>) {
    let defaults = toml::Value::try_from(Experiment::default()).unwrap();
    for _ in 0..1000 {
        let mut sets = vec![format!("task.kind=\"{kind}\"")];
        sets.extend(draw_section(
            "task",
            &defaults["task"],
            mmrl::tasks::RANGES,
            0.4,
            rng,
        ));
        let scripted = mmrl::tasks::scripted::RANGES;
        sets.extend(draw_section(
            "scripted",
            &defaults["scripted"],
            scripted,
            0.4,
            rng,
        ));
        if motion {
            let ranges = mmrl::motion::settings::RANGES;
            sets.extend(draw_section(
                "motion",
                &defaults["motion"],
                ranges,
                0.4,
                rng,
            ));
        }
        for (key, options) in [
            ("scripted.teacher_sight", &["sensor", "all", "range"][..]),
            ("scripted.planner", &["path", "sampled"]),
            ("scripted.play_out", &["springs", "database"]),
        ] {
            sets.push(format!("{key}=\"{}\"", pick(options, rng)));
        }
        for key in [
            "task.path_progress",
            "task.sensor_coverage",
            "task.observe_previous_query",
        ] {
            sets.push(format!("{key}={}", rng.random_bool(0.5)));
        }
        if let Ok(exp) = Experiment::from_toml_str("", "property", &sets) {
            return (exp, sets);
        }
    }
    panic!("no valid {kind} config in 1000 draws: the ranges and the relations disagree");
}

/// Resets and steps `env` with random actions (some far outside the usual ±3), asking the
/// teacher too; every number finite and every step within [`STEP_BOUND`].
fn run_steps(env: &mut TaughtEnv, steps: usize, rng: &mut ChaCha8Rng, sets: &[String]) -> Duration {
    let mut obs = vec![0f32; env.observation_spec().size()];
    let mut action = vec![0f32; env.action_size()];
    let mut taught = vec![0f32; env.action_size()];
    let mut slowest = Duration::ZERO;
    env.reset(rng.random(), &mut obs);
    assert!(
        obs.iter().all(|x| x.is_finite()),
        "reset observation: {sets:?}"
    );
    for _ in 0..steps {
        let scale = if rng.random_bool(0.2) { 100.0 } else { 3.0 };
        action
            .iter_mut()
            .for_each(|a| *a = rng.random_range(-scale..=scale));
        let start = Instant::now();
        env.teacher_action(&action, &mut taught);
        let step = env.step(&action, &mut obs);
        slowest = slowest.max(start.elapsed());
        assert!(
            start.elapsed() < STEP_BOUND,
            "{:?} step: {sets:?}",
            start.elapsed()
        );
        assert!(taught.iter().all(|x| x.is_finite()), "teacher: {sets:?}");
        assert!(step.reward.is_finite(), "reward: {sets:?}");
        assert!(obs.iter().all(|x| x.is_finite()), "observation: {sets:?}");
        if step.done != Done::No {
            env.reset(rng.random(), &mut obs);
        }
    }
    slowest
}

#[test]
fn random_valid_configs_step_without_panic_nan_or_stall() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let defaults = Experiment::default();
    let db = Arc::new(Database::load(&defaults.motion).unwrap());
    let search = Arc::new(BlockSearch::new(&db));
    let (mut runs, mut refused, mut slowest) = (0, 0, Duration::ZERO);
    for case in 0..48 {
        let kind = if case % 2 == 0 { "goal" } else { "obstacles" };
        // A few cases redraw the motion keys too, which needs its own database.
        let motion = case % 16 == 15;
        let (exp, sets) = random_experiment(kind, motion, &mut rng);
        let (db, search) = if motion {
            let db = Arc::new(Database::load(&exp.motion).expect("a valid motion config"));
            let search = Arc::new(BlockSearch::new(&db));
            (db, search)
        } else {
            (db.clone(), search.clone())
        };
        if kind == "obstacles" {
            let start = Instant::now();
            let check = ObstacleEnv::new(db.clone(), search.clone(), &exp.motion, &exp.task)
                .check_layouts(exp.experiment.seed);
            assert!(
                start.elapsed() < CHECK_BOUND,
                "{:?} check: {sets:?}",
                start.elapsed()
            );
            if check.is_err() {
                refused += 1;
                continue;
            }
        }
        let mut env = TaughtEnv::new(db, search, &exp.motion, &exp.task, exp.scripted);
        slowest = slowest.max(run_steps(&mut env, 12, &mut rng, &sets));
        runs += 1;
    }
    println!(
        "{runs} configs stepped, {refused} refused by the layout check, slowest step {slowest:?}"
    );
    assert!(runs >= 30, "only {runs} of 48 configs ran");
}
