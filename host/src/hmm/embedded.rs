//! Embedded re-estimation (HTK's HERest): after each class model has been trained on its own
//! units, the models are re-estimated together on whole stretches of speech, each stretch the
//! chain of its units' class models in order. The unit boundaries the labelling drew are then
//! no longer imposed: each frame's share between neighbouring models comes from the models.
//!
//! A chain of left-to-right models is itself left to right (each state stays or moves to the
//! next, the last state of a unit moves into the first state of the next unit with its exit
//! probability), so the forward-backward pass costs O(frames × chain states), not the square.

use super::{Densities, Hmm, Stats, log_sum_exp};

/// Chain states whose posterior at a frame is below e^PRUNE_LOG (about 1e-13) add nothing
/// there: their share is far below the numbers' precision, and skipping them is most of the
/// pass's speed.
const PRUNE_LOG: f64 = -30.0;

/// A stretch of consecutive units: its observations and the model of each unit in order.
pub struct Chain<'a> {
    /// Observations of every frame of the stretch.
    pub obs: &'a [Vec<f64>],
    /// Index into the models of each unit's class, in time order.
    pub models: Vec<usize>,
}

/// One chain state: its model and state, and its log-probabilities of staying and of moving
/// on (for the chain's last state: of leaving the chain).
struct Link {
    model: usize,
    state: usize,
    /// The model's last state (moving on leaves the model).
    last: bool,
    stay: f64,
    advance: f64,
}

fn links(models: &[Hmm], chain: &Chain<'_>) -> Vec<Link> {
    chain
        .models
        .iter()
        .flat_map(|&m| {
            let n = models[m].states();
            (0..n).map(move |s| {
                let h = &models[m];
                let on = if s + 1 < n {
                    h.trans[s][s + 1]
                } else {
                    h.exit[s]
                };
                Link {
                    model: m,
                    state: s,
                    last: s + 1 == n,
                    stay: h.trans[s][s].ln(),
                    advance: on.ln(),
                }
            })
        })
        .collect()
}

/// Adds one chain's posteriors to the statistics of each model (`stats[m]` for `models[m]`)
/// and returns its log-likelihood; `None` (nothing added) when the chain cannot produce its
/// observations, e.g. fewer frames than chain states.
pub fn accumulate(models: &[Hmm], chain: &Chain<'_>, stats: &mut [Stats]) -> Option<f64> {
    let links = links(models, chain);
    let (n, len) = (links.len(), chain.obs.len());
    if n == 0 || len < n {
        return None;
    }
    // Emissions per (model, state) and frame, shared by every chain state of the same model.
    let log_b: Vec<Vec<Vec<f64>>> = models
        .iter()
        .enumerate()
        .map(|(m, h)| {
            if !chain.models.contains(&m) {
                return vec![];
            }
            let d = Densities::new(h, &[]);
            (chain.obs.iter())
                .map(|x| (0..h.states()).map(|s| d.log_density(s, x)).collect())
                .collect()
        })
        .collect();
    let b = |t: usize, k: usize| log_b[links[k].model][t][links[k].state];
    let mut alpha = vec![vec![f64::NEG_INFINITY; n]; len];
    alpha[0][0] = models[links[0].model].start[0].ln() + b(0, 0);
    for t in 1..len {
        for k in 0..n {
            let from_before = if k > 0 {
                alpha[t - 1][k - 1] + links[k - 1].advance
            } else {
                f64::NEG_INFINITY
            };
            alpha[t][k] = log_sum_exp(alpha[t - 1][k] + links[k].stay, from_before) + b(t, k);
        }
    }
    let total = alpha[len - 1][n - 1] + links[n - 1].advance;
    if !total.is_finite() {
        return None;
    }
    let mut beta = vec![vec![f64::NEG_INFINITY; n]; len];
    beta[len - 1][n - 1] = links[n - 1].advance;
    for t in (0..len - 1).rev() {
        for k in 0..n {
            let on = if k + 1 < n {
                links[k].advance + b(t + 1, k + 1) + beta[t + 1][k + 1]
            } else {
                f64::NEG_INFINITY
            };
            beta[t][k] = log_sum_exp(links[k].stay + b(t + 1, k) + beta[t + 1][k], on);
        }
    }
    for t in 0..len {
        for (k, l) in links.iter().enumerate() {
            let log_g = alpha[t][k] + beta[t][k] - total;
            if log_g < PRUNE_LOG {
                continue;
            }
            let g = log_g.exp();
            let st = &mut stats[l.model];
            if t == 0 {
                st.start[l.state] += g;
            }
            st.post[l.state] += g;
            for (d, x) in chain.obs[t].iter().enumerate() {
                st.obs[l.state][d] += g * x;
                st.obs2[l.state][d] += g * x * x;
            }
            if t + 1 < len {
                let stay = (alpha[t][k] + l.stay + b(t + 1, k) + beta[t + 1][k] - total).exp();
                st.trans[l.state][l.state] += stay;
                if k + 1 < n {
                    let on = (alpha[t][k] + l.advance + b(t + 1, k + 1) + beta[t + 1][k + 1]
                        - total)
                        .exp();
                    if !l.last {
                        st.trans[l.state][l.state + 1] += on;
                    } else {
                        st.exit[l.state] += on;
                    }
                }
            }
        }
    }
    // Leaving the chain after its last frame is the last unit's exit.
    stats[links[n - 1].model].exit[links[n - 1].state] += 1.0;
    Some(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hmm::Ending;

    fn model(offset: f64) -> Hmm {
        let mut m = Hmm::left_to_right(3, 0.7, &[0.0, 0.0], &[1.0, 0.5]);
        m.means = vec![
            vec![offset - 1.0, 0.5],
            vec![offset, -0.5],
            vec![offset + 1.0, 0.0],
        ];
        m
    }

    fn sequence(len: usize, offset: f64) -> Vec<Vec<f64>> {
        (0..len)
            .map(|t| {
                let u = t as f64 / len as f64;
                vec![
                    offset - 1.0 + 2.0 * u + 0.3 * (t as f64).sin(),
                    0.2 * (t as f64).cos(),
                ]
            })
            .collect()
    }

    #[test]
    fn a_chain_of_one_unit_is_the_unit_model_s_forward_backward() {
        let m = model(0.0);
        let xs = sequence(12, 0.0);
        let mut unit = m.empty_stats();
        assert!(m.accumulate(&xs, Ending::LastState, &mut unit));
        let mut chained = vec![m.empty_stats()];
        let chain = Chain {
            obs: &xs,
            models: vec![0],
        };
        let ll = accumulate(std::slice::from_ref(&m), &chain, &mut chained).expect("produced");
        assert!(
            (ll - unit.log_likelihood).abs() < 1e-9,
            "{ll} vs {}",
            unit.log_likelihood
        );
        let c = &chained[0];
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
        assert!(close(&c.post, &unit.post), "{:?} {:?}", c.post, unit.post);
        assert!(close(&c.exit, &unit.exit));
        for s in 0..3 {
            assert!(
                close(&c.trans[s], &unit.trans[s]),
                "{:?} {:?}",
                c.trans,
                unit.trans
            );
            assert!(close(&c.obs[s], &unit.obs[s]));
            assert!(close(&c.obs2[s], &unit.obs2[s]));
        }
    }

    #[test]
    fn a_chain_shares_its_frames_between_its_models_and_re_estimation_never_lowers_it() {
        let mut models = vec![model(-3.0), model(3.0)];
        let mut xs = sequence(15, -3.0);
        xs.extend(sequence(9, 3.0));
        xs.extend(sequence(11, -3.0));
        let chain = Chain {
            obs: &xs,
            models: vec![0, 1, 0],
        };
        let mut last = f64::NEG_INFINITY;
        for _ in 0..5 {
            let mut stats: Vec<Stats> = models.iter().map(Hmm::empty_stats).collect();
            let ll = accumulate(&models, &chain, &mut stats).expect("produced");
            assert!(ll >= last - 1e-6, "{ll} < {last}");
            last = ll;
            let frames: f64 = stats.iter().flat_map(|s| s.post.iter()).sum();
            assert!(
                (frames - xs.len() as f64).abs() < 1e-6,
                "every frame counted once"
            );
            let model1: f64 = stats[1].post.iter().sum();
            assert!(
                (model1 - 9.0).abs() < 1.5,
                "model 1 takes its 9 frames: {model1}"
            );
            assert!(
                (stats[0].exit[2] - 2.0).abs() < 1e-6,
                "two exits of model 0"
            );
            for (m, s) in models.iter_mut().zip(&stats) {
                m.update(s, &[1e-3, 1e-3], false);
            }
        }
        let too_short = Chain {
            obs: &xs[..8],
            models: vec![0, 1, 0],
        };
        let mut stats: Vec<Stats> = models.iter().map(Hmm::empty_stats).collect();
        assert!(accumulate(&models, &too_short, &mut stats).is_none());
        assert_eq!(stats[0].post.iter().sum::<f64>(), 0.0, "nothing added");
    }
}
