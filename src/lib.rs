//! duffsweep: ensembles of forced, self-sustained (phase-controlled) and coupled Duffing
//! oscillators, integrated one trajectory per GPU invocation (wgpu/WGSL) or on the CPU by the
//! kernels' Rust twins, with a sliding one-period phase fit per trajectory.
//!
//! Data flows one way: CLI → [`config`] → [`sweep::grid`] → [`backend`] ([`gpu`] or [`cpu`]
//! over [`kernels`]) → [`observables`] → [`output`].

pub mod analysis;
pub mod analyze;
pub mod app;
pub mod backend;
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
