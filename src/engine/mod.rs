//! The engine: everything that integrates trajectories. [`backend`] chooses and runs the CPU
//! ([`cpu`]) or GPU ([`gpu`], every `wgpu::` call) backend over the twins in `kernels/` (the CPU's
//! lane-wise slot boundaries in [`cross`]); [`setup`] builds the initial states both backends start
//! from; [`grid`] lays out a sweep's Cartesian product and [`sweep`] runs it chunk by chunk;
//! [`observables`] turns final states into rows; [`device`] describes what ran; [`decay`] and
//! [`bench`] are experiments that run the engine, and [`loop_floquet`] differentiates it (the
//! closed loop's Floquet multipliers). Imports only `config`, `kernels`, `layout`, `shaders`,
//! `models` and `error`.

pub mod backend;
pub mod bench;
pub mod cpu;
pub mod cross;
pub mod decay;
pub mod device;
pub mod gpu;
pub mod grid;
pub mod loop_floquet;
pub mod observables;
pub mod setup;
pub mod sweep;

pub use backend::{select, Engine};
