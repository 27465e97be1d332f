//! Smoke tests that PPO makes progress on the motion tasks within a tiny budget (the full
//! convergence runs are `scripts/convergence.sh`).

use mmrl::config::Experiment;
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::Database;
use mmrl::rl::{self, TrainSetup};
use mmrl::tasks::baseline::run_baseline;
use mmrl::tasks::baseline::{run_episodes, EpisodeSummary};
use mmrl::tasks::scripted::Sight;
use mmrl::tasks::task_env::{TaskEnv, TaughtEnv};
use std::sync::Arc;

/// Trains `exp` for its budget and evaluates the result and an untrained policy on the same
/// episodes.
fn train_and_compare(exp: &Experiment, episodes: usize) -> (EpisodeSummary, EpisodeSummary) {
    let db = Arc::new(Database::load(&exp.motion).unwrap());
    let search = Arc::new(BlockSearch::new(&db));
    // The scripted controller teaches only when `ppo.teacher_coef` > 0.
    let make = |_: usize| TaughtEnv {
        env: TaskEnv::new(db.clone(), search.clone(), &exp.motion, &exp.task),
        teacher: exp.scripted,
    };
    let toml = exp.to_toml();
    let run = |steps: u64| {
        let dir = tempfile::tempdir().unwrap();
        let mut ppo = exp.ppo.clone();
        ppo.total_steps = steps;
        let setup = TrainSetup {
            policy: &exp.policy,
            ppo: &ppo,
            checkpoint: &exp.checkpoint,
            seed: exp.experiment.seed,
            out_dir: dir.path(),
            resume: false,
            experiment: "smoke",
            task: "smoke",
            resolved_config: &toml,
            progress: false,
        };
        let mut policy = rl::train(&setup, &make).unwrap().policy;
        run_episodes(
            db.clone(),
            search.clone(),
            &exp.motion,
            &exp.task,
            episodes,
            99,
            |_, obs, action| policy.act(obs, action),
        )
    };
    let untrained = run((exp.ppo.num_envs * exp.ppo.rollout_steps) as u64);
    let trained = run(exp.ppo.total_steps);
    println!("untrained {untrained:?}\ntrained {trained:?}");
    (untrained, trained)
}

#[test]
fn ppo_learns_to_walk_to_nearby_goals() {
    let exp = Experiment::from_toml_str(
        "[task]\nkind = \"goal\"\ngoal_range_m = 4.0\nmax_steps = 60\n\
         [ppo]\ntotal_steps = 60000\nnum_envs = 8\nrollout_steps = 64\nlearning_rate = 0.002\nthreads = 2\n",
        "smoke",
        &[],
    )
    .unwrap();
    let (before, after) = train_and_compare(&exp, 40);
    // Measured on training seeds 1-4 (one machine): the final distance falls to 0.04-0.14 of
    // the untrained policy's, the return to 0.08-0.24 of it; each bound sits more than twice
    // that spread beyond the worst seed, and an untrained policy (learning rate 1e-12) stays
    // at 1.0. Success (+0.23 to +0.80 on the 40 episodes) varies too much to bound.
    assert!(
        after.mean_final_distance_m < 0.4 * before.mean_final_distance_m,
        "{before:?}\n{after:?}"
    );
    assert!(
        after.mean_return > 0.6 * before.mean_return,
        "{before:?}\n{after:?}"
    );
}

#[test]
fn ppo_learns_to_reach_goals_among_boxes() {
    let exp = Experiment::from_toml_str(
        "[task]\nkind = \"obstacles\"\ngoal_range_m = 4.0\nmax_steps = 60\nobstacle_count = 15\narea_size = 16.0\n\
         [ppo]\ntotal_steps = 60000\nnum_envs = 8\nrollout_steps = 64\nlearning_rate = 0.002\nthreads = 2\n",
        "smoke",
        &[],
    )
    .unwrap();
    let (before, after) = train_and_compare(&exp, 40);
    // On this budget it learns to head for the goal (it ends nearer), not yet to dodge:
    // collisions are what the full runs are for. Measured on training seeds 1-4 (one
    // machine): the final distance falls to 0.57-0.67 of the untrained policy's, so the bound
    // sits twice that spread above the worst seed; an untrained policy (learning rate 1e-12)
    // stays at 1.0. The return (0.72-0.87 of the untrained one's) varies too much to bound:
    // a bound of 0.85 failed on another CPU.
    assert!(
        after.mean_final_distance_m < 0.87 * before.mean_final_distance_m,
        "{before:?}\n{after:?}"
    );
}

/// The smoke test above with the scripted controller as teacher (`ppo.teacher_coef`), seeing
/// what `teacher_sight` says, playing its candidates out as `play_out` says and following the
/// policy's query as `follow_policy` says, teaching a policy of `mixture_components`
/// Gaussians.
fn taught_policy_learns_to_dodge(
    teacher_sight: &str,
    play_out: &str,
    follow_policy: f32,
    mixture_components: usize,
) {
    let exp = Experiment::from_toml_str(
        &format!(
            "[task]\nkind = \"obstacles\"\ngoal_range_m = 4.0\nmax_steps = 60\nobstacle_count = 15\narea_size = 16.0\n\
             [ppo]\ntotal_steps = 60000\nnum_envs = 8\nrollout_steps = 64\nlearning_rate = 0.002\nthreads = 2\n\
             teacher_coef = 1.0\nteacher_fraction = 1.0\n\
             [scripted]\nteacher_sight = \"{teacher_sight}\"\nplay_out = \"{play_out}\"\n\
             follow_policy = {follow_policy:?}\n\
             [policy]\nmixture_components = {mixture_components}\n"
        ),
        "smoke",
        &[],
    )
    .unwrap();
    let (before, after) = train_and_compare(&exp, 40);
    let db = Arc::new(Database::load(&exp.motion).unwrap());
    let search = Arc::new(BlockSearch::new(&db));
    let scripted = run_baseline(
        db,
        search,
        &exp.motion,
        &exp.task,
        &exp.scripted,
        Sight::Sensor,
        40,
        99,
    );
    println!("teacher_sight {teacher_sight}, play_out {play_out}: scripted {scripted:?}");
    // Measured on training seeds 1-5 (one machine), both teachers: success 0 -> 0.90-0.95,
    // collisions 0.80-0.90 -> 0.05-0.10, so both bounds hold by more than twice the spread;
    // an untrained policy (learning rate 1e-12) stays at 0 success.
    assert!(
        after.success_rate >= before.success_rate + 0.3,
        "{before:?}\n{after:?}"
    );
    assert!(
        after.collision_rate <= before.collision_rate - 0.2,
        "{before:?}\n{after:?}"
    );
}

#[test]
fn taught_policy_learns_to_dodge_boxes_on_a_tiny_budget() {
    taught_policy_learns_to_dodge("sensor", "springs", 0.0, 1);
}

#[test]
fn taught_by_a_planner_that_sees_every_box_the_policy_learns_to_dodge_on_a_tiny_budget() {
    // As configs/obstacles.toml teaches: seeing every box, candidates played out on the clips,
    // of dodges about as good the one the policy leans to. One Gaussian, not the config's
    // mixture: on this budget a mixture of 4 learnt to dodge on 9 of 10 training seeds, and
    // on seed 2 not at all (0.025 success, with or without following the policy, and at
    // 1.5 times the steps), so a test of it fails on some CPUs. Mixtures are tested on the
    // point mass (tests/ppo.rs).
    taught_policy_learns_to_dodge("all", "database", 0.03, 1);
}

#[test]
fn ppo_learns_to_follow_paths() {
    let root = env!("CARGO_MANIFEST_DIR");
    let exp = Experiment::load(
        format!("{root}/configs/path.toml").as_ref(),
        &[
            "ppo.total_steps=100000".into(),
            "task.path.length_m=[10.0, 15.0]".into(),
        ],
    )
    .unwrap();
    let (before, after) = train_and_compare(&exp, 40);
    let deviation = |s: &EpisodeSummary| {
        let p = s.path.as_ref().unwrap();
        let groups = [p.smooth.as_ref(), p.corners.as_ref()];
        let n: usize = groups.iter().flatten().map(|g| g.episodes).sum();
        let sum: f32 = groups
            .iter()
            .flatten()
            .map(|g| g.mean_deviation_m * g.episodes as f32)
            .sum();
        sum / n as f32
    };
    // Measured on training seeds 1-4 (one machine): success 0.925-0.975 against 0.20-0.275
    // for the policy of one update (+0.70 to +0.75), the mean distance from the path 0.23-0.29
    // of that policy's; each bound sits more than twice the spread beyond the worst seed.
    // Trained at learning rate 1e-12 (untrained): success 0.10, deviation 0.75 m, as the
    // one-update policy's.
    assert!(
        after.success_rate >= before.success_rate + 0.5,
        "{before:?}\n{after:?}"
    );
    assert!(
        deviation(&after) < 0.5 * deviation(&before),
        "{before:?}\n{after:?}"
    );
}
