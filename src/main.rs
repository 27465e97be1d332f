//! `mmrl`: train, evaluate, inspect and benchmark motion-matching policies.

mod cli;

use clap::Parser;
use cli::{BenchCommand, Cli, CliResult, Command};

fn run(cli: Cli) -> CliResult {
    match cli.command {
        None => cli::train::train(&cli.train),
        Some(Command::Train(args)) => cli::train::train(&args),
        Some(Command::Baseline {
            config,
            episodes,
            seed,
            paths,
            json,
        }) => cli::commands::baseline(&config, episodes, seed, paths.as_deref(), json),
        Some(Command::Db { config, json }) => cli::commands::db(&config, json),
        Some(Command::Bench { which }) => match which {
            BenchCommand::Search {
                config,
                queries,
                json,
            } => cli::bench::search(&config, queries, json),
            BenchCommand::Imitation {
                config,
                states,
                epochs,
                noise,
                mirror,
                json,
            } => cli::bench::imitation(&config, states, epochs, noise, mirror, json),
            BenchCommand::Runtime {
                bundle,
                seed,
                level: true,
                characters,
                goals,
                still_boxes,
                moving_boxes,
                json,
                ..
            } => {
                let options = cli::bench_level::LevelOptions {
                    characters,
                    goals,
                    still_boxes,
                    moving_boxes,
                    seed,
                };
                cli::bench_runtime::level(&bundle, &options, json)
            }
            BenchCommand::Runtime {
                bundle,
                episodes,
                seed,
                crowd,
                json,
                ..
            } => cli::bench_runtime::runtime(&bundle, episodes, seed, crowd, json),
            BenchCommand::Env {
                config,
                seconds,
                random_actions,
                json,
            } => cli::bench::env(&config, seconds, random_actions, json),
            BenchCommand::Reach {
                config,
                episodes,
                seed,
                speed,
                json,
            } => cli::bench::reach(&config, episodes, seed, speed, json),
            BenchCommand::Oracle {
                config,
                sight,
                episodes,
                seed,
                json,
            } => cli::bench::oracle(&config, &sight, episodes, seed, json),
            BenchCommand::Chooser {
                checkpoint,
                overrides,
                train_episodes,
                epochs,
                target,
                temperature,
                near_boxes,
                episodes,
                seed,
                json,
            } => {
                let opts = mmrl::rl::chooser::ChooserOptions {
                    target: target.into(),
                    epochs,
                    temperature,
                    ..Default::default()
                };
                let run = cli::bench_chooser::ChooserRun {
                    train_episodes,
                    episodes,
                    seed,
                    near_boxes,
                };
                cli::bench_chooser::chooser(&checkpoint, &overrides, &run, &opts, json)
            }
            BenchCommand::Live {
                checkpoint,
                overrides,
                goals,
                seed,
                limit_s,
                json,
            } => cli::bench::live(&checkpoint, &overrides, goals, seed, limit_s, json),
            BenchCommand::Ppo { json } => cli::train::bench_ppo(json),
            BenchCommand::Train {
                config,
                steps,
                json,
            } => cli::train::bench_train(&config, steps, json),
        },
        Some(Command::Synth { out }) => cli::commands::synth(&out),
        Some(Command::Inspect { dir, json }) => cli::train::inspect(&dir, json),
        Some(Command::Eval {
            checkpoint,
            episodes,
            seed,
            paths,
            overrides,
            component,
            json,
        }) => {
            let run = cli::train::EvalRun {
                episodes,
                seed,
                paths: paths.as_deref(),
            };
            cli::train::eval(&checkpoint, &run, &overrides, component, json)
        }
        Some(Command::Play(args)) => cli::play::play(&args),
        Some(Command::Plot { dir }) => cli::play::plot(&dir),
        Some(Command::Export {
            checkpoint,
            out,
            golden,
            seed,
        }) => cli::export::export(&checkpoint, &out, golden, seed),
        Some(Command::Serve(args)) => cli::serve::serve(&args),
    }
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {}", e.message);
        std::process::exit(e.code);
    }
}
