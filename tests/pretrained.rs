//! The policies shipped in checkpoints/pretrained/: they load, match their config's network,
//! and reach README's figures on a short evaluation.

mod common;

use common::mmrl;
use mmrl::config::Experiment;

/// Checks the shipped run `name` against `configs/<name>.toml` and evaluates it on `episodes`
/// episodes; returns the success rate.
fn check(name: &str, episodes: usize) -> f64 {
    let root = env!("CARGO_MANIFEST_DIR");
    let run = format!("{root}/checkpoints/pretrained/{name}");
    let policy = mmrl::rl::load_policy(run.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    let config = Experiment::load(format!("{root}/configs/{name}.toml").as_ref(), &[]).unwrap();
    assert_eq!(
        policy.meta.architecture.policy, config.policy,
        "{name}: retrain it with configs/{name}.toml"
    );
    let shipped = Experiment::from_toml_str(&policy.config_toml, "shipped", &[]).unwrap();
    assert_eq!(
        shipped, config,
        "{name}: its config.toml is not configs/{name}.toml"
    );
    let episodes = episodes.to_string();
    let args = [
        "eval",
        "--checkpoint",
        &run,
        "--episodes",
        &episodes,
        "--seed",
        "7",
        "--json",
    ];
    let (code, out, err) = mmrl(&args);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    report["success_rate"].as_f64().unwrap()
}

#[test]
fn the_shipped_goal_policy_reaches_its_goals() {
    let success = check("goal", 100);
    assert!(success >= 0.95, "success {success} (README: 1.00)");
}

#[test]
fn the_shipped_obstacle_policy_reaches_its_readme_figure() {
    // README: 0.77 on 1,000 episodes; 100 episodes vary by about 0.05.
    let success = check("obstacles", 100);
    assert!(success >= 0.67, "success {success} (README: 0.77)");
}

#[test]
fn the_shipped_route_policy_reaches_its_readme_figure() {
    // Its proposals chosen by the look-ahead (`[play]`): 0.967 on 1,000 episodes (README:
    // 0.966, the mean of three training seeds);
    // 100 episodes vary by about 0.03 at that rate, and another CPU moves a run's figures
    // by about as much again.
    let success = check("navigate", 100);
    assert!(success >= 0.90, "success {success} (1,000 episodes: 0.967)");
}

#[test]
fn the_shipped_level_policy_reaches_its_figure_among_moving_boxes() {
    // docs/results.md: 0.804 on 1,000 episodes of 200 moving boxes (its level figure is
    // `mmrl bench runtime --level`'s, on an exported bundle); 100 episodes vary by about 0.05.
    let success = check("level", 100);
    assert!(
        success >= 0.70,
        "success {success} (docs/results.md: 0.804)"
    );
}

#[test]
fn the_shipped_path_policy_follows_its_paths() {
    // docs/results.md: 0.995 on 1,000 random paths (1.00 smooth, 0.99 with corners).
    let success = check("path", 100);
    assert!(
        success >= 0.95,
        "success {success} (docs/results.md: 0.995)"
    );
}
