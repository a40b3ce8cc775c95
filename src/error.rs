//! Library errors: bad input (exit code 2) versus failures while running (exit code 1).

use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    /// A flag's value is not allowed; the message names the flag, the value and what is allowed.
    #[error("invalid value '{value}' for {flag}: {allowed}")]
    Invalid {
        flag: String,
        value: String,
        allowed: String,
    },
    /// A flag (one without a value, or given where it is not taken) is not allowed here.
    #[error("{flag} {why}")]
    FlagOnly { flag: String, why: String },
    /// The requested backend cannot run (e.g. `--backend gpu` without an adapter).
    #[error("{0}")]
    Backend(String),
    /// A GPU call failed (shader, validation, device lost, mapping).
    #[error("GPU error in {context}: {message}")]
    Gpu { context: String, message: String },
    #[error("I/O error on {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("CSV error: {0}")]
    Csv(#[from] csv::Error),
}

impl Error {
    pub fn invalid(flag: &str, value: impl ToString, allowed: impl ToString) -> Self {
        let mut value = value.to_string();
        // A number in a long plain form (1e-300 printed digit by digit) is quoted as the user
        // would type it.
        if value.len() > 12 {
            if let Ok(x) = value.parse::<f64>() {
                value = format!("{x:e}");
            }
        }
        Error::Invalid {
            flag: flag.to_string(),
            value,
            allowed: allowed.to_string(),
        }
    }
    /// A flag that is not allowed here, with no value to quote.
    pub fn flag_only(flag: &str, why: impl ToString) -> Self {
        Error::FlagOnly {
            flag: flag.to_string(),
            why: why.to_string(),
        }
    }
    /// True for errors caused by the user's input (exit code 2).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            Error::Invalid { .. } | Error::FlagOnly { .. } | Error::Backend(_)
        )
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// Writes one line to stderr like `eprintln!`, but a failing stderr (closed, full) is ignored
/// instead of a panic: a note never decides a run's outcome.
#[macro_export]
macro_rules! note {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}
