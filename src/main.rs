//! `mmrl`: train, evaluate, inspect and benchmark motion-matching policies.

mod cli;

use clap::Parser;
use cli::{BenchCommand, Cli, CliError, CliResult, Command};

fn run(cli: Cli) -> CliResult {
    match cli.command {
        None | Some(Command::Train(_)) => Err(CliError::runtime("training is not built yet")),
        Some(Command::Baseline {
            config,
            episodes,
            seed,
            json,
        }) => cli::commands::baseline(&config, episodes, seed, json),
        Some(Command::Db { config, json }) => cli::commands::db(&config, json),
        Some(Command::Bench { which }) => match which {
            BenchCommand::Search {
                config,
                queries,
                json,
            } => cli::bench::search(&config, queries, json),
            BenchCommand::Env {
                config,
                seconds,
                json,
            } => cli::bench::env(&config, seconds, json),
        },
        Some(Command::Synth { out }) => cli::commands::synth(&out),
        Some(Command::Play(args)) => cli::play::play(&args),
        Some(Command::Plot { dir }) => cli::play::plot(&dir),
    }
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {}", e.message);
        std::process::exit(e.code);
    }
}
