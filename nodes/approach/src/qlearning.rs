//! Tabular Q-learning on the polar discretisation of the state: length in `n_len` bins over
//! [0, half-diagonal of the image], angle in `n_ang` bins over [-pi, pi). Epsilon-greedy exploration,
//! one episode per iteration from a uniformly random start, seeded (ChaCha8): same seed, same table.
use crate::mdp::{Action, Mdp, ACTIONS};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QParams {
    pub n_len: usize,
    pub n_ang: usize,
    pub iterations: usize,
    pub alpha: f64,
    pub epsilon: f64,
    /// initial value of every Q entry
    pub init: f64,
    pub seed: u64,
}

impl Default for QParams {
    fn default() -> Self {
        QParams { n_len: 100, n_ang: 36, iterations: 20000, alpha: 0.7, epsilon: 0.2, init: 0.0, seed: 1 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QTable {
    pub params: QParams,
    pub max_len: f64,
    /// q[(len * n_ang + ang) * 4 + action]
    pub q: Vec<f64>,
}

impl QTable {
    pub fn bin(&self, s: (f64, f64)) -> usize {
        let p = &self.params;
        let l = ((s.0.hypot(s.1) / self.max_len) * p.n_len as f64).floor().clamp(0.0, (p.n_len - 1) as f64) as usize;
        let a = (((s.1.atan2(s.0) + std::f64::consts::PI) / std::f64::consts::TAU) * p.n_ang as f64).floor() as usize % p.n_ang;
        l * p.n_ang + a
    }
    pub fn values(&self, s: (f64, f64)) -> [f64; 4] {
        let b = self.bin(s) * 4;
        [self.q[b], self.q[b + 1], self.q[b + 2], self.q[b + 3]]
    }
    /// Greedy action; ties go to the first action in ACTIONS order (deterministic).
    pub fn greedy(&self, s: (f64, f64)) -> Action {
        let v = self.values(s);
        let mut best = 0;
        for i in 1..4 {
            if v[i] > v[best] {
                best = i;
            }
        }
        ACTIONS[best]
    }
    pub fn value(&self, s: (f64, f64)) -> f64 {
        self.values(s).iter().cloned().fold(f64::MIN, f64::max)
    }
}

/// Trains the table on the model of `mdp`.
pub fn train(mdp: &Mdp, p: QParams) -> QTable {
    let (hu, hv) = mdp.half();
    let mut t = QTable { params: p, max_len: hu.hypot(hv), q: vec![p.init; p.n_len * p.n_ang * 4] };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(p.seed);
    for it in 0..p.iterations {
        // curriculum: starts within a radius that grows from the goal to the whole image over the first
        // half of training, so values propagate outward from the goal before far states need them
        let reach = (2.0 * (it + 1) as f64 / p.iterations as f64).min(1.0);
        let mut s = loop {
            let s = mdp.random_state(&mut rng);
            if s.0.hypot(s.1) <= mdp.goal_px + reach * t.max_len {
                break s;
            }
        };
        for _ in 0..mdp.max_steps {
            let a = if rng.gen::<f64>() < p.epsilon { ACTIONS[rng.gen_range(0..4)] } else { t.greedy(s) };
            let (n, r, done) = mdp.step(s, a, &mut rng);
            let i = t.bin(s) * 4 + a.index();
            let target = if done { r } else { r + mdp.gamma * t.value(n) };
            t.q[i] += p.alpha * (target - t.q[i]);
            if done {
                break;
            }
            s = n;
        }
    }
    t
}
