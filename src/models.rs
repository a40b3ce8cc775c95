//! The three oscillator models: names, which parameters each uses, and their defaults.
//!
//! - `forced`: ẍ + Q⁻¹ẋ + αx + βx³ = f0 cos(Ωt) (frequency control);
//! - `self-sustained`: ẍ + Q⁻¹ẋ + αx + βx³ = f0 cos(φ(t) + φ0), eq. (adim) (phase control);
//! - `coupled`: eqs. (adim1)–(adim2), the self-sustained mode x1 plus J1·x2 and a linear mode
//!   ω2⁻²ẍ2 + ω2⁻¹Q2⁻¹ẋ2 + x2 = J2·x1.
//!
//! α (`--alpha`, default 1, the paper's value) scales the linear stiffness of x (x1): α = −1 with
//! β > 0 is the double-well (buckled-beam) Duffing oscillator.
//!
//! The right-hand sides are in `kernels/rhs.rs` (twin of `shaders/rhs.wgsl`).

use crate::layout::{MODEL_COUPLED, MODEL_FORCED, MODEL_SELF_SUSTAINED};
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    Forced,
    SelfSustained,
    Coupled,
}

/// A swept parameter or initial condition: CSV column name and CLI flag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    Phi0,
    F0,
    OmegaDrive,
    Alpha,
    QInv,
    Beta,
    Omega2,
    Q2Inv,
    J1,
    J2,
    X0,
    V0,
    X2_0,
    V2_0,
}

impl Input {
    /// All inputs in CSV column order (the first varies slowest in the row order).
    pub const ALL: [Input; 14] = [
        Input::Phi0,
        Input::F0,
        Input::OmegaDrive,
        Input::Alpha,
        Input::QInv,
        Input::Beta,
        Input::Omega2,
        Input::Q2Inv,
        Input::J1,
        Input::J2,
        Input::X0,
        Input::V0,
        Input::X2_0,
        Input::V2_0,
    ];

    pub fn column(self) -> &'static str {
        match self {
            Input::Phi0 => "phi0",
            Input::F0 => "f0",
            Input::OmegaDrive => "omega_drive",
            Input::Alpha => "alpha",
            Input::QInv => "q_inv",
            Input::Beta => "beta",
            Input::Omega2 => "omega2",
            Input::Q2Inv => "q2_inv",
            Input::J1 => "j1",
            Input::J2 => "j2",
            Input::X0 => "x0",
            Input::V0 => "v0",
            Input::X2_0 => "x2_0",
            Input::V2_0 => "v2_0",
        }
    }

    pub fn flag(self) -> &'static str {
        match self {
            Input::Phi0 => "--phi0",
            Input::F0 => "--f0",
            Input::OmegaDrive => "--omega",
            Input::Alpha => "--alpha",
            Input::QInv => "--q-inv",
            Input::Beta => "--beta",
            Input::Omega2 => "--omega2",
            Input::Q2Inv => "--q2-inv",
            Input::J1 => "--j1",
            Input::J2 => "--j2",
            Input::X0 => "--x0",
            Input::V0 => "--v0",
            Input::X2_0 => "--x2-0",
            Input::V2_0 => "--v2-0",
        }
    }
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::Forced => "forced",
            Model::SelfSustained => "self-sustained",
            Model::Coupled => "coupled",
        }
    }

    pub fn id(self) -> u32 {
        match self {
            Model::Forced => MODEL_FORCED,
            Model::SelfSustained => MODEL_SELF_SUSTAINED,
            Model::Coupled => MODEL_COUPLED,
        }
    }

    /// Whether the model's equations contain this input.
    pub fn uses(self, i: Input) -> bool {
        use Input::*;
        match i {
            F0 | Alpha | QInv | Beta | X0 | V0 => true,
            Phi0 => self != Model::Forced,
            OmegaDrive => self == Model::Forced,
            Omega2 | Q2Inv | J1 | J2 | X2_0 | V2_0 => self == Model::Coupled,
        }
    }

    /// Default RANGE of an input the model uses (the paper's Fig. 2 set for `forced` and
    /// `self-sustained`, the Fig. 4 set for `coupled`, with ω2⁻¹Q2⁻¹ = 0.003 read as
    /// Q2⁻¹ = 0.003·ω2 = 0.0039).
    pub fn default_range(self, i: Input) -> &'static str {
        use Input::*;
        let coupled = self == Model::Coupled;
        match i {
            Phi0 => "0.01pi:0.99pi:99",
            F0 => "1",
            OmegaDrive => "0.5:3.5:31",
            Alpha => "1",
            QInv if coupled => "0.03",
            QInv => "0.1",
            Beta if coupled => "0.005",
            // β̃ = 3β/4 = 0.1
            Beta => "0.13333333333333333",
            Omega2 => "1.3",
            Q2Inv => "0.0039",
            J1 => "0.0001",
            J2 => "1",
            X0 => "1",
            V0 | X2_0 | V2_0 => "0",
        }
    }

    /// Default (dt, t-end, t-measure).
    pub fn default_times(self) -> (f64, f64, f64) {
        match self {
            Model::Forced => (0.01, 1000.0, 200.0),
            Model::SelfSustained => (0.01, 10000.0, 200.0),
            Model::Coupled => (0.01, 6000.0, 400.0),
        }
    }
}
