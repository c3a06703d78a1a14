//! Least-squares policy iteration (Lagoudakis and Parr) on the 201x201 grid of the state vector.
//!
//! Samples: every `sample_stride`-th node of the 201x201 grid over the image (u in [-W/2, W/2],
//! v in [-H/2, H/2]) with each of the four actions, their next states from the model.
//!
//! Q is split with the model (an "afterstate" form): Q(s, a) = r(s, a) + W(x_a), where x_a is the state
//! the action leads to and r the model's (shaped) reward; only W is learned, linear in
//! psi(x) = [1, |x|, |y|, x^2, y^2, |x||y|, and a `rbf_n` x `rbf_n` grid of Gaussian RBFs of width
//! `rbf_sigma`] over the state normalised to [-1, 1]^2 (6 + rbf_n^2 = 55 weights). LSTD then solves
//! W(x) = gamma (r(x, pi(x)) + W(x')) on the afterstates. A first version with a separate RBF block per
//! action, phi(s, a) = psi(s) e_a, failed: the four separately fitted surfaces differ by more than the one
//! step of value that separates the actions, and the greedy policy reached the goal from 1 % of the
//! starts (measured). With the L1 terms alone (`rbf_n` = 0, the default) LSPI reached the goal from all
//! of 1000 model starts; adding a 5x5 or 7x7 RBF grid made it worse (40 % and 1 %, measured): the
//! extra freedom lets the fixed point bend away from the cone that the step count really is.
//! Policy iteration starts from the uniformly random policy (from "always forward", the all-zero weights'
//! greedy policy, it settled on a policy that fails; measured). LSTDQ solves A w = b with a small ridge term; iterations stop when fewer than 0.1 % of the grid's
//! cells change action, or after `max_iter`. The result is kept both as weights and as the greedy
//! action table on the 201x201 grid (what the node runs).
use crate::mdp::{Action, Mdp, ACTIONS};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LspiParams {
    pub grid: usize,
    pub rbf_n: usize,
    pub rbf_sigma: f64,
    pub sample_stride: usize,
    pub max_iter: usize,
    pub ridge: f64,
    pub seed: u64,
}

impl Default for LspiParams {
    fn default() -> Self {
        LspiParams { grid: 201, rbf_n: 0, rbf_sigma: 0.3, sample_stride: 2, max_iter: 20, ridge: 1e-6, seed: 1 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LspiPolicy {
    pub params: LspiParams,
    /// the MDP whose model gives r(s, a) and the afterstates
    pub mdp: Mdp,
    pub half: (f64, f64),
    pub weights: Vec<f64>,
    /// greedy action index on the grid, row-major [v][u]
    pub table: Vec<u8>,
    pub iterations: usize,
}

/// Number of features of psi.
pub fn n_features(p: &LspiParams) -> usize {
    6 + p.rbf_n * p.rbf_n
}

fn features(p: &LspiParams, half: (f64, f64), s: (f64, f64), out: &mut [f64]) {
    let (x, y) = ((s.0 / half.0).clamp(-1.5, 1.5), (s.1 / half.1).clamp(-1.5, 1.5));
    // the steps still to go grow with |x| + |y| (axis steps): L1 terms, their squares and product
    out[0] = 1.0;
    out[1] = x.abs();
    out[2] = y.abs();
    out[3] = x * x;
    out[4] = y * y;
    out[5] = x.abs() * y.abs();
    let n = p.rbf_n;
    if n < 2 {
        return;
    }
    let k = 1.0 / (2.0 * p.rbf_sigma * p.rbf_sigma);
    for i in 0..n {
        let cy = -1.0 + 2.0 * i as f64 / (n - 1) as f64;
        for j in 0..n {
            let cx = -1.0 + 2.0 * j as f64 / (n - 1) as f64;
            out[6 + i * n + j] = (-((x - cx).powi(2) + (y - cy).powi(2)) * k).exp();
        }
    }
}

impl LspiPolicy {
    pub fn block(&self) -> usize {
        n_features(&self.params)
    }
    /// Q(s, a) = r(s, a) + W(x_a): the model's reward for the step plus the learned value of the
    /// afterstate x_a it leads to (0 when x_a is the goal).
    pub fn values(&self, s: (f64, f64)) -> [f64; 4] {
        let k = self.block();
        let mut f = vec![0.0; k];
        let mut v = [0.0; 4];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0); // the model is noise-free in training
        for (i, a) in ACTIONS.iter().enumerate() {
            let (x, r, done) = self.mdp.step(s, *a, &mut rng);
            v[i] = r + if done {
                0.0
            } else {
                features(&self.params, self.half, x, &mut f);
                (0..k).map(|j| f[j] * self.weights[j]).sum::<f64>()
            };
        }
        v
    }
    /// The grid cell of a state.
    pub fn cell(&self, s: (f64, f64)) -> (usize, usize) {
        let g = (self.params.grid - 1) as f64;
        let c = |x: f64, h: f64| (((x / h + 1.0) / 2.0 * g).round().clamp(0.0, g)) as usize;
        (c(s.0, self.half.0), c(s.1, self.half.1))
    }
    /// Greedy action from the 201x201 table (what the node runs).
    pub fn greedy(&self, s: (f64, f64)) -> Action {
        let (u, v) = self.cell(s);
        ACTIONS[self.table[v * self.params.grid + u] as usize]
    }
    pub fn value(&self, s: (f64, f64)) -> f64 {
        self.values(s).iter().cloned().fold(f64::MIN, f64::max)
    }
}

fn argmax(v: &[f64; 4]) -> usize {
    let mut b = 0;
    for i in 1..4 {
        if v[i] > v[b] {
            b = i;
        }
    }
    b
}

pub fn train(mdp: &Mdp, p: LspiParams) -> LspiPolicy {
    let mut mdp = *mdp;
    mdp.model.noise_px = 0.0;
    let half = mdp.half();
    let k = n_features(&p);
    let g = p.grid;
    let node = |i: usize, h: f64| -h + 2.0 * h * i as f64 / (g - 1) as f64;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(p.seed);
    // samples: the afterstate x of (s, a) for s on the grid, when x is not terminal
    let mut xs = vec![];
    for iv in (0..g).step_by(p.sample_stride) {
        for iu in (0..g).step_by(p.sample_stride) {
            let s = (node(iu, half.0), node(iv, half.1));
            if mdp.is_goal(s) {
                continue;
            }
            for a in ACTIONS {
                let (x, _, done) = mdp.step(s, a, &mut rng);
                if !done {
                    let mut f = vec![0.0; k];
                    features(&p, half, x, &mut f);
                    xs.push((x, f));
                }
            }
        }
    }
    let mut pol = LspiPolicy { params: p, mdp, half, weights: vec![0.0; k], table: vec![0; g * g], iterations: 0 };
    let table_of = |pol: &LspiPolicy| -> Vec<u8> {
        let mut t = vec![0u8; g * g];
        for iv in 0..g {
            for iu in 0..g {
                t[iv * g + iu] = argmax(&pol.values((node(iu, half.0), node(iv, half.1)))) as u8;
            }
        }
        t
    };
    let mut fnext = vec![0.0; k];
    for it in 0..p.max_iter {
        // LSTD on afterstates: W(x) = gamma (r(x, pi(x)) + W(x')), x' the afterstate of pi(x) from x
        let mut a_m = vec![0.0f64; k * k];
        let mut b = vec![0.0f64; k];
        for (x, f) in &xs {
            // the first policy evaluated is the uniformly random one (seeded), then the greedy one
            let na = if it == 0 { rng.gen_range(0..4) } else { argmax(&pol.values(*x)) };
            let (x2, r, done) = mdp.step(*x, ACTIONS[na], &mut rng);
            if !done {
                features(&p, half, x2, &mut fnext);
            }
            for i in 0..k {
                let fi = f[i];
                b[i] += fi * mdp.gamma * r;
                let row = &mut a_m[i * k..(i + 1) * k];
                if done {
                    for j in 0..k {
                        row[j] += fi * f[j];
                    }
                } else {
                    for j in 0..k {
                        row[j] += fi * (f[j] - mdp.gamma * fnext[j]);
                    }
                }
            }
        }
        for i in 0..k {
            a_m[i * k + i] += p.ridge;
        }
        let a_m = DMatrix::from_row_slice(k, k, &a_m);
        let w = a_m.lu().solve(&DVector::from_vec(b)).unwrap_or_else(|| DVector::zeros(k));
        pol.weights = w.iter().copied().collect();
        pol.iterations = it + 1;
        let t = table_of(&pol);
        let changed = t.iter().zip(&pol.table).filter(|(a, b)| a != b).count();
        pol.table = t;
        // converged when fewer than 0.1 % of the grid's cells change their action
        if it > 0 && changed * 1000 < g * g {
            break;
        }
    }
    pol
}
