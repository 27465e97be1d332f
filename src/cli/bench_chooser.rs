//! `mmrl bench chooser`: can a network learn the teacher's choice among a policy's proposals?
//! (See [`mmrl::rl::chooser`].) Collects states with the policy driving (a component drawn
//! by its weight each step), fits the scorer, then plays the evaluation goals with the
//! policy's means chosen by it, beside the policy's own likeliest choice.

use crate::cli::commands::{load_database, print_report, task_env};
use crate::cli::{CliError, CliResult};
use mmrl::config::Experiment;
use mmrl::policy::mixture::{draw_component, likeliest};
use mmrl::rl::chooser::{fit_chooser, ChoiceData, ChooserOptions, ChooserReport};
use mmrl::rl::env::Env;
use mmrl::tasks::baseline::{run_episodes_on, EpisodeSummary};
use mmrl::tasks::TaskKind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Picks a component from an observation, the components' means and their log weights.
type Choose<'a> = dyn FnMut(&[f32], &[f32], &[f32]) -> usize + 'a;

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

pub fn chooser(
    checkpoint: &Path,
    overrides: &[String],
    train_episodes: usize,
    episodes: usize,
    seed: u64,
    opts: &ChooserOptions,
    json: bool,
) -> CliResult {
    let mut policy = mmrl::rl::load_policy(checkpoint)?;
    let origin = format!("{} (its config.toml)", checkpoint.display());
    let exp = Experiment::from_toml_str(&policy.config_toml, &origin, overrides)?;
    let (k, a) = (policy.components(), policy.action_size());
    if exp.task.kind != TaskKind::Obstacles || !exp.scripted.judges_actions() || k < 2 {
        return Err(CliError::input(
            "bench chooser: needs a mixture policy of the obstacle task whose config's teacher \
             looks ahead seeing the boxes (scripted.lookahead_steps > 0)",
        ));
    }
    let (db, search) = load_database(&exp)?;
    let env = task_env(&exp, &db, &search, None);
    let spec = env.observation_spec();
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
            data.push(
                obs,
                &means,
                &costs,
                likeliest(&log_weights),
                episode.is_multiple_of(5),
            );
        }
        let c = draw_component(&log_weights, rng.random());
        action.copy_from_slice(&means[c * a..][..a]);
    });
    // 2. Fit.
    let (mut chooser, fit) = fit_chooser(&data, &exp.policy, opts).map_err(CliError::input)?;
    // 3. Play the evaluation goals both ways.
    let play = |choose: &mut Choose, policy: &mut mmrl::rl::LoadedPolicy| {
        let env = task_env(&exp, &db, &search, None);
        let (mut means, mut log_weights) = (vec![0f32; k * a], vec![0f32; k]);
        run_episodes_on(env, episodes, seed, |_, obs, action| {
            policy.act_components(obs, &mut means, &mut log_weights);
            let c = choose(obs, &means, &log_weights);
            action.copy_from_slice(&means[c * a..][..a]);
        })
    };
    let by_weights = play(&mut |_, _, lw| likeliest(lw), &mut policy);
    let chosen = play(&mut |obs, means, _| chooser.choose(obs, means), &mut policy);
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
