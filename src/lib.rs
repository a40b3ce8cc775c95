//! duffsweep: ensembles of forced, self-sustained (phase-controlled) and coupled Duffing
//! oscillators, integrated one trajectory per GPU invocation (wgpu/WGSL) or on the CPU by the
//! kernels' Rust twins, with a sliding one-period phase fit per trajectory.
//!
//! The floors, top to bottom (docs/architecture.md); every import points down:
//! - [`app`]: the CLI (clap types) and one module per subcommand; the paper's figures in
//!   `app::reproduce`.
//! - [`engine`]: backend choice, host set-up, the CPU and GPU backends, the sweep grid and the
//!   chunked run, observables, the closed-loop decay experiment. Imports [`config`], [`kernels`],
//!   [`layout`], [`shaders`], [`models`], [`error`] only.
//! - [`config`]: validated run descriptions, RANGE parsing, the typed builder.
//! - [`analysis`]: theory on the host in f64 (harmonic balance, multiple scales, backbone, gap,
//!   exact periodic orbits, attractor clustering); it never runs the engine.
//! - [`kernels`]: the Rust twins of the WGSL kernels (same stems, same functions, same order).
//! - [`output`]: the ground floor: atomic files, CSV/JSON writers, tables, plots.
//! - [`layout`], [`shaders`], [`models`], [`error`]: shared definitions.

// `!(x > 0.0)` is how validation rejects NaN along with the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod app;
pub mod config;
pub mod engine;
pub mod error;
pub mod kernels;
pub mod layout;
pub mod models;
pub mod output;
pub mod shaders;
