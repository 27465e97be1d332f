//! One way to check config values: every check names its key, and fails with a
//! [`ConfigError`] that says what the value must be and what it was.
//!
//! ```
//! use mmrl::validate::{at_least, positive, ConfigError};
//! assert!(positive("task.area_size", 40.0f32).is_ok());
//! let err: ConfigError = positive("task.area_size", -1.0f32).unwrap_err();
//! assert_eq!(err.to_string(), "task.area_size must be > 0, got -1");
//! assert_eq!(err.key, "task.area_size");
//! assert!(at_least("ppo.num_envs", 0, 1).is_err());
//! ```

use std::fmt::Display;

/// A config value out of its range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key} {rule}")]
pub struct ConfigError {
    /// The dotted key, e.g. `task.area_size`.
    pub key: String,
    /// What is wrong, e.g. `must be > 0, got -1`.
    pub rule: String,
}

/// `Ok` when `ok`, else the error `key rule()`.
pub fn require(ok: bool, key: &str, rule: impl FnOnce() -> String) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError {
            key: key.to_string(),
            rule: rule(),
        })
    }
}

/// A finite number above zero.
pub fn positive<T: Into<f64> + Display + Copy>(key: &str, v: T) -> Result<(), ConfigError> {
    let x: f64 = v.into();
    require(x.is_finite() && x > 0.0, key, || {
        format!("must be > 0, got {v}")
    })
}

/// A finite number, zero or more.
pub fn non_negative<T: Into<f64> + Display + Copy>(key: &str, v: T) -> Result<(), ConfigError> {
    let x: f64 = v.into();
    require(x.is_finite() && x >= 0.0, key, || {
        format!("must be >= 0, got {v}")
    })
}

/// A count of at least `min`.
pub fn at_least(key: &str, v: usize, min: usize) -> Result<(), ConfigError> {
    require(v >= min, key, || format!("must be >= {min}, got {v}"))
}
