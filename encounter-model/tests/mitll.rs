//! The shipped MIT LL parameter files: read, internally consistent, and
//! sampled with the model's own marginals.

use encounter_model::{Conditions, EncounterModel, Variable};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

const FILES: [&str; 4] = [
    "uncor_1200only_fwse_v1p2.txt",
    "uncor_1200only_fwme_v1p2.txt",
    "uncor_1200only_rotorcraft_v1p2.txt",
    "glider_v1.txt",
];

fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/encounter-models").join(name)
}

fn model(name: &str) -> EncounterModel {
    EncounterModel::load(&path(name)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn every_shipped_model_reads() {
    for f in FILES {
        let m = model(f);
        let v = m.var(Variable::Airspeed).unwrap();
        assert_eq!(m.edges(Variable::Airspeed).len(), m.initial.bins[v] + 1, "{f}");
    }
}

/// The tables are counts of one data set: summed over a variable's bins, each
/// column is the count of its parent configuration in the table of its last
/// parent. This fails if the column order (first parent fastest) is misread.
#[test]
fn the_count_tables_agree_with_each_other_in_the_order_we_index_them() {
    for f in FILES {
        let m = model(f);
        let net = &m.initial;
        let mut checked = 0;
        let n = net.bins.len();
        for var in 0..n {
            let Some(&last) = net.parents[var].last() else { continue };
            let mut upper = net.parents[last].clone();
            upper.push(last);
            if upper != net.parents[var] {
                continue;
            }
            let mut state = vec![0usize; n];
            for config in 0..net.configurations(var) {
                let mut c = config;
                for &p in &net.parents[var] {
                    state[p] = c % net.bins[p];
                    c /= net.bins[p];
                }
                let here: f64 = net.counts_for(var, net.column(var, &state)).iter().sum();
                let there = net.counts_for(last, net.column(last, &state))[state[last]];
                assert_eq!(here, there, "{f}: {} given its parents, configuration {config}", net.labels[var]);
                checked += 1;
            }
        }
        assert!(checked > 100, "{f}: {checked}");
    }
}

/// P(var = bin) of the initial network, exactly, by enumerating every configuration.
fn exact_marginal(m: &EncounterModel, var: Variable) -> Vec<f64> {
    let net = &m.initial;
    let order = net.topological_order();
    let var = m.var(var).unwrap();
    let n = net.bins.len();
    let mut out = vec![0.0; net.bins[var]];
    let total: usize = net.bins.iter().product();
    let mut state = vec![0usize; n];
    for config in 0..total {
        let mut c = config;
        for (s, r) in state.iter_mut().zip(&net.bins) {
            *s = c % r;
            c /= r;
        }
        let p: f64 = order.iter().map(|&v| net.distribution(v, &state)[state[v]]).product();
        out[state[var]] += p;
    }
    out
}

#[test]
fn sampled_initial_states_have_the_models_marginals() {
    let m = model("uncor_1200only_fwse_v1p2.txt");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 20_000;
    let draws: Vec<Vec<usize>> = (0..n).map(|_| m.sample_initial(&Conditions::default(), &mut rng)).collect();
    for var in [Variable::Airspeed, Variable::VerticalRate, Variable::TurnRate] {
        let exact = exact_marginal(&m, var);
        let i = m.var(var).unwrap();
        assert!((exact.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        // The crate's own marginal (ancestors only) is the full enumeration's.
        for (a, b) in m.marginal(var).iter().zip(&exact) {
            assert!((a - b).abs() < 1e-12, "{var:?}: {a} vs {b}");
        }
        for (bin, p) in exact.iter().enumerate() {
            let got = draws.iter().filter(|d| d[i] == bin).count() as f64 / n as f64;
            // 4.5 binomial σ per bin: over the 22 bins tested a false failure has odds ~1e-4.
            let sigma = (p * (1.0 - p) / n as f64).sqrt();
            assert!((got - p).abs() <= 4.5 * sigma + 1e-4, "{var:?} bin {bin}: sampled {got:.4}, model {p:.4}");
        }
    }
}

#[test]
fn tracks_keep_their_bins_values_and_the_layer_they_are_given() {
    let m = model("uncor_1200only_fwse_v1p2.txt");
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let layer = 1; // 500–1200 ft AGL
    let mut changes = 0;
    let mut seconds = 0;
    for _ in 0..300 {
        let t = m.sample_track(&Conditions { altitude_layer: Some(layer) }, 180, &mut rng);
        assert_eq!(t.initial_bins[2], layer);
        assert!((500.0..1200.0).contains(&t.altitude_ft), "{}", t.altitude_ft);
        let edges = m.edges(Variable::Airspeed);
        assert!((edges[t.initial_bins[3]]..edges[t.initial_bins[3] + 1]).contains(&t.airspeed_kt));
        assert_eq!(t.steps.len(), 180);
        let (hd, pd) = (m.edges(Variable::VerticalRate), m.edges(Variable::TurnRate));
        for s in &t.steps {
            assert!((hd[0]..=hd[hd.len() - 1]).contains(&s.vertical_rate_fpm));
            assert!((pd[0]..=pd[pd.len() - 1]).contains(&s.turn_rate_dps));
        }
        changes += t.steps.windows(2).filter(|w| w[0] != w[1]).count();
        seconds += 179;
    }
    // Changes (new bins or within-bin redraws) are events, not every second.
    let rate = changes as f64 / seconds as f64;
    assert!(rate > 0.02 && rate < 0.5, "{rate}");
}

#[test]
fn given_a_layer_the_geography_follows_its_posterior() {
    let m = model("uncor_1200only_fwse_v1p2.txt");
    let net = &m.initial;
    let layer = 2;
    // P(G | L) ∝ Σ_A P(G) P(A | G) P(L | G, A), by hand.
    let mut post = vec![0.0; net.bins[0]];
    let mut state = vec![0usize; 7];
    state[2] = layer;
    for (g, post_g) in post.iter_mut().enumerate() {
        for a in 0..net.bins[1] {
            state[0] = g;
            state[1] = a;
            *post_g +=
                net.distribution(0, &state)[g] * net.distribution(1, &state)[a] * net.distribution(2, &state)[layer];
        }
    }
    let z: f64 = post.iter().sum();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let n = 20_000;
    let draws: Vec<Vec<usize>> =
        (0..n).map(|_| m.sample_initial(&Conditions { altitude_layer: Some(layer) }, &mut rng)).collect();
    for (g, w) in post.iter().enumerate() {
        let p = w / z;
        let got = draws.iter().filter(|d| d[0] == g).count() as f64 / n as f64;
        let sigma = (p * (1.0 - p) / n as f64).sqrt();
        assert!((got - p).abs() <= 4.5 * sigma + 1e-4, "G = {g}: {got:.4} vs {p:.4}");
    }
}
