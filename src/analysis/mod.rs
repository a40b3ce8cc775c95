//! Analysis: the analytic and semi-analytic side that the ensemble numerics are checked against
//! (`duffsweep analyze`). Host-side f64 code, independent of the engine (it never runs it: the
//! closed-loop decay experiment, which does, is `engine::decay`); no WGSL twins.
//!
//! - [`hb`]: harmonic balance, all branches, folds, stability (eqs. (algeb), (algebres));
//! - [`multiple_scales`]: the slow flow (sfinss), its stationary points and trajectories;
//! - [`backbone`]: the backbone curve and its least-squares fit;
//! - [`gap`]: the internal-resonance gap, eq. (gap), and ν from a measured gap;
//! - [`periodic`]: exact periodic orbits by shooting and continuation;
//! - [`attractors`]: a sweep's settled states clustered into attractors, with their basins;
//! - [`basin_entropy`]: basin entropy, boundary basin entropy and the uncertainty exponent of a
//!   label map;
//! - [`matching`]: an attractor continued from one parameter value to the next;
//! - [`continuation`], [`family`], [`ode`]: the machinery they share (dual numbers are
//!   `kernels::dual`, a float type of the twins).

pub mod attractors;
pub mod backbone;
pub mod basin_entropy;
pub mod continuation;
pub mod family;
pub mod gap;
pub mod hb;
pub mod matching;
pub mod multiple_scales;
pub mod ode;
pub mod periodic;
