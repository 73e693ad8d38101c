//! The MIT Lincoln Laboratory Bayesian-network encounter models (Kochenderfer
//! et al., "Uncorrelated Encounter Model of the National Airspace System",
//! ATC-345, 2008; the parameter files of em-model-manned-bayes): a parameter
//! file read into its two networks, and aircraft tracks sampled from them at
//! 1 Hz, as the model's own sampler does:
//!
//! - the initial network gives the geographic domain G, airspace class A,
//!   altitude layer L, airspeed v, acceleration v̇, vertical rate ḣ and turn
//!   rate ψ̇ (bins; continuous values uniform within a bin);
//! - each second the transition network draws v̇, ḣ, ψ̇ for the next second
//!   given the current bins (a changed bin draws a new value in the new bin;
//!   an unchanged one is redrawn within its bin at the file's resample rate);
//! - every conditional distribution is the file's counts plus a Dirichlet
//!   prior of one count per cell (the reference sampler's `bn_dirichlet_prior`),
//!   so a parent configuration without data is uniform.
//!
//! Units are the model's (ft, kt, ft/min, deg/s); conversion is the caller's.

mod network;
mod parse;
mod track;

pub use network::Network;
pub use parse::ModelError;
pub use track::{Conditions, Track, TrackStep};

use std::path::Path;

/// The variables of the initial network. The uncorrelated models have all
/// seven; the glider model has no G and A.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variable {
    /// G: geographic domain (discrete).
    Geography,
    /// A: airspace class (discrete).
    Airspace,
    /// L: altitude layer, ft AGL.
    AltitudeLayer,
    /// v: airspeed, kt.
    Airspeed,
    /// v̇: acceleration, kt/s.
    Acceleration,
    /// ḣ: vertical rate, ft/min.
    VerticalRate,
    /// ψ̇: turn rate, deg/s.
    TurnRate,
}

impl Variable {
    pub const ALL: [Variable; 7] = [
        Variable::Geography,
        Variable::Airspace,
        Variable::AltitudeLayer,
        Variable::Airspeed,
        Variable::Acceleration,
        Variable::VerticalRate,
        Variable::TurnRate,
    ];

    /// Its label in the parameter files.
    pub fn label(self) -> &'static str {
        match self {
            Variable::Geography => "G",
            Variable::Airspace => "A",
            Variable::AltitudeLayer => "L",
            Variable::Airspeed => "v",
            Variable::Acceleration => "\\dot v",
            Variable::VerticalRate => "\\dot h",
            Variable::TurnRate => "\\dot \\psi",
        }
    }
}

/// The dynamic variables, each with its initial-network index.
pub const DYNAMIC: [Variable; 3] = [Variable::Acceleration, Variable::VerticalRate, Variable::TurnRate];

/// One parameter file: both networks, the bin edges, the resample rates.
#[derive(Debug, Clone)]
pub struct EncounterModel {
    pub initial: Network,
    pub transition: Network,
    /// Bin edges per initial variable (`None`: discrete).
    pub boundaries: Vec<Option<Vec<f64>>>,
    /// Per initial variable, the probability per second of a within-bin redraw.
    pub resample_rates: Vec<f64>,
    /// For each dynamic variable: its index at t and at t + 1 in the transition network.
    pub temporal: [(usize, usize); 3],
    /// Each variable's index in the initial network, where the model has it.
    pub index: [Option<usize>; 7],
}

impl EncounterModel {
    /// Reads a parameter file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ModelError::Io { path: path.display().to_string(), source })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses a parameter file's text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ModelError> {
        parse::parse(text, origin)
    }

    /// The edges of a continuous variable's bins (empty if the model lacks it).
    pub fn edges(&self, v: Variable) -> &[f64] {
        self.var(v).and_then(|i| self.boundaries[i].as_deref()).unwrap_or(&[])
    }

    /// `v`'s index in the initial network.
    pub fn var(&self, v: Variable) -> Option<usize> {
        self.index[v as usize]
    }

    /// The index of a variable every model has (L, v, v̇, ḣ, ψ̇; the parser checks).
    pub(crate) fn required(&self, v: Variable) -> usize {
        self.var(v).unwrap_or(0)
    }
}

/// A value drawn uniformly inside bin `bin` of `edges`.
pub(crate) fn within_bin(edges: &[f64], bin: usize, u: f64) -> f64 {
    edges[bin] + u * (edges[bin + 1] - edges[bin])
}
