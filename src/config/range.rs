//! RANGE values of numeric flags: a value, a comma list, or `start:stop:count` (inclusive, evenly
//! spaced, upward or downward: `b:a:n` is `a:b:n` reversed, value for value); every number may
//! carry a `pi` suffix that multiplies it by π (`0.01pi`, `pi`, `-2pi`). The one place where flag
//! text becomes numbers ([`Given`]), for `sweep` and `analyze` alike.

use crate::error::{Error, Result};

const RANGE_HELP: &str =
    "expected a number, a comma list, or start:stop:count (a 'pi' suffix multiplies by π), all finite";

/// Parses one number with an optional `pi` suffix.
pub fn parse_number(flag: &str, s: &str) -> Result<f64> {
    let t = s.trim();
    let bad = || Error::invalid(flag, s, RANGE_HELP);
    let v = if let Some(head) = t.strip_suffix("pi") {
        let head = head.trim_end_matches('*').trim();
        let m = match head {
            "" | "+" => 1.0,
            "-" => -1.0,
            h => h.parse::<f64>().map_err(|_| bad())?,
        };
        m * std::f64::consts::PI
    } else {
        t.parse::<f64>().map_err(|_| bad())?
    };
    if !v.is_finite() {
        return Err(bad());
    }
    Ok(v)
}

/// Parses the value of a one-number flag: a number (with an optional `pi` suffix), not a list
/// or a range.
pub fn parse_single(flag: &str, s: &str) -> Result<f64> {
    if s.contains(',') || s.contains(':') {
        return Err(Error::invalid(flag, s, "a single number is expected here"));
    }
    parse_number(flag, s).map_err(|_| {
        Error::invalid(
            flag,
            s,
            "expected a single finite number (a 'pi' suffix multiplies by π)",
        )
    })
}

/// Parses a RANGE into its values, in order.
pub fn parse_range(flag: &str, s: &str) -> Result<Vec<f64>> {
    let t = s.trim();
    if t.is_empty() {
        return Err(Error::invalid(flag, s, RANGE_HELP));
    }
    if t.contains(':') {
        let parts: Vec<&str> = t.split(':').collect();
        if parts.len() != 3 {
            return Err(Error::invalid(flag, s, "a range is start:stop:count"));
        }
        let start = parse_number(flag, parts[0])?;
        let stop = parse_number(flag, parts[1])?;
        let count: usize = parts[2].trim().parse().map_err(|_| {
            Error::invalid(
                flag,
                s,
                "the count of start:stop:count is a whole number ≥ 1",
            )
        })?;
        if count == 0 {
            return Err(Error::invalid(
                flag,
                s,
                "the count of start:stop:count must be at least 1",
            ));
        }
        if count > MAX_COUNT {
            return Err(Error::invalid(
                flag,
                s,
                format!("the count of start:stop:count may be at most {MAX_COUNT} (one run's trajectories)"),
            ));
        }
        if !(stop - start).is_finite() {
            return Err(Error::invalid(
                flag,
                s,
                "stop − start overflows a double; give a narrower range",
            ));
        }
        if count == 1 {
            if stop != start {
                return Err(Error::invalid(flag, s, "a count of 1 needs start = stop"));
            }
            return Ok(vec![start]);
        }
        if stop < start {
            // Downward: the upward range's values in reverse, so that a sweep down the range
            // and one up it hold the same parameter cells.
            let mut v = linspace(stop, start, count);
            v.reverse();
            return Ok(v);
        }
        return Ok(linspace(start, stop, count));
    }
    t.split(',')
        .enumerate()
        .map(|(k, p)| {
            if p.trim().is_empty() {
                return Err(Error::invalid(
                    flag,
                    s,
                    format!("item {} of the comma list is empty", k + 1),
                ));
            }
            parse_number(flag, p).map_err(|_| {
                Error::invalid(
                    flag,
                    s,
                    format!(
                        "item {} of the comma list ('{}') is not a finite number; {RANGE_HELP}",
                        k + 1,
                        p.trim()
                    ),
                )
            })
        })
        .collect()
}

/// Most values of one RANGE (and of one run's product): [`super::MAX_TRAJECTORIES`].
pub const MAX_COUNT: usize = super::MAX_TRAJECTORIES;

/// How many values a RANGE has, without making them (so a product too large for one run is
/// refused before anything is allocated). Malformed text counts 1; parsing it reports why.
pub fn range_count(s: &str) -> f64 {
    let t = s.trim();
    if t.contains(':') {
        let parts: Vec<&str> = t.split(':').collect();
        if parts.len() == 3 {
            // As a float, so an absurd count (2^64) is a large number, not an overflow.
            if let Ok(c) = parts[2].trim().parse::<f64>() {
                if c.is_finite() && c >= 1.0 {
                    return c.floor();
                }
            }
        }
        1.0
    } else {
        t.split(',').count() as f64
    }
}

/// `count` evenly spaced values from `start` to `stop` inclusive (the values of
/// `start:stop:count`; `stop` exactly as the last one). `count` 1 gives `[start]`.
pub fn linspace(start: f64, stop: f64, count: usize) -> Vec<f64> {
    if count <= 1 {
        return vec![start; count];
    }
    let h = (stop - start) / (count - 1) as f64;
    (0..count)
        .map(|i| {
            if i + 1 == count {
                stop
            } else {
                start + h * i as f64
            }
        })
        .collect()
}

/// A value as it reached the configuration: the text of a flag or of a `--config` file (parsed
/// here, as RANGE), or numbers from a library caller ([`super::SweepBuilder`]), which never go
/// through a string.
#[derive(Clone, Debug, PartialEq)]
pub enum Given {
    Text(String),
    Values(Vec<f64>),
}

impl Given {
    /// The values of a RANGE flag: the text parsed, or the numbers checked (at least one, all
    /// finite).
    pub fn values(&self, flag: &str) -> Result<Vec<f64>> {
        match self {
            Given::Text(t) => parse_range(flag, t),
            Given::Values(v) if v.is_empty() || v.iter().any(|x| !x.is_finite()) => {
                Err(Error::invalid(flag, self.shown(), RANGE_HELP))
            }
            Given::Values(v) => Ok(v.clone()),
        }
    }

    /// How many values it has, without making them ([`range_count`]).
    pub fn count(&self) -> f64 {
        match self {
            Given::Text(t) => range_count(t),
            Given::Values(v) => v.len() as f64,
        }
    }

    /// The value of a one-number flag.
    pub fn number(&self, flag: &str) -> Result<f64> {
        match self {
            Given::Text(t) => parse_single(flag, t),
            Given::Values(v) if v.len() == 1 && v[0].is_finite() => Ok(v[0]),
            Given::Values(_) => Err(Error::invalid(flag, self.shown(), RANGE_HELP)),
        }
    }

    /// As an error message quotes it: the text, or the numbers as a comma list.
    pub fn shown(&self) -> String {
        match self {
            Given::Text(t) => t.clone(),
            Given::Values(v) => v
                .iter()
                .map(|x| format!("{x}"))
                .collect::<Vec<_>>()
                .join(","),
        }
    }
}
