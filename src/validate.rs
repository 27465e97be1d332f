//! One way to check config values: each section's numeric keys against its table of
//! [`Range`]s ([`check_ranges`]), and the keys that bound each other with [`require`]. Every
//! check names its key and fails with a [`ConfigError`] that says what the value must be.
//!
//! ```
//! use mmrl::validate::{check_ranges, require, ConfigError, Range};
//! #[derive(serde::Serialize)]
//! struct Task { area_size: f32 }
//! let ranges = [Range::above("area_size", 0.0, 200.0)];
//! assert!(check_ranges("task", &Task { area_size: 40.0 }, &ranges).is_ok());
//! let err: ConfigError = check_ranges("task", &Task { area_size: -1.0 }, &ranges).unwrap_err();
//! assert_eq!(err.to_string(), "task.area_size must be in (0, 200], got -1");
//! assert_eq!(err.key, "task.area_size");
//! assert!(require(3 < 2, "ppo.minibatch_size", || "must be <= the batch".into()).is_err());
//! ```

/// A config value out of its range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key} {rule}")]
pub struct ConfigError {
    /// The dotted key, e.g. `task.area_size`.
    pub key: String,
    /// What is wrong, e.g. `must be in (0, 200], got -1`.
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

/// A numeric config key's allowed interval; an array key checks each of its numbers. Each
/// config section keeps a table of these (`RANGES`), checked at load by [`check_ranges`] and
/// listed in docs/configuration.md: ranges wide enough for any experiment, narrow enough that
/// every value keeps mmrl finite in time and memory.
///
/// ```
/// use mmrl::validate::Range;
/// let r = Range::above("task.area_size", 0.0, 200.0);
/// assert!(r.contains(40.0) && !r.contains(0.0) && !r.contains(1e30));
/// assert_eq!(r.interval(), "(0, 200]");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// The key inside its section, e.g. `area_size` or `weights.foot_position`.
    pub key: &'static str,
    pub min: f64,
    pub max: f64,
    /// `min` itself is not allowed.
    pub above_min: bool,
}

impl Range {
    /// `[min, max]`.
    pub const fn closed(key: &'static str, min: f64, max: f64) -> Self {
        Range {
            key,
            min,
            max,
            above_min: false,
        }
    }

    /// `(min, max]`.
    pub const fn above(key: &'static str, min: f64, max: f64) -> Self {
        Range {
            key,
            min,
            max,
            above_min: true,
        }
    }

    pub fn contains(&self, x: f64) -> bool {
        let low = if self.above_min {
            x > self.min
        } else {
            x >= self.min
        };
        x.is_finite() && low && x <= self.max
    }

    /// The interval as written in errors and docs, e.g. `(0, 200]`.
    pub fn interval(&self) -> String {
        let open = if self.above_min { "(" } else { "[" };
        format!("{open}{}, {}]", number(self.min), number(self.max))
    }
}

/// A number as a person writes it: `0.3` (not the f32's `0.30000001192092896`), `1e30`.
pub fn number(x: f64) -> String {
    let x = if (x as f32) as f64 == x && x.is_finite() {
        format!("{}", x as f32).parse::<f64>().unwrap_or(x)
    } else {
        x
    };
    if x != 0.0 && (x.abs() >= 1e7 || x.abs() < 1e-4) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Checks every key of `ranges` in `section` (a config section, `name` in errors: `task`).
/// A key the section leaves out (an unset option) is not checked.
pub fn check_ranges(
    name: &str,
    section: &impl serde::Serialize,
    ranges: &[Range],
) -> Result<(), ConfigError> {
    let table = toml::Value::try_from(section).map_err(|e| ConfigError {
        key: name.to_string(),
        rule: format!("cannot be written as TOML: {e}"),
    })?;
    for range in ranges {
        let full = format!("{name}.{}", range.key);
        let Some(value) = range.key.split('.').try_fold(&table, |v, k| v.get(k)) else {
            continue;
        };
        let items = match value {
            toml::Value::Array(items) => items.iter().map(number_of).enumerate().collect(),
            single => vec![(usize::MAX, number_of(single))],
        };
        for (i, x) in items {
            let Some(x) = x else { continue };
            let key = if i == usize::MAX {
                full.clone()
            } else {
                format!("{full}[{i}]")
            };
            require(range.contains(x), &key, || {
                format!("must be in {}, got {}", range.interval(), number(x))
            })?;
        }
    }
    Ok(())
}

/// A TOML number as `f64`; `None` for anything else.
fn number_of(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    }
}
