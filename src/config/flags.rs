//! The checks of flag values, shared by `sweep` (through [`super::SweepConfig::from_inputs`])
//! and `analyze`: one-number flags, required and mutually exclusive flags, flags a mode does not
//! use, and the domain of each swept input. Every failure is one `Error::Invalid` naming the
//! flag, the value and what is allowed.

use super::range::{parse_single, Given};
use crate::error::{Error, Result};
use crate::models::{Input, Model};

/// A one-number flag given as text, or its default.
pub fn number(flag: &str, text: Option<&str>, default: f64) -> Result<f64> {
    match text {
        None => Ok(default),
        Some(s) => parse_single(flag, s),
    }
}

/// A one-number flag as the configuration holds it (text or a number), or its default.
pub fn given_number(flag: &str, v: Option<&Given>, default: f64) -> Result<f64> {
    match v {
        None => Ok(default),
        Some(g) => g.number(flag),
    }
}

/// A one-number flag that must be given.
pub fn required(flag: &str, text: Option<&str>) -> Result<f64> {
    match text {
        None => Err(Error::invalid(
            flag,
            "(missing)",
            "this flag is required here",
        )),
        Some(s) => parse_single(flag, s),
    }
}

/// Flags that the chosen mode does not use: an error naming the first one given.
pub fn reject_given(flags: &[(&str, Option<&str>)], why: &str) -> Result<()> {
    match flags.iter().find(|(_, v)| v.is_some()) {
        Some((flag, v)) => Err(Error::invalid(flag, v.unwrap_or(""), why)),
        None => Ok(()),
    }
}

/// Two flags that say the same thing in two ways (`--beta`, `--beta-tilde`): at most one.
pub fn not_both(
    first: &str,
    first_given: bool,
    second: &str,
    second_text: Option<&str>,
) -> Result<()> {
    match second_text {
        Some(t) if first_given => Err(Error::invalid(
            second,
            t,
            format!("give {first} or {second}, not both"),
        )),
        _ => Ok(()),
    }
}

/// A value that must be > 0.
pub fn positive(flag: &str, v: f64) -> Result<f64> {
    if v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(flag, v, "must be > 0"))
    }
}

/// The model's default of one input (its first value, for a default range).
pub fn default_of(model: Model, i: Input) -> f64 {
    super::range::parse_number(i.flag(), model.default_range(i)).expect("defaults parse")
}

/// The domain of each swept input: Q⁻¹, Q2⁻¹ ≥ 0, Ω in the phase fit's band [0.2, 10], ω2 > 0,
/// |φ0| ≤ 2π (a self-sustained oscillation needs 0 < φ0 < π; outside, the drive removes energy
/// and the state decays or settles slowly, which the status column reports).
pub fn check_input(i: Input, vals: &[f64]) -> Result<()> {
    let bad = |v: f64, allowed: &str| Err(Error::invalid(i.flag(), format!("{v}"), allowed));
    for &v in vals {
        match i {
            Input::QInv | Input::Q2Inv if v < 0.0 => return bad(v, "must be ≥ 0"),
            Input::OmegaDrive if !(0.2..=10.0).contains(&v) => {
                return bad(v, "must be in [0.2, 10] (the phase fit's band)")
            }
            Input::Omega2 if v <= 0.0 => return bad(v, "must be > 0"),
            Input::Phi0 if !(v.abs() <= 2.0 * std::f64::consts::PI) => {
                return bad(
                    v,
                    "must satisfy |φ0| ≤ 2π: φ0 is in radians (90 is 90 rad); write π/2 as 0.5pi",
                )
            }
            _ => {}
        }
    }
    Ok(())
}

/// The header of an input CSV (`--points`, `--seeds`, `--fit`, `analyze attractors INPUT`): no
/// column twice, and no column named like an input's flag instead of its column (`omega` for
/// `omega_drive`). The message says which, for `flag` and the file `shown`.
pub fn check_header<'a>(
    flag: &str,
    shown: &str,
    header: impl IntoIterator<Item = &'a str>,
) -> Result<()> {
    let names: Vec<&str> = header.into_iter().collect();
    for (k, n) in names.iter().enumerate() {
        if names[..k].contains(n) {
            return Err(Error::invalid(
                flag,
                shown,
                format!("has the column '{n}' twice; give each column once"),
            ));
        }
    }
    for n in &names {
        let alias = n.trim().trim_start_matches("--").replace('-', "_");
        if let Some(i) = Input::ALL.iter().find(|i| {
            i.column() != *n && i.flag().trim_start_matches("--").replace('-', "_") == alias
        }) {
            if !names.contains(&i.column()) {
                return Err(Error::invalid(
                    flag,
                    shown,
                    format!(
                        "has a column '{n}', which is not an input column; did you mean {}?",
                        i.column()
                    ),
                ));
            }
        }
    }
    Ok(())
}
