//! `mmrl bench chooser`: can a network learn the teacher's choice among a policy's proposals?
//! (See [`mmrl::rl::chooser`].) Collects states with the policy driving (a component drawn
//! by its weight each step), fits the scorer, then plays the evaluation goals with the
//! policy's means chosen by it, beside the policy's own likeliest choice.

use crate::cli::commands::{load_database, print_report, task_env};
use crate::cli::{CliError, CliResult};
use glam::{Vec2, Vec3};
use mmrl::config::Experiment;
use mmrl::policy::mixture::{draw_component, likeliest};
use mmrl::policy::observation::ObservationSpec;
use mmrl::rl::chooser::{fit_chooser, ChoiceData, ChooserOptions, ChooserReport};
use mmrl::rl::env::Env;
use mmrl::tasks::baseline::{run_episodes_on, EpisodeSummary};
use mmrl::tasks::obstacles::ground;
use mmrl::tasks::task_env::TaskEnv;
use mmrl::tasks::TaskKind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Picks a component from an observation, the components' means and their log weights.
type Choose<'a> = dyn FnMut(&[f32], &[f32], &[f32]) -> usize + 'a;

/// Numbers per box of `--near-boxes`: centre (2), axis (2), half size (2), velocity (2),
/// distance, in the character's frame.
const BOX_NUMBERS: usize = 9;

/// Appends the `n` boxes nearest the character, exactly, in its frame (zeros and a far
/// distance where there are fewer).
fn push_near_boxes(env: &TaskEnv, n: usize, out: &mut Vec<f32>) {
    if n == 0 {
        return;
    }
    let o = env.obstacles().expect("the obstacle task");
    let m = &o.inner.matcher;
    let (at, inv) = (ground(m.root_position), m.root_rotation.inverse());
    let local = |v: Vec2| {
        let w = inv * Vec3::new(v.x, 0.0, v.y);
        Vec2::new(w.x, w.z)
    };
    let mut near: Vec<(f32, usize)> = o
        .boxes
        .iter()
        .enumerate()
        .map(|(i, b)| (b.distance(at), i))
        .collect();
    near.sort_by(|x, y| x.0.total_cmp(&y.0));
    for j in 0..n {
        match near.get(j) {
            Some(&(d, i)) => {
                let b = &o.boxes[i];
                let (c, mut axis, v) = (local(b.center - at), local(b.axis), local(b.velocity));
                if axis.y < 0.0 {
                    axis = -axis; // a box's axis has no direction
                }
                let h = b.half_extents;
                out.extend_from_slice(&[c.x, c.y, axis.x, axis.y, h.x, h.y, v.x, v.y, d]);
            }
            None => out.extend_from_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 50.0]),
        }
    }
}

/// Seeds of the collected episodes: far from the evaluation's.
const COLLECT_SEED: u64 = 4_000_000;

#[derive(serde::Serialize)]
struct ChooserBench {
    checkpoint: String,
    collected_episodes: usize,
    states: usize,
    fit: ChooserReport,
    /// The evaluation goals played with the policy's likeliest component, and with the
    /// chooser's pick among the components.
    likeliest: EpisodeSummary,
    chosen: EpisodeSummary,
}

/// What `mmrl bench chooser` collects and plays.
pub struct ChooserRun {
    /// Episodes to collect states from (every 5th held out).
    pub train_episodes: usize,
    /// Evaluation episodes, and their seed.
    pub episodes: usize,
    pub seed: u64,
    /// Boxes nearest the character shown to the scorer exactly.
    pub near_boxes: usize,
}

pub fn chooser(
    checkpoint: &Path,
    overrides: &[String],
    run: &ChooserRun,
    opts: &ChooserOptions,
    json: bool,
) -> CliResult {
    let &ChooserRun {
        train_episodes,
        episodes,
        seed,
        near_boxes,
    } = run;
    let mut policy = mmrl::rl::load_policy(checkpoint)?;
    let origin = format!("{} (its config.toml)", checkpoint.display());
    let exp = Experiment::from_toml_str(&policy.config_toml, &origin, overrides)?;
    let (k, a) = (policy.components(), policy.action_size());
    if exp.task.kind != TaskKind::Obstacles || !exp.scripted.judges_actions() || k < 2 {
        return Err(CliError::input(
            "bench chooser: needs a mixture policy of the obstacle task with a look-ahead teacher \
             that sees the boxes (scripted.lookahead_steps > 0, scripted.teacher_sight \"all\" or \"range\")",
        ));
    }
    let (db, search) = load_database(&exp)?;
    let env = task_env(&exp, &db, &search, None);
    let policy_spec = env.observation_spec();
    // The scorer's state: the policy's, then the nearest boxes exactly.
    let seen = policy_spec.grid_len() + policy_spec.state;
    let spec = ObservationSpec {
        state: policy_spec.state + near_boxes * BOX_NUMBERS,
        critic: 0,
        ..policy_spec
    };
    // What the scorer reads of a state, written into `row`.
    let scorer_row = |env: &TaskEnv, obs: &[f32], row: &mut Vec<f32>| {
        row.clear();
        row.extend_from_slice(&obs[..seen]);
        push_near_boxes(env, near_boxes, row);
    };
    let mut row = Vec::with_capacity(seen + near_boxes * BOX_NUMBERS);
    // 1. Collect: the policy drives, drawing a component by its weight.
    let mut data = ChoiceData::new(spec, k, a);
    let (mut means, mut log_weights, mut costs) = (vec![0f32; k * a], vec![0f32; k], vec![0f32; k]);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xC0113C7);
    let mut episode = 0usize;
    run_episodes_on(env, train_episodes, COLLECT_SEED, |env, obs, action| {
        if env.goal_env().steps == 0 {
            episode += 1;
        }
        policy.act_components(obs, &mut means, &mut log_weights);
        if env.teacher_query_costs(&exp.scripted, &means, &mut costs) {
            scorer_row(env, obs, &mut row);
            data.push(
                &row,
                &means,
                &costs,
                &log_weights,
                episode.is_multiple_of(5),
            );
        }
        let c = draw_component(&log_weights, rng.random());
        action.copy_from_slice(&means[c * a..][..a]);
    });
    // 2. Fit.
    let (mut chooser, fit) = fit_chooser(&data, &exp.policy, opts).map_err(CliError::input)?;
    // 3. Play the evaluation goals both ways.
    let mut play = |choose: &mut Choose, policy: &mut mmrl::rl::LoadedPolicy| {
        let env = task_env(&exp, &db, &search, None);
        let (mut means, mut log_weights) = (vec![0f32; k * a], vec![0f32; k]);
        run_episodes_on(env, episodes, seed, |env, obs, action| {
            policy.act_components(obs, &mut means, &mut log_weights);
            scorer_row(env, obs, &mut row);
            let c = choose(&row, &means, &log_weights);
            action.copy_from_slice(&means[c * a..][..a]);
        })
    };
    let by_weights = play(&mut |_, _, lw| likeliest(lw), &mut policy);
    let chosen = play(
        &mut |obs, means, lw| chooser.choose(obs, means, lw),
        &mut policy,
    );
    print_report(
        &ChooserBench {
            checkpoint: checkpoint.display().to_string(),
            collected_episodes: train_episodes,
            states: data.len(),
            fit,
            likeliest: by_weights,
            chosen,
        },
        json,
    );
    Ok(())
}
