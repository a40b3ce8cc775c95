//! duffsweep: ensembles of forced, self-sustained (phase-controlled) and coupled Duffing
//! oscillators, integrated one trajectory per GPU invocation (wgpu/WGSL) or on the CPU by the
//! kernels' Rust twins, with a sliding one-period phase fit per trajectory.
//!
//! Data flows one way: CLI → [`config`] → [`sweep::grid`] → [`backend`] ([`gpu`] or [`cpu`]
//! over [`kernels`]) → [`observables`] → [`output`]. Beside the engine: [`analysis`] (the theory,
//! f64 on the host) behind `duffsweep analyze` ([`analyze`]; attractors and basins of a sweep's
//! CSV in [`basins`]), and [`reproduce`], which turns engine and analysis into the paper's
//! figures through [`plot`].

// `!(x > 0.0)` is how validation rejects NaN along with the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod analyze;
pub mod app;
pub mod backend;
pub mod basins;
pub mod bench;
pub mod cli;
pub mod config;
pub mod cpu;
pub mod error;
pub mod gpu;
pub mod kernels;
pub mod layout;
pub mod models;
pub mod observables;
pub mod output;
pub mod plot;
pub mod reproduce;
pub mod shaders;
pub mod sweep;
