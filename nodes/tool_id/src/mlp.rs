//! A multilayer perceptron with one hidden layer of symmetric sigmoid (tanh) units, trained by backpropagation
//! with momentum on mini-batches to targets of +-0.8 under a squared error, one epoch per call so the caller
//! decides when it has converged. The products run on `pincer_common::linalg::gemm`.
use pincer_common::linalg::{gemm, View};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Mlp {
    pub inputs: usize,
    pub hidden: usize,
    pub outputs: usize,
    /// inputs x hidden, row-major
    pub w1: Vec<f32>,
    pub b1: Vec<f32>,
    /// hidden x outputs, row-major
    pub w2: Vec<f32>,
    pub b2: Vec<f32>,
}

/// Training state: the weights' velocities and the shuffling generator.
pub struct Trainer {
    v: Mlp,
    rng: ChaCha8Rng,
    pub learning_rate: f32,
    pub momentum: f32,
    pub batch: usize,
}

impl Mlp {
    /// Glorot-uniform weights from `seed`, zero biases.
    pub fn new(inputs: usize, hidden: usize, outputs: usize, seed: u64) -> Mlp {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut init = |a: usize, b: usize| {
            let r = (6.0 / (a + b) as f32).sqrt();
            (0..a * b).map(|_| rng.gen_range(-r..r)).collect::<Vec<f32>>()
        };
        let (w1, w2) = (init(inputs, hidden), init(hidden, outputs));
        Mlp { inputs, hidden, outputs, w1, b1: vec![0.0; hidden], w2, b2: vec![0.0; outputs] }
    }

    fn zeros_like(&self) -> Mlp {
        Mlp {
            inputs: self.inputs,
            hidden: self.hidden,
            outputs: self.outputs,
            w1: vec![0.0; self.w1.len()],
            b1: vec![0.0; self.b1.len()],
            w2: vec![0.0; self.w2.len()],
            b2: vec![0.0; self.b2.len()],
        }
    }

    /// A well-formed network: every array of its declared size and finite.
    pub fn check(&self) -> Result<(), String> {
        let sizes = [
            (self.w1.len(), self.inputs * self.hidden),
            (self.b1.len(), self.hidden),
            (self.w2.len(), self.hidden * self.outputs),
            (self.b2.len(), self.outputs),
        ];
        if sizes.iter().any(|(a, b)| a != b) {
            return Err(format!("array sizes {sizes:?} (have, want) do not fit {}-{}-{}", self.inputs, self.hidden, self.outputs));
        }
        if ![&self.w1, &self.b1, &self.w2, &self.b2].iter().all(|v| v.iter().all(|x| x.is_finite())) {
            return Err("a weight is not finite".into());
        }
        Ok(())
    }

    /// Hidden and output activations of `rows` inputs (row-major).
    fn forward(&self, x: &[f32], rows: usize) -> (Vec<f32>, Vec<f32>) {
        let mut h: Vec<f32> = (0..rows).flat_map(|_| self.b1.iter().copied()).collect();
        gemm(1.0, View::new(x, rows, self.inputs), View::new(&self.w1, self.inputs, self.hidden), 1.0, &mut h);
        h.iter_mut().for_each(|v| *v = v.tanh());
        let mut o: Vec<f32> = (0..rows).flat_map(|_| self.b2.iter().copied()).collect();
        gemm(1.0, View::new(&h, rows, self.hidden), View::new(&self.w2, self.hidden, self.outputs), 1.0, &mut o);
        o.iter_mut().for_each(|v| *v = v.tanh());
        (h, o)
    }

    /// Outputs of `rows` inputs, row-major (rows x outputs).
    pub fn predict(&self, x: &[f32], rows: usize) -> Vec<f32> {
        assert_eq!(x.len(), rows * self.inputs, "{} values for {rows} rows of {} inputs", x.len(), self.inputs);
        self.forward(x, rows).1
    }
}

impl Trainer {
    pub fn new(net: &Mlp, learning_rate: f32, momentum: f32, batch: usize, seed: u64) -> Trainer {
        Trainer { v: net.zeros_like(), rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5eed), learning_rate, momentum, batch: batch.max(1) }
    }

    /// One pass over `rows` shuffled examples (x: rows x inputs, t: rows x outputs).
    pub fn epoch(&mut self, net: &mut Mlp, x: &[f32], t: &[f32], rows: usize) {
        let (ni, nh, no) = (net.inputs, net.hidden, net.outputs);
        assert!(x.len() == rows * ni && t.len() == rows * no, "training arrays do not fit {rows} rows");
        let mut order: Vec<usize> = (0..rows).collect();
        order.shuffle(&mut self.rng);
        let (mut xb, mut tb) = (Vec::with_capacity(self.batch * ni), Vec::with_capacity(self.batch * no));
        let (mut g1, mut g2) = (vec![0f32; ni * nh], vec![0f32; nh * no]);
        for chunk in order.chunks(self.batch) {
            let b = chunk.len();
            xb.clear();
            tb.clear();
            for &r in chunk {
                xb.extend_from_slice(&x[r * ni..(r + 1) * ni]);
                tb.extend_from_slice(&t[r * no..(r + 1) * no]);
            }
            let (h, o) = net.forward(&xb, b);
            // d(mean over the batch of 1/2 |o - t|^2) / d(pre-activation)
            let d_o: Vec<f32> = o.iter().zip(&tb).map(|(o, t)| (o - t) * (1.0 - o * o) / b as f32).collect();
            let mut d_h = vec![0f32; b * nh];
            gemm(1.0, View::new(&d_o, b, no), View::transposed(&net.w2, nh, no), 0.0, &mut d_h);
            for (d, hv) in d_h.iter_mut().zip(&h) {
                *d *= 1.0 - hv * hv;
            }
            gemm(1.0, View::transposed(&h, b, nh), View::new(&d_o, b, no), 0.0, &mut g2);
            gemm(1.0, View::transposed(&xb, b, ni), View::new(&d_h, b, nh), 0.0, &mut g1);
            let gb1: Vec<f32> = (0..nh).map(|j| (0..b).map(|r| d_h[r * nh + j]).sum()).collect();
            let gb2: Vec<f32> = (0..no).map(|j| (0..b).map(|r| d_o[r * no + j]).sum()).collect();
            let (lr, mu) = (self.learning_rate, self.momentum);
            for (w, v, g) in [
                (&mut net.w1, &mut self.v.w1, &g1),
                (&mut net.b1, &mut self.v.b1, &gb1),
                (&mut net.w2, &mut self.v.w2, &g2),
                (&mut net.b2, &mut self.v.b2, &gb2),
            ] {
                for ((w, v), g) in w.iter_mut().zip(v.iter_mut()).zip(g.iter()) {
                    *v = mu * *v - lr * g;
                    *w += *v;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four separable clusters in 5-D: the network learns them to within the target error.
    #[test]
    fn learns_separable_classes_and_is_deterministic() {
        let (rows, ni, no) = (80, 5, 4);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let labels: Vec<usize> = (0..rows).map(|r| r % no).collect();
        let x: Vec<f32> =
            labels.iter().flat_map(|&c| (0..ni).map(move |j| if j == c { 1.0 } else { 0.0 })).map(|v| v + rng.gen_range(-0.2..0.2)).collect();
        let t: Vec<f32> = labels.iter().flat_map(|&c| (0..no).map(move |j| if j == c { 0.8 } else { -0.8 })).collect();
        let train = || {
            let mut net = Mlp::new(ni, 8, no, 1);
            let mut tr = Trainer::new(&net, 0.2, 0.9, 8, 1);
            for _ in 0..300 {
                tr.epoch(&mut net, &x, &t, rows);
            }
            net
        };
        let net = train();
        net.check().unwrap();
        let o = net.predict(&x, rows);
        let mse: f32 = o.iter().zip(&t).map(|(a, b)| (a - b).powi(2)).sum::<f32>() / o.len() as f32;
        assert!(mse < 1e-3, "training error {mse}");
        for (r, &c) in labels.iter().enumerate() {
            let best = (0..no).max_by(|&a, &b| o[r * no + a].total_cmp(&o[r * no + b])).unwrap();
            assert_eq!(best, c);
        }
        assert_eq!(train().w1, net.w1, "same seed, same weights");
    }

    #[test]
    fn malformed_networks_are_reported() {
        let mut net = Mlp::new(3, 2, 2, 0);
        assert!(net.check().is_ok());
        net.w2.pop();
        assert!(net.check().unwrap_err().contains("do not fit"));
        let mut net = Mlp::new(3, 2, 2, 0);
        net.b1[0] = f32::NAN;
        assert!(net.check().is_err());
    }
}
