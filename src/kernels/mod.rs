//! CPU twins of the WGSL kernels in `shaders/`, one file per .wgsl file with the same stem and the
//! same function names, generic over [`real::Real`] so they run as the f32 mirror of the GPU and as
//! the f64 reference. `real64` and `real32` are the exceptions: each kernel's cos, sin and atan2
//! from arithmetic alone, of one float type by nature. `dual` has no WGSL twin either: it is one
//! more float type for the twins (forward-mode derivatives), with which the f64 twin is
//! differentiated exactly.

pub mod dual;
pub mod ensemble;
pub mod phase_fit;
pub mod real;
pub mod real32;
pub mod real64;
pub mod rhs;
pub mod stepper;
