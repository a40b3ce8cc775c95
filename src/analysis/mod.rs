//! Analysis: the analytic side that the ensemble numerics are checked against.

pub mod hb;
