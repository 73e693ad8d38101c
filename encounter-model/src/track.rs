//! Tracks: an initial draw, then one transition per second.

use crate::network::categorical;
use crate::{DYNAMIC, EncounterModel, Variable, within_bin};
use rand::{Rng, RngExt};

/// What a draw is conditioned on.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Conditions {
    /// The altitude layer's bin (L), when fixed: its ancestors (G, A) are then
    /// drawn from their posterior given it, the rest as usual.
    pub altitude_layer: Option<usize>,
}

/// The controls of one second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackStep {
    pub acceleration_ktps: f64,
    pub vertical_rate_fpm: f64,
    pub turn_rate_dps: f64,
}

/// One aircraft's sampled track.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// The initial network's bins, in its order (`EncounterModel::var` finds one).
    pub initial_bins: Vec<usize>,
    /// Uniform within the layer L, ft AGL.
    pub altitude_ft: f64,
    pub airspeed_kt: f64,
    /// `steps[k]` holds over [k, k + 1) s.
    pub steps: Vec<TrackStep>,
}

impl EncounterModel {
    /// The initial network's bins.
    pub fn sample_initial(&self, conditions: &Conditions, rng: &mut impl Rng) -> Vec<usize> {
        let net = &self.initial;
        let n = net.bins.len();
        let mut state = vec![0usize; n];
        let mut fixed = vec![false; n];
        if let Some(layer) = conditions.altitude_layer {
            let l = self.required(Variable::AltitudeLayer);
            state[l] = layer.min(net.bins[l] - 1);
            fixed[l] = true;
            self.sample_ancestors_given(l, &mut state, &mut fixed, rng);
        }
        for v in net.topological_order() {
            if !fixed[v] {
                state[v] = net.sample(v, &state, rng);
            }
        }
        state
    }

    /// P(v = each bin) of the initial network, exactly: `v` and its ancestors
    /// enumerated (all zeros if the model lacks `v`).
    pub fn marginal(&self, v: Variable) -> Vec<f64> {
        let Some(var) = self.var(v) else { return Vec::new() };
        let net = &self.initial;
        let mut vars = ancestors(&net.parents, var);
        vars.push(var);
        let sizes: Vec<usize> = vars.iter().map(|&a| net.bins[a]).collect();
        let mut state = vec![0; net.bins.len()];
        let mut out = vec![0.0; net.bins[var]];
        for config in 0..sizes.iter().product() {
            decode(config, &vars, &sizes, &mut state);
            out[state[var]] += vars.iter().map(|&a| net.distribution(a, &state)[state[a]]).product::<f64>();
        }
        out
    }

    /// Draws the ancestors of `var` (fixed in `state`) from their posterior:
    /// every joint configuration of them enumerated, weighted by the network.
    fn sample_ancestors_given(&self, var: usize, state: &mut [usize], fixed: &mut [bool], rng: &mut impl Rng) {
        let net = &self.initial;
        let ancestors = ancestors(&net.parents, var);
        let sizes: Vec<usize> = ancestors.iter().map(|&a| net.bins[a]).collect();
        let total: usize = sizes.iter().product();
        let mut weights = Vec::with_capacity(total);
        for config in 0..total {
            decode(config, &ancestors, &sizes, state);
            let mut w = 1.0;
            for &v in ancestors.iter().chain(std::iter::once(&var)) {
                w *= net.distribution(v, state)[state[v]];
            }
            weights.push(w);
        }
        let sum: f64 = weights.iter().sum();
        let p: Vec<f64> = weights.iter().map(|w| w / sum).collect();
        decode(categorical(&p, rng), &ancestors, &sizes, state);
        for &a in &ancestors {
            fixed[a] = true;
        }
    }

    /// A track of `duration_s` seconds.
    pub fn sample_track(&self, conditions: &Conditions, duration_s: usize, rng: &mut impl Rng) -> Track {
        let bins = self.sample_initial(conditions, rng);
        let value = |var: Variable, bin: usize, rng: &mut dyn FnMut() -> f64| within_bin(self.edges(var), bin, rng());
        let mut u = || rng.random::<f64>();
        let bin = |v: Variable| bins[self.required(v)];
        let altitude_ft = value(Variable::AltitudeLayer, bin(Variable::AltitudeLayer), &mut u);
        let airspeed_kt = value(Variable::Airspeed, bin(Variable::Airspeed), &mut u);
        let mut current: [f64; 3] = [0.0; 3];
        for (k, var) in DYNAMIC.iter().enumerate() {
            current[k] = value(*var, bin(*var), &mut u);
        }
        let mut state = self.transition_state(&bins);
        let order = self.transition.topological_order();
        let mut steps = Vec::with_capacity(duration_s);
        for second in 0..duration_s {
            if second > 0 {
                let mut next = state.clone();
                for &v in &order {
                    if self.temporal.iter().any(|t| t.1 == v) {
                        next[v] = self.transition.sample(v, &state, rng);
                    }
                }
                for (k, var) in DYNAMIC.iter().enumerate() {
                    let (now, after) = self.temporal[k];
                    let changed = next[after] != state[now];
                    let redraw = rng.random::<f64>() < self.resample_rates[self.required(*var)];
                    if changed || redraw {
                        current[k] = within_bin(self.edges(*var), next[after], rng.random());
                    }
                    state[now] = next[after];
                }
            }
            steps.push(TrackStep {
                acceleration_ktps: current[0],
                vertical_rate_fpm: current[1],
                turn_rate_dps: current[2],
            });
        }
        Track { initial_bins: bins, altitude_ft, airspeed_kt, steps }
    }

    /// The transition network's state for the initial bins (its t variables).
    fn transition_state(&self, bins: &[usize]) -> Vec<usize> {
        let mut state = vec![0; self.transition.bins.len()];
        for (i, label) in self.initial.labels.iter().enumerate() {
            if let Some(t) = self.transition.labels.iter().position(|l| l == label || *l == format!("{label}(t)")) {
                state[t] = bins[i];
            }
        }
        state
    }
}

fn ancestors(parents: &[Vec<usize>], var: usize) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    let mut stack = parents[var].clone();
    while let Some(p) = stack.pop() {
        if !out.contains(&p) {
            out.push(p);
            stack.extend(&parents[p]);
        }
    }
    out.sort_unstable();
    out
}

/// Writes joint configuration `config` of `vars` (first fastest) into `state`.
fn decode(mut config: usize, vars: &[usize], sizes: &[usize], state: &mut [usize]) {
    for (&v, &n) in vars.iter().zip(sizes) {
        state[v] = config % n;
        config /= n;
    }
}
