//! PCA of the training images in their four flips (exact, [`crate::pca`]) + MLP 200-100-7 with symmetric
//! sigmoid units trained by backpropagation with momentum ([`crate::mlp`]) + size classes; saved as
//! `<dir>/model.json` (options, scale, size areas, training record), `<dir>/mlp.json` (weights) and
//! `<dir>/pca.bin` (mean and components, little-endian f32).
use crate::mlp::{Mlp, Trainer};
use crate::{OUT_H, OUT_W};
use opencv::core::{self, Mat};
use opencv::prelude::*;
use pincer_common::linalg::{gemm, View};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const MODEL_VERSION: u32 = 2;
/// one-hot targets inside the symmetric sigmoid's (-1, 1) range, so they can be reached
const TARGET: f32 = 0.8;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Options {
    pub components: i32,
    pub hidden: i32,
    pub max_iterations: usize,
    pub target_error: f64,
    pub learning_rate: f64,
    pub momentum: f64,
    /// examples per weight update
    pub batch: usize,
    /// weight initialisation and example order
    pub seed: u64,
    pub min_area_px: i32,
    pub half_band_px: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            components: 200,
            hidden: 100,
            max_iterations: 3000,
            target_error: 1e-3,
            learning_rate: 0.05,
            momentum: 0.9,
            batch: 32,
            seed: 1,
            min_area_px: 40,
            half_band_px: 30.0,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Meta {
    pub version: u32,
    pub options: Options,
    pub components: i32,
    pub scale: Vec<f32>,
    /// mean pixel area of each (tool, size) in training, [tool][size]
    pub size_areas: Vec<[f64; 3]>,
    pub iterations: usize,
    pub converged: bool,
    pub train_accuracy: f64,
    pub train_seconds: f64,
    /// of `train_seconds`: the PCA, and the MLP's epochs with their convergence checks
    #[serde(default)]
    pub pca_seconds: f64,
    #[serde(default)]
    pub mlp_seconds: f64,
    pub train_images: usize,
}

pub struct Model {
    pub meta: Meta,
    mean: Vec<f32>,
    /// components x pixels, row-major
    vectors: Vec<f32>,
    mlp: Mlp,
}

#[derive(Clone, Debug)]
pub struct Prediction {
    pub tool: usize,
    pub scores: [f32; 7],
    pub size: usize,
}

fn pixels(img: &Mat) -> anyhow::Result<Vec<f32>> {
    anyhow::ensure!(
        img.typ() == core::CV_8UC1 && img.rows() == OUT_H && img.cols() == OUT_W,
        "expected a {OUT_W}x{OUT_H} grey image, got {}x{} of type {}",
        img.cols(),
        img.rows(),
        img.typ()
    );
    let scale = |b: &[u8]| b.iter().map(|v| *v as f32 / 255.0).collect();
    if img.is_continuous() {
        Ok(scale(img.data_bytes()?))
    } else {
        Ok(scale(img.try_clone()?.data_bytes()?))
    }
}

fn argmax(r: &[f32]) -> usize {
    (0..r.len()).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap_or(0)
}

impl Model {
    /// images: 500x200 CV_8UC1; tools, sizes: class indices; areas: pixel areas. Progress every 100 iterations.
    pub fn train(images: &[Mat], tools: &[usize], sizes: &[usize], areas: &[f64], o: &Options, progress: bool) -> anyhow::Result<Model> {
        anyhow::ensure!(
            !images.is_empty() && images.len() == tools.len() && tools.len() == sizes.len() && sizes.len() == areas.len(),
            "inconsistent training data"
        );
        anyhow::ensure!(o.components > 0 && o.hidden > 0 && o.batch > 0, "components, hidden units and batch must be positive");
        let t0 = std::time::Instant::now();
        let (h, w) = (OUT_H as usize, OUT_W as usize);
        let mut data = Vec::with_capacity(images.len() * h * w);
        for im in images {
            data.extend(pixels(im)?);
        }
        let n = images.len();
        if progress {
            eprintln!("  PCA of {n} images in 4 flips ({} rows) of {} pixels ...", 4 * n, h * w);
        }
        let pca = crate::pca::fit(&data, n, h, w, o.components as usize);
        drop(data);
        let pca_seconds = t0.elapsed().as_secs_f64();
        let comps = pca.eigenvalues.len();
        anyhow::ensure!(comps > 0, "the training images do not vary: no principal component");
        // one scale for every component (the first's deviation): whitening would blow the noise components up
        // to the size of the informative ones
        let rows = 4 * n;
        let s0 = (pca.eigenvalues[0] / rows as f64).sqrt().max(1e-6) as f32;
        let scale = vec![s0; comps];
        let x: Vec<f32> = pca.coords.iter().map(|v| v / s0).collect();
        // row 4 i + a is image i in flip a
        let row_tool = |r: usize| tools[r / 4];
        let t: Vec<f32> = (0..rows).flat_map(|r| (0..7).map(move |j| if j == row_tool(r) { TARGET } else { -TARGET })).collect();
        let mut mlp = Mlp::new(comps, o.hidden as usize, 7, o.seed);
        let mut trainer = Trainer::new(&mlp, o.learning_rate as f32, o.momentum as f32, o.batch, o.seed);
        let (mut it, mut acc, mut converged) = (0usize, 0.0, false);
        while it < o.max_iterations {
            trainer.epoch(&mut mlp, &x, &t, rows);
            it += 1;
            if it % 10 == 0 || it == o.max_iterations {
                let out = mlp.predict(&x, rows);
                let mse = out.iter().zip(&t).map(|(a, b)| ((a - b) as f64).powi(2)).sum::<f64>() / out.len() as f64;
                let ok = (0..rows).filter(|&r| argmax(&out[r * 7..(r + 1) * 7]) == row_tool(r)).count();
                acc = ok as f64 / rows as f64;
                anyhow::ensure!(mse.is_finite(), "training diverged at iteration {it}: lower the learning rate");
                if progress && it % 100 == 0 {
                    eprintln!("  mlp iteration {it}: training error {mse:.5}, training accuracy {:.1} %", 100.0 * acc);
                }
                // converged: every training image right and the mean squared error below `target_error`
                if acc == 1.0 && mse < o.target_error {
                    converged = true;
                    break;
                }
            }
        }
        // size classes: mean area of each (tool, size)
        let mut sum = [[0f64; 3]; 7];
        let mut cnt = [[0usize; 3]; 7];
        for i in 0..n {
            sum[tools[i]][sizes[i]] += areas[i].ln();
            cnt[tools[i]][sizes[i]] += 1;
        }
        let size_areas = (0..7).map(|t| [0, 1, 2].map(|s| if cnt[t][s] > 0 { (sum[t][s] / cnt[t][s] as f64).exp() } else { f64::NAN })).collect();
        let train_seconds = t0.elapsed().as_secs_f64();
        let meta = Meta {
            version: MODEL_VERSION,
            options: o.clone(),
            components: comps as i32,
            scale,
            size_areas,
            iterations: it,
            converged,
            train_accuracy: acc,
            train_seconds,
            pca_seconds,
            mlp_seconds: train_seconds - pca_seconds,
            train_images: n,
        };
        Ok(Model { meta, mean: pca.mean, vectors: pca.vectors, mlp })
    }

    /// Scores averaged over the image and its three flips (the classifier was trained on all four).
    pub fn predict(&self, img: &Mat, area: f64) -> anyhow::Result<Prediction> {
        let (h, w) = (OUT_H as usize, OUT_W as usize);
        let d = h * w;
        let px = pixels(img)?;
        let k = self.meta.components as usize;
        let mut rows = vec![0f32; 4 * d];
        for f in 0..4 {
            crate::pca::flip_into(&px, h, w, f, &mut rows[f * d..(f + 1) * d]);
        }
        for r in rows.chunks_exact_mut(d) {
            for (v, m) in r.iter_mut().zip(&self.mean) {
                *v -= m;
            }
        }
        let mut x = vec![0f32; 4 * k];
        gemm(1.0, View::new(&rows, 4, d), View::transposed(&self.vectors, k, d), 0.0, &mut x);
        for r in x.chunks_exact_mut(k) {
            for (v, s) in r.iter_mut().zip(&self.meta.scale) {
                *v /= s;
            }
        }
        let out = self.mlp.predict(&x, 4);
        let mut scores = [0f32; 7];
        for r in out.chunks_exact(7) {
            for j in 0..7 {
                scores[j] += r[j] / 4.0;
            }
        }
        let tool = argmax(&scores);
        let la = area.max(1.0).ln();
        let size = (0..3)
            .filter(|&s| self.meta.size_areas[tool][s].is_finite())
            .min_by(|&a, &b| (self.meta.size_areas[tool][a].ln() - la).abs().total_cmp(&(self.meta.size_areas[tool][b].ln() - la).abs()))
            .unwrap_or(1);
        Ok(Prediction { tool, scores, size })
    }

    pub fn save(&self, dir: &Path) -> anyhow::Result<()> {
        std::fs::create_dir_all(dir)?;
        std::fs::write(dir.join("model.json"), serde_json::to_string_pretty(&self.meta)? + "\n")?;
        std::fs::write(dir.join("mlp.json"), serde_json::to_string(&self.mlp)? + "\n")?;
        let mut bytes = Vec::with_capacity((self.mean.len() + self.vectors.len()) * 4);
        for v in self.mean.iter().chain(&self.vectors) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::write(dir.join("pca.bin"), bytes)?;
        Ok(())
    }

    pub fn load(dir: &Path) -> anyhow::Result<Model> {
        let jp = dir.join("model.json");
        let meta: Meta = serde_json::from_str(
            &std::fs::read_to_string(&jp)
                .map_err(|e| anyhow::anyhow!("cannot read {}: {e} (launch_scripts/setup trains it; or `pincer_tool_id train`)", jp.display()))?,
        )
        .map_err(|e| anyhow::anyhow!("{}: {e}: retrain", jp.display()))?;
        anyhow::ensure!(meta.version == MODEL_VERSION, "{}: model version {}, this build reads {MODEL_VERSION}: retrain", jp.display(), meta.version);
        let n = (OUT_W * OUT_H) as usize;
        let pp = dir.join("pca.bin");
        let raw = std::fs::read(&pp).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", pp.display()))?;
        let k = meta.components as usize;
        anyhow::ensure!(raw.len() == (k + 1) * n * 4, "{}: {} bytes, expected {}", pp.display(), raw.len(), (k + 1) * n * 4);
        anyhow::ensure!(meta.scale.len() == k && meta.size_areas.len() == 7, "{}: scale or size areas do not fit {k} components", jp.display());
        let mut vals: Vec<f32> = raw.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let vectors = vals.split_off(n);
        let mp = dir.join("mlp.json");
        let mlp: Mlp = serde_json::from_str(&std::fs::read_to_string(&mp).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", mp.display()))?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", mp.display()))?;
        mlp.check().map_err(|e| anyhow::anyhow!("{}: {e}", mp.display()))?;
        anyhow::ensure!(
            mlp.inputs == k && mlp.outputs == 7,
            "{}: a {}-{}-{} network for {k} components",
            mp.display(),
            mlp.inputs,
            mlp.hidden,
            mlp.outputs
        );
        Ok(Model { meta, mean: vals, vectors, mlp })
    }
}
