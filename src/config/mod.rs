//! Experiment configuration: one TOML file, every key overridable from the command line.
//!
//! ```
//! use mmrl::config::Experiment;
//! let exp = Experiment::from_toml_str("[task]\nmax_steps = 50\n", "inline", &["ppo.num_envs=4".into()]).unwrap();
//! assert_eq!(exp.task.max_steps, 50);
//! assert_eq!(exp.ppo.num_envs, 4);
//! ```

use crate::motion::settings::MotionConfig;
pub mod learning;

use crate::tasks::play::{can_look_ahead, PlayChoice, PlayConfig};
use crate::tasks::scripted::ScriptedConfig;
use crate::tasks::TaskConfig;
use crate::validate::{require, ConfigError, Range};
use learning::{CheckpointConfig, PolicyConfig, PpoConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `[experiment]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentInfo {
    pub name: String,
    pub seed: u64,
}

impl Default for ExperimentInfo {
    fn default() -> Self {
        Self {
            name: "experiment".into(),
            seed: 1,
        }
    }
}

/// A whole experiment, as resolved from its file and overrides.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Experiment {
    pub experiment: ExperimentInfo,
    pub motion: MotionConfig,
    pub task: TaskConfig,
    pub scripted: ScriptedConfig,
    pub policy: PolicyConfig,
    pub ppo: PpoConfig,
    pub checkpoint: CheckpointConfig,
    pub play: PlayConfig,
}

/// Parses one `KEY=VALUE` override into `table`. The value is read as a TOML value, and as a
/// plain string when it is not one.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), String> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| format!("--set {assignment:?}: expected KEY=VALUE"))?;
    let key = key.trim();
    let raw = raw.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("parsed table has v"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("--set {assignment:?}: bad key {key:?}"));
    }
    let mut node = table;
    for (i, part) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = entry
            .as_table_mut()
            .ok_or_else(|| format!("--set {key}: {} is not a table", parts[..=i].join(".")))?;
    }
    node.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

impl Experiment {
    /// Reads `path`, applies `overrides` (`KEY=VALUE`), checks every value.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Experiment, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Self::from_toml_str(&text, &path.display().to_string(), overrides)
    }

    /// Parses config text; `origin` names it in errors.
    pub fn from_toml_str(
        text: &str,
        origin: &str,
        overrides: &[String],
    ) -> Result<Experiment, String> {
        let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].lines().count().max(1))
                .unwrap_or(0);
            format!("{origin}:{line}: {}", e.message())
        })?;
        for assignment in overrides {
            apply_override(&mut table, assignment)?;
        }
        let experiment: Experiment = serde_path_to_error::deserialize(table).map_err(|e| {
            let key = e.path().to_string();
            let message = e.inner().message().to_string();
            if key == "." || key.is_empty() {
                format!("{origin}: {message}")
            } else {
                format!("{origin}: {key}: {message}")
            }
        })?;
        experiment
            .validate()
            .map_err(|e| format!("{origin}: {e}"))?;
        Ok(experiment)
    }

    /// Checks every section; the message names the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let name = &self.experiment.name;
        let plain = !name.is_empty() && !name.contains(['/', '\\']) && !name.starts_with('.');
        require(plain, "experiment.name", || {
            format!("must be a plain folder name, got {name:?}")
        })?;
        self.motion.validate()?;
        self.task.validate()?;
        self.scripted.validate()?;
        self.policy.validate()?;
        self.ppo.validate()?;
        self.checkpoint.validate()?;
        let judged = self.ppo.teacher_cost_temperature_m > 0.0;
        let judges = self.policy.mixture_components > 1 && self.scripted.judges_actions();
        require(!judged || judges, "ppo.teacher_cost_temperature_m", || {
            "needs a mixture policy (policy.mixture_components > 1) and a look-ahead teacher \
             that sees the boxes (scripted.lookahead_steps > 0, teacher_sight \"all\" or \"range\")"
                .into()
        })?;
        self.play.validate()?;
        let looks = self.play.choice == PlayChoice::Lookahead;
        let can = can_look_ahead(&self.task, &self.scripted) && self.policy.mixture_components > 1;
        require(!looks || can, "play.choice", || {
            "\"lookahead\" needs the obstacle task, a mixture policy (policy.mixture_components > 1) \
             and a look-ahead planner (scripted.lookahead_steps > 0)"
                .into()
        })?;
        Ok(())
    }

    /// Every section's numeric ranges (its `RANGES`), as `(section, ranges)`: what
    /// [`Self::validate`] checks and docs/configuration.md lists.
    pub fn ranges() -> [(&'static str, &'static [Range]); 8] {
        [
            ("motion", crate::motion::settings::RANGES),
            ("task", crate::tasks::RANGES),
            ("task", crate::tasks::path::RANGES),
            ("scripted", crate::tasks::scripted::RANGES),
            ("policy", crate::config::learning::POLICY_RANGES),
            ("ppo", crate::config::learning::PPO_RANGES),
            ("checkpoint", crate::config::learning::CHECKPOINT_RANGES),
            ("play", crate::tasks::play::RANGES),
        ]
    }

    /// The resolved config as TOML (saved with checkpoints).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("an experiment serializes to TOML")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_read_toml_values_and_fall_back_to_strings() {
        let mut t = toml::Table::new();
        apply_override(&mut t, "a.b=3").unwrap();
        apply_override(&mut t, "a.c=some/path").unwrap();
        apply_override(&mut t, "a.d=[1, 2]").unwrap();
        assert_eq!(t["a"]["b"].as_integer(), Some(3));
        assert_eq!(t["a"]["c"].as_str(), Some("some/path"));
        assert_eq!(t["a"]["d"].as_array().map(|a| a.len()), Some(2));
        assert!(apply_override(&mut t, "a.b.c=1")
            .unwrap_err()
            .contains("a.b is not a table"));
        assert!(apply_override(&mut t, "novalue").is_err());
    }

    #[test]
    fn the_look_ahead_choice_needs_a_task_it_can_judge() {
        let parse = |toml: &str| Experiment::from_toml_str(toml, "x.toml", &[]);
        for bad in [
            "[play]\nchoice = \"lookahead\"\n",
            "[play]\nchoice = \"anywhere\"\n",
        ] {
            let e = parse(bad).unwrap_err();
            assert!(e.contains("play.choice"), "{e}");
        }
        for (bad, key) in [
            (
                "[play]\nlookahead_margin_m = -1\n",
                "play.lookahead_margin_m",
            ),
            ("[play]\nstanding_cost_m = 11\n", "play.standing_cost_m"),
            (
                "[scripted]\nstanding_cost_m = -0.5\n",
                "scripted.standing_cost_m",
            ),
        ] {
            let e = parse(bad).unwrap_err();
            assert!(e.contains(key), "{e}");
        }
        let navigate = std::fs::read_to_string("configs/navigate.toml").unwrap();
        let exp = parse(&navigate).unwrap();
        assert_eq!(exp.play.choice, PlayChoice::Lookahead);
        assert_eq!(exp.play.judge(&exp.scripted).seeing_margin_m, 0.0);
    }

    #[test]
    fn errors_name_the_key() {
        let e = Experiment::from_toml_str("[task]\nmax_stepz = 3\n", "x.toml", &[]).unwrap_err();
        assert!(e.contains("task") && e.contains("max_stepz"), "{e}");
        let e =
            Experiment::from_toml_str("[task]\nmax_steps = \"many\"\n", "x.toml", &[]).unwrap_err();
        assert!(e.contains("task.max_steps"), "{e}");
        let e = Experiment::from_toml_str("", "x.toml", &["task.success_radius_m=-1".into()])
            .unwrap_err();
        assert!(e.contains("task.success_radius_m"), "{e}");
        for (set, key) in [
            ("task.contact_rays=65", "task.contact_rays"),
            (
                "task.contact_speeds_m_s=[1, -1]",
                "task.contact_speeds_m_s[1]",
            ),
            ("task.contact_horizon_s=0", "task.contact_horizon_s"),
        ] {
            let e = Experiment::from_toml_str("", "x.toml", &[set.into()]).unwrap_err();
            assert!(e.contains(key), "{e}");
        }
        let e = Experiment::from_toml_str("[task\n", "x.toml", &[]).unwrap_err();
        assert!(e.starts_with("x.toml:1:"), "{e}");
        let e = Experiment::from_toml_str("", "x.toml", &["motion.bvh_dir=/no/such/dir".into()])
            .unwrap_err();
        assert!(
            e.contains("motion.bvh_dir") && e.contains("/no/such/dir"),
            "{e}"
        );
    }
}
