//! A discrete Bayesian network as the parameter files store it: a DAG, the
//! bins of each variable and, per variable, counts per (bin, parent
//! configuration).

use rand::{Rng, RngExt};

/// The Dirichlet prior added to every count (one pseudo-count per cell).
pub const PRIOR_COUNT: f64 = 1.0;

#[derive(Debug, Clone)]
pub struct Network {
    pub labels: Vec<String>,
    /// Parents of each variable, ascending (the files' column order).
    pub parents: Vec<Vec<usize>>,
    /// Number of bins of each variable.
    pub bins: Vec<usize>,
    /// Per variable: `bins × configurations` counts, bins fastest; `None` where
    /// the file has no table (the transition network's variables at t).
    pub counts: Vec<Option<Vec<f64>>>,
}

impl Network {
    /// The number of parent configurations of `var`.
    pub fn configurations(&self, var: usize) -> usize {
        self.parents[var].iter().map(|&p| self.bins[p]).product()
    }

    /// The column of `var`'s table for the parents' bins in `state`: the first
    /// parent varies fastest (MATLAB's sub2ind over the parents in index order).
    pub fn column(&self, var: usize, state: &[usize]) -> usize {
        let mut index = 0;
        let mut stride = 1;
        for &p in &self.parents[var] {
            index += state[p] * stride;
            stride *= self.bins[p];
        }
        index
    }

    /// The counts of `var` for one parent configuration (no prior).
    pub fn counts_for(&self, var: usize, column: usize) -> &[f64] {
        let r = self.bins[var];
        match &self.counts[var] {
            Some(c) => &c[column * r..(column + 1) * r],
            None => &[],
        }
    }

    /// P(var = each bin | parents as in `state`), prior included.
    pub fn distribution(&self, var: usize, state: &[usize]) -> Vec<f64> {
        let counts = self.counts_for(var, self.column(var, state));
        let total: f64 = counts.iter().sum::<f64>() + PRIOR_COUNT * counts.len() as f64;
        counts.iter().map(|c| (c + PRIOR_COUNT) / total).collect()
    }

    /// Draws `var`'s bin given its parents' bins in `state`.
    pub fn sample(&self, var: usize, state: &[usize], rng: &mut impl Rng) -> usize {
        categorical(&self.distribution(var, state), rng)
    }

    /// Variables in an order where every parent comes before its children.
    pub fn topological_order(&self) -> Vec<usize> {
        let n = self.bins.len();
        let mut done = vec![false; n];
        let mut order = Vec::with_capacity(n);
        while order.len() < n {
            let before = order.len();
            for v in 0..n {
                if !done[v] && self.parents[v].iter().all(|&p| done[p]) {
                    done[v] = true;
                    order.push(v);
                }
            }
            // The parser refuses cyclic graphs, so every pass adds one.
            debug_assert!(order.len() > before, "cyclic network");
            if order.len() == before {
                break;
            }
        }
        order
    }
}

/// An index drawn with the given probabilities (summing to 1).
pub fn categorical(p: &[f64], rng: &mut impl Rng) -> usize {
    let u: f64 = rng.random();
    let mut acc = 0.0;
    for (i, pi) in p.iter().enumerate() {
        acc += pi;
        if u < acc {
            return i;
        }
    }
    p.len() - 1
}
