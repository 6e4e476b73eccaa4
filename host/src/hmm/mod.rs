//! Hidden Markov models with diagonal Gaussian states, for the paper's trajectory-HMM systems:
//! the forward-backward algorithm and Baum-Welch re-estimation in the log domain, Viterbi
//! decoding, and maximum-likelihood parameter generation ([`mlpg`]). Checked against hmmlearn
//! 0.3.3 and a dense numpy solve (`tests/hmm.rs`, fixture script beside it).
//!
//! Multi-stream models (the paper's audio streams and head stream) are one diagonal Gaussian
//! per state over the concatenated dimensions with a weight per dimension: a stream weighted 0
//! (the head stream, when recognising from audio) drops out of the likelihood.

pub mod corpus;
pub mod embedded;
pub mod file;
pub mod mlpg;
pub mod stream;
pub mod system;

/// A model: initial and transition probabilities, one diagonal Gaussian per state.
#[derive(Debug, Clone, PartialEq)]
pub struct Hmm {
    /// Probability of starting in each state.
    pub start: Vec<f64>,
    /// `trans[i][j]`: probability of going from state i to state j.
    pub trans: Vec<Vec<f64>>,
    /// Probability of leaving the model from each state (HTK's exit state); with
    /// [`Ending::LastState`] only the last state's counts, and `trans[i]` plus `exit[i]` sum
    /// to 1.
    pub exit: Vec<f64>,
    /// Per state, the mean of each dimension.
    pub means: Vec<Vec<f64>>,
    /// Per state, the variance of each dimension.
    pub vars: Vec<Vec<f64>>,
}

/// How a sequence may end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// In any state (hmmlearn's convention).
    Free,
    /// In the last state (a unit model: the unit ends when its last state does).
    LastState,
}

fn log_sum_exp(a: f64, b: f64) -> f64 {
    if a == f64::NEG_INFINITY {
        return b;
    }
    if b == f64::NEG_INFINITY {
        return a;
    }
    let m = a.max(b);
    m + ((a - m).exp() + (b - m).exp()).ln()
}

/// Accumulated statistics of one or more sequences (the E step).
#[derive(Debug, Clone)]
pub struct Stats {
    /// Σ log-likelihood of the sequences.
    pub log_likelihood: f64,
    start: Vec<f64>,
    trans: Vec<Vec<f64>>,
    exit: Vec<f64>,
    post: Vec<f64>,
    obs: Vec<Vec<f64>>,
    obs2: Vec<Vec<f64>>,
}

/// A model's weighted log-densities with their per-state constants worked out once (the
/// logarithms of the variances dominated decoding and training before).
pub(crate) struct Densities {
    /// Per state, Σ_d −½ w_d ln(2π v_d).
    norm: Vec<f64>,
    /// Per state and dimension, −½ w_d / v_d (0 for a dimension weighted 0).
    scale: Vec<Vec<f64>>,
    means: Vec<Vec<f64>>,
}

impl Densities {
    /// `model`'s densities, each dimension weighted by `weights` (all 1 if empty).
    pub(crate) fn new(model: &Hmm, weights: &[f64]) -> Self {
        let (norm, scale) = (model.vars.iter())
            .map(|v| Self::constants(v, weights))
            .unzip();
        Self {
            norm,
            scale,
            means: model.means.clone(),
        }
    }

    /// One state's constants from its variances: Σ_d −½ w_d ln(2π v_d), and −½ w_d / v_d per
    /// dimension.
    fn constants(var: &[f64], weights: &[f64]) -> (f64, Vec<f64>) {
        let w = |d: usize| weights.get(d).copied().unwrap_or(1.0);
        let norm = (0..var.len())
            .filter(|&d| w(d) != 0.0)
            .map(|d| -0.5 * w(d) * (std::f64::consts::TAU * var[d]).ln())
            .sum();
        let scale = (0..var.len())
            .map(|d| {
                if w(d) == 0.0 {
                    0.0
                } else {
                    -0.5 * w(d) / var[d]
                }
            })
            .collect();
        (norm, scale)
    }

    /// The weighted squared distance term of `x` from `mean`, scaled per dimension.
    fn quadratic(scale: &[f64], mean: &[f64], x: &[f64]) -> f64 {
        (0..x.len())
            .map(|d| scale[d] * (x[d] - mean[d]) * (x[d] - mean[d]))
            .sum()
    }

    /// Log-density of `x` in state `s`.
    pub(crate) fn log_density(&self, s: usize, x: &[f64]) -> f64 {
        self.norm[s] + Self::quadratic(&self.scale[s], &self.means[s], x)
    }
}

impl Stats {
    /// Adds `other`'s counts (statistics of the same model's shape, e.g. from another thread).
    pub fn add(&mut self, other: &Stats) {
        fn add_rows(a: &mut [Vec<f64>], b: &[Vec<f64>]) {
            for (ra, rb) in a.iter_mut().zip(b) {
                for (x, y) in ra.iter_mut().zip(rb) {
                    *x += y;
                }
            }
        }
        self.log_likelihood += other.log_likelihood;
        for (a, b) in [
            (&mut self.start, &other.start),
            (&mut self.exit, &other.exit),
            (&mut self.post, &other.post),
        ] {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        add_rows(&mut self.trans, &other.trans);
        add_rows(&mut self.obs, &other.obs);
        add_rows(&mut self.obs2, &other.obs2);
    }
}

/// `f` over `items` on every core (contiguous shares, results in order): the E steps are
/// independent per sequence and per class.
pub fn parallel_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let share = items.len().div_ceil(threads.max(1)).max(1);
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .chunks(share)
            .map(|part| scope.spawn(move || part.iter().map(f).collect::<Vec<R>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    })
}

impl Hmm {
    /// States.
    pub fn states(&self) -> usize {
        self.means.len()
    }

    /// A left-to-right model of `states` states (each stays with probability `stay`, the last
    /// leaves with the rest), all starting from the same Gaussian.
    pub fn left_to_right(states: usize, stay: f64, mean: &[f64], var: &[f64]) -> Self {
        let trans = (0..states)
            .map(|i| {
                (0..states)
                    .map(|j| match (j == i, j == i + 1) {
                        (true, _) => stay,
                        (_, true) => 1.0 - stay,
                        _ => 0.0,
                    })
                    .collect()
            })
            .collect();
        let mut start = vec![0.0; states];
        start[0] = 1.0;
        let mut exit = vec![0.0; states];
        exit[states - 1] = 1.0 - stay;
        Self {
            start,
            trans,
            exit,
            means: vec![mean.to_vec(); states],
            vars: vec![var.to_vec(); states],
        }
    }

    /// Log-density of `x` in state `s`, each dimension weighted by `weights` (all 1 if empty).
    pub fn log_emission(&self, s: usize, x: &[f64], weights: &[f64]) -> f64 {
        let (norm, scale) = Densities::constants(&self.vars[s], weights);
        norm + Densities::quadratic(&scale, &self.means[s], x)
    }

    fn log_b(&self, xs: &[Vec<f64>], weights: &[f64]) -> Vec<Vec<f64>> {
        let d = Densities::new(self, weights);
        xs.iter()
            .map(|x| (0..self.states()).map(|s| d.log_density(s, x)).collect())
            .collect()
    }

    fn log_trans(&self) -> Vec<Vec<f64>> {
        self.trans
            .iter()
            .map(|r| r.iter().map(|p| p.ln()).collect())
            .collect()
    }

    /// Log-likelihood of `xs` (the forward algorithm).
    pub fn log_likelihood(&self, xs: &[Vec<f64>], weights: &[f64], ending: Ending) -> f64 {
        self.forward(&self.log_b(xs, weights), ending).1
    }

    /// Forward lattice and the total log-likelihood.
    fn forward(&self, log_b: &[Vec<f64>], ending: Ending) -> (Vec<Vec<f64>>, f64) {
        let n = self.states();
        let lt = self.log_trans();
        let mut alpha = vec![vec![f64::NEG_INFINITY; n]; log_b.len()];
        for (t, b) in log_b.iter().enumerate() {
            for j in 0..n {
                let into = if t == 0 {
                    self.start[j].ln()
                } else {
                    (0..n).fold(f64::NEG_INFINITY, |acc, i| {
                        log_sum_exp(acc, alpha[t - 1][i] + lt[i][j])
                    })
                };
                alpha[t][j] = into + b[j];
            }
        }
        let total = match (alpha.last(), ending) {
            (None, _) => f64::NEG_INFINITY,
            (Some(last), Ending::Free) => last
                .iter()
                .fold(f64::NEG_INFINITY, |a, &b| log_sum_exp(a, b)),
            (Some(last), Ending::LastState) => last[n - 1] + self.exit[n - 1].ln(),
        };
        (alpha, total)
    }

    fn backward(&self, log_b: &[Vec<f64>], ending: Ending) -> Vec<Vec<f64>> {
        let n = self.states();
        let lt = self.log_trans();
        let len = log_b.len();
        let mut beta = vec![vec![f64::NEG_INFINITY; n]; len];
        if len == 0 {
            return beta;
        }
        for (j, b) in beta[len - 1].iter_mut().enumerate() {
            *b = match ending {
                Ending::Free => 0.0,
                Ending::LastState if j == n - 1 => self.exit[n - 1].ln(),
                Ending::LastState => f64::NEG_INFINITY,
            };
        }
        for t in (0..len - 1).rev() {
            for i in 0..n {
                beta[t][i] = (0..n).fold(f64::NEG_INFINITY, |acc, j| {
                    log_sum_exp(acc, lt[i][j] + log_b[t + 1][j] + beta[t + 1][j])
                });
            }
        }
        beta
    }

    /// Empty statistics for this model's shape.
    pub fn empty_stats(&self) -> Stats {
        let (n, d) = (self.states(), self.means[0].len());
        Stats {
            log_likelihood: 0.0,
            start: vec![0.0; n],
            trans: vec![vec![0.0; n]; n],
            exit: vec![0.0; n],
            post: vec![0.0; n],
            obs: vec![vec![0.0; d]; n],
            obs2: vec![vec![0.0; d]; n],
        }
    }

    /// Adds one sequence's posteriors to `stats` (the E step). A sequence the model cannot
    /// produce (e.g. shorter than a left-to-right model with `LastState`) adds nothing and
    /// returns false.
    pub fn accumulate(&self, xs: &[Vec<f64>], ending: Ending, stats: &mut Stats) -> bool {
        let n = self.states();
        let log_b = self.log_b(xs, &[]);
        let (alpha, total) = self.forward(&log_b, ending);
        if !total.is_finite() {
            return false;
        }
        let beta = self.backward(&log_b, ending);
        let lt = self.log_trans();
        stats.log_likelihood += total;
        if ending == Ending::LastState {
            stats.exit[n - 1] += 1.0;
        }
        for t in 0..xs.len() {
            for s in 0..n {
                let g = (alpha[t][s] + beta[t][s] - total).exp();
                if t == 0 {
                    stats.start[s] += g;
                }
                stats.post[s] += g;
                for (d, x) in xs[t].iter().enumerate() {
                    stats.obs[s][d] += g * x;
                    stats.obs2[s][d] += g * x * x;
                }
            }
            if t + 1 < xs.len() {
                for i in 0..n {
                    for j in 0..n {
                        if self.trans[i][j] > 0.0 {
                            stats.trans[i][j] +=
                                (alpha[t][i] + lt[i][j] + log_b[t + 1][j] + beta[t + 1][j] - total)
                                    .exp();
                        }
                    }
                }
            }
        }
        true
    }

    /// The M step: means, variances (at least `var_floor` per dimension) and transitions from
    /// `stats`; the start probabilities too when `update_start`. A state no frame visited keeps
    /// its parameters.
    pub fn update(&mut self, stats: &Stats, var_floor: &[f64], update_start: bool) {
        let n = self.states();
        if update_start {
            let total: f64 = stats.start.iter().sum();
            if total > 0.0 {
                self.start = stats.start.iter().map(|s| s / total).collect();
            }
        }
        for i in 0..n {
            let row: f64 = stats.trans[i].iter().sum::<f64>() + stats.exit[i];
            if row > 0.0 {
                self.trans[i] = stats.trans[i].iter().map(|t| t / row).collect();
                self.exit[i] = stats.exit[i] / row;
            }
            let p = stats.post[i];
            if p <= 0.0 {
                continue;
            }
            for d in 0..self.means[i].len() {
                let m = stats.obs[i][d] / p;
                self.means[i][d] = m;
                let v = stats.obs2[i][d] / p - m * m;
                self.vars[i][d] = v.max(var_floor.get(d).copied().unwrap_or(0.0)).max(1e-12);
            }
        }
    }

    /// The most likely state path and its log-probability (`None` if no path can produce the
    /// sequence).
    pub fn viterbi(
        &self,
        xs: &[Vec<f64>],
        weights: &[f64],
        ending: Ending,
    ) -> Option<(Vec<usize>, f64)> {
        let n = self.states();
        let lt = self.log_trans();
        let log_b = self.log_b(xs, weights);
        let len = log_b.len();
        if len == 0 {
            return None;
        }
        let mut delta = vec![vec![f64::NEG_INFINITY; n]; len];
        let mut back = vec![vec![0usize; n]; len];
        for j in 0..n {
            delta[0][j] = self.start[j].ln() + log_b[0][j];
        }
        for t in 1..len {
            for j in 0..n {
                let (best, from) = (0..n)
                    .map(|i| (delta[t - 1][i] + lt[i][j], i))
                    .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
                delta[t][j] = best + log_b[t][j];
                back[t][j] = from;
            }
        }
        let (score, mut s) = match ending {
            Ending::Free => (0..n)
                .map(|j| (delta[len - 1][j], j))
                .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a }),
            Ending::LastState => (delta[len - 1][n - 1] + self.exit[n - 1].ln(), n - 1),
        };
        if !score.is_finite() {
            return None;
        }
        let mut path = vec![0; len];
        for t in (0..len).rev() {
            path[t] = s;
            s = back[t][s];
        }
        Some((path, score))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::{Rng, SeedableRng};

    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        // Box-Muller from two uniforms in (0, 1].
        let u = |r: &mut ChaCha8Rng| ((r.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
        let (a, b) = (u(rng), u(rng));
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }

    /// Sequences sampled from a known 3-state left-to-right model.
    fn sample(truth: &Hmm, count: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<Vec<f64>>> {
        (0..count)
            .map(|_| {
                let mut s = 0;
                let mut xs = vec![];
                loop {
                    xs.push(
                        (0..2)
                            .map(|d| truth.means[s][d] + truth.vars[s][d].sqrt() * normal(rng))
                            .collect(),
                    );
                    let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
                    if u >= truth.trans[s][s] {
                        if s + 1 == truth.states() {
                            break; // the exit
                        }
                        s += 1;
                    }
                }
                xs
            })
            .collect()
    }

    #[test]
    fn baum_welch_never_lowers_the_likelihood_and_recovers_a_known_model() {
        let mut truth = Hmm::left_to_right(3, 0.8, &[0.0, 0.0], &[1.0, 1.0]);
        truth.means = vec![vec![-3.0, 1.0], vec![0.0, -2.0], vec![4.0, 2.0]];
        truth.vars = vec![vec![0.5, 1.0], vec![1.0, 0.3], vec![0.7, 0.7]];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let data = sample(&truth, 300, &mut rng);
        // A flat start: every state the data's mean and variance.
        let all: Vec<&Vec<f64>> = data.iter().flatten().collect();
        let mean: Vec<f64> = (0..2)
            .map(|d| all.iter().map(|x| x[d]).sum::<f64>() / all.len() as f64)
            .collect();
        let var: Vec<f64> = (0..2)
            .map(|d| all.iter().map(|x| (x[d] - mean[d]).powi(2)).sum::<f64>() / all.len() as f64)
            .collect();
        let mut m = Hmm::left_to_right(3, 0.6, &mean, &var);
        // Break the symmetry of a flat start: spread the means along the first dimension.
        for (s, mm) in m.means.iter_mut().enumerate() {
            mm[0] += (s as f64 - 1.0) * var[0].sqrt();
        }
        let mut last = f64::NEG_INFINITY;
        for _ in 0..30 {
            let mut st = m.empty_stats();
            for xs in &data {
                assert!(m.accumulate(xs, Ending::LastState, &mut st));
            }
            assert!(
                st.log_likelihood >= last - 1e-6,
                "{} < {last}",
                st.log_likelihood
            );
            last = st.log_likelihood;
            m.update(&st, &[1e-3, 1e-3], false);
        }
        for s in 0..3 {
            for d in 0..2 {
                assert!(
                    (m.means[s][d] - truth.means[s][d]).abs() < 0.2,
                    "{:?}",
                    m.means
                );
                assert!(
                    (m.vars[s][d] - truth.vars[s][d]).abs() < 0.2,
                    "{:?}",
                    m.vars
                );
            }
            assert!(
                (m.trans[s][s] - truth.trans[s][s]).abs() < 0.05,
                "{:?}",
                m.trans
            );
        }
        assert!((m.exit[2] - 0.2).abs() < 0.05, "{:?}", m.exit);
    }

    #[test]
    fn a_sequence_too_short_for_the_model_is_not_produced() {
        let m = Hmm::left_to_right(7, 0.5, &[0.0], &[1.0]);
        let short = vec![vec![0.0]; 6];
        assert_eq!(
            m.log_likelihood(&short, &[], Ending::LastState),
            f64::NEG_INFINITY
        );
        assert!(m.viterbi(&short, &[], Ending::LastState).is_none());
        let mut st = m.empty_stats();
        assert!(!m.accumulate(&short, Ending::LastState, &mut st));
        let (path, _) = m
            .viterbi(&vec![vec![0.0]; 7], &[], Ending::LastState)
            .expect("path");
        assert_eq!(path, (0..7).collect::<Vec<_>>());
    }

    #[test]
    fn a_zero_weight_drops_a_dimension_from_the_likelihood() {
        let m = Hmm::left_to_right(1, 0.5, &[0.0, 0.0], &[1.0, 1.0]);
        let a = m.log_emission(0, &[0.5, 100.0], &[1.0, 0.0]);
        let b = m.log_emission(0, &[0.5, -3.0], &[1.0, 0.0]);
        assert_eq!(a, b);
    }
}
