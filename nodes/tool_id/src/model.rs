//! PCA (OpenCV) + backprop MLP 200-100-7 (OpenCV ANN_MLP) + size classes; saved as `<dir>/model.json`,
//! `<dir>/mlp.yml` and `<dir>/pca.bin` (mean and eigenvectors, little-endian f32).
use crate::{OUT_H, OUT_W};
use opencv::core::{self, Mat, Ptr, TermCriteria};
use opencv::ml::{self, TrainData, ANN_MLP};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const MODEL_VERSION: u32 = 1;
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
            momentum: 0.1,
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
    pub train_images: usize,
}

pub struct Model {
    pub meta: Meta,
    mean: Mat,
    vectors: Mat,
    mlp: Ptr<ANN_MLP>,
}

#[derive(Clone, Debug)]
pub struct Prediction {
    pub tool: usize,
    pub scores: [f32; 7],
    pub size: usize,
}

fn flat(img: &Mat) -> opencv::Result<Mat> {
    let mut f = Mat::default();
    img.convert_to(&mut f, core::CV_32F, 1.0 / 255.0, 0.0)?;
    f.reshape(1, 1)?.try_clone()
}

impl Model {
    /// images: 500x200 CV_8UC1; tools, sizes: class indices; areas: pixel areas. Progress every 100 iterations.
    pub fn train(images: &[Mat], tools: &[usize], sizes: &[usize], areas: &[f64], o: &Options, progress: bool) -> anyhow::Result<Model> {
        anyhow::ensure!(
            !images.is_empty() && images.len() == tools.len() && tools.len() == sizes.len() && sizes.len() == areas.len(),
            "inconsistent training data"
        );
        let t0 = std::time::Instant::now();
        // every training image in its four flips
        let (tools, sizes, areas): (Vec<usize>, Vec<usize>, Vec<f64>) = (
            tools.iter().flat_map(|&t| [t; 4]).collect(),
            sizes.iter().flat_map(|&t| [t; 4]).collect(),
            areas.iter().flat_map(|&t| [t; 4]).collect(),
        );
        let (tools, sizes, areas) = (&tools[..], &sizes[..], &areas[..]);
        let mut data = Mat::new_rows_cols_with_default(images.len() as i32 * 4, OUT_W * OUT_H, core::CV_32F, core::Scalar::all(0.0))?;
        for (i, im) in images.iter().enumerate() {
            for (k, v) in flips(im)?.iter().enumerate() {
                flat(v)?.copy_to(&mut data.row_mut(4 * i as i32 + k as i32)?)?;
            }
        }
        if progress {
            eprintln!("  PCA of {} images (4 flips each) of {} pixels ...", data.rows(), data.cols());
        }
        let k = o.components.min(data.rows() - 1);
        let pca = core::PCA::new(&data, &core::no_array(), core::PCA_DATA_AS_ROW, k)?;
        let mut proj = Mat::default();
        pca.project_to(&data, &mut proj)?;
        let comps = proj.cols();
        // one scale for every component (the first's deviation): whitening would blow the noise components up
        // to the size of the informative ones
        let mut s0 = 0f64;
        for i in 0..proj.rows() {
            let v = *proj.at_2d::<f32>(i, 0)? as f64;
            s0 += v * v;
        }
        let scale = vec![((s0 / proj.rows() as f64).sqrt().max(1e-6)) as f32; comps as usize];
        let x = scaled(&proj, &scale)?;
        let mut y = Mat::new_rows_cols_with_default(data.rows(), 7, core::CV_32F, core::Scalar::all(-TARGET as f64))?;
        for (i, &t) in tools.iter().enumerate() {
            *y.at_2d_mut::<f32>(i as i32, t as i32)? = TARGET;
        }
        let mut mlp = ANN_MLP::create()?;
        let layers = Mat::from_slice(&[comps, o.hidden, 7])?.try_clone()?;
        mlp.set_layer_sizes(&layers)?;
        mlp.set_activation_function(ml::ANN_MLP_SIGMOID_SYM, 1.0, 1.0)?;
        mlp.set_train_method(ml::ANN_MLP_BACKPROP, o.learning_rate, o.momentum)?;
        mlp.set_term_criteria(TermCriteria::new(core::TermCriteria_COUNT, 1, 0.0)?)?;
        let td = TrainData::create_def(&x, ml::ROW_SAMPLE, &y)?;
        mlp.train_with_data(&td, 0)?;
        let (mut it, mut acc, mut converged) = (1usize, 0.0, false);
        while it < o.max_iterations {
            mlp.train_with_data(&td, ml::ANN_MLP_UPDATE_WEIGHTS)?;
            it += 1;
            if it % 10 == 0 {
                let mut out = Mat::default();
                mlp.predict(&x, &mut out, 0)?;
                let (mut mse, mut ok) = (0.0, 0);
                for i in 0..out.rows() {
                    let r = out.at_row::<f32>(i)?;
                    let best = (0..7).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap();
                    if best == tools[i as usize] {
                        ok += 1;
                    }
                    for j in 0..7 {
                        let t = if j == tools[i as usize] { TARGET } else { -TARGET };
                        mse += ((r[j] - t) as f64).powi(2);
                    }
                }
                mse /= (out.rows() * 7) as f64;
                acc = ok as f64 / out.rows() as f64;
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
        for i in 0..tools.len() {
            sum[tools[i]][sizes[i]] += areas[i].ln();
            cnt[tools[i]][sizes[i]] += 1;
        }
        let size_areas = (0..7).map(|t| [0, 1, 2].map(|s| if cnt[t][s] > 0 { (sum[t][s] / cnt[t][s] as f64).exp() } else { f64::NAN })).collect();
        let meta = Meta {
            version: MODEL_VERSION,
            options: o.clone(),
            components: comps,
            scale,
            size_areas,
            iterations: it,
            converged,
            train_accuracy: acc,
            train_seconds: t0.elapsed().as_secs_f64(),
            train_images: images.len(),
        };
        Ok(Model { meta, mean: pca.mean().try_clone()?, vectors: pca.eigenvectors().try_clone()?, mlp })
    }

    /// Scores averaged over the image and its three flips (the classifier was trained on all four).
    pub fn predict(&self, img: &Mat, area: f64) -> anyhow::Result<Prediction> {
        let mut scores = [0f32; 7];
        for v in flips(img)? {
            let s = self.scores_of(&v)?;
            for j in 0..7 {
                scores[j] += s[j] / 4.0;
            }
        }
        let tool = (0..7).max_by(|&a, &b| scores[a].total_cmp(&scores[b])).unwrap();
        let la = area.max(1.0).ln();
        let size = (0..3)
            .filter(|&s| self.meta.size_areas[tool][s].is_finite())
            .min_by(|&a, &b| (self.meta.size_areas[tool][a].ln() - la).abs().total_cmp(&(self.meta.size_areas[tool][b].ln() - la).abs()))
            .unwrap_or(1);
        Ok(Prediction { tool, scores, size })
    }

    fn scores_of(&self, img: &Mat) -> anyhow::Result<[f32; 7]> {
        let f = flat(img)?;
        anyhow::ensure!(f.cols() == self.mean.cols(), "image of {} pixels, model expects {}", f.cols(), self.mean.cols());
        let mut centred = Mat::default();
        core::subtract(&f, &self.mean, &mut centred, &core::no_array(), -1)?;
        // one dot product per component (gemm with a transposed 200x100000 operand copies it on every call)
        let mut proj = Mat::new_rows_cols_with_default(1, self.vectors.rows(), core::CV_32F, core::Scalar::all(0.0))?;
        for j in 0..self.vectors.rows() {
            *proj.at_2d_mut::<f32>(0, j)? = centred.dot(&self.vectors.row(j)?)? as f32;
        }
        let x = scaled(&proj, &self.meta.scale)?;
        let mut out = Mat::default();
        self.mlp.predict(&x, &mut out, 0)?;
        let r = out.at_row::<f32>(0)?;
        let mut scores = [0f32; 7];
        scores.copy_from_slice(&r[..7]);
        Ok(scores)
    }

    pub fn save(&self, dir: &Path) -> anyhow::Result<()> {
        std::fs::create_dir_all(dir)?;
        std::fs::write(dir.join("model.json"), serde_json::to_string_pretty(&self.meta)? + "\n")?;
        self.mlp.save(dir.join("mlp.yml").to_string_lossy().as_ref())?;
        let mut bytes = Vec::with_capacity(((self.vectors.rows() + 1) * self.vectors.cols() * 4) as usize);
        for m in [&self.mean, &self.vectors] {
            for i in 0..m.rows() {
                for v in m.at_row::<f32>(i)? {
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        std::fs::write(dir.join("pca.bin"), bytes)?;
        Ok(())
    }

    pub fn load(dir: &Path) -> anyhow::Result<Model> {
        let jp = dir.join("model.json");
        let meta: Meta =
            serde_json::from_str(&std::fs::read_to_string(&jp).map_err(|e| {
                anyhow::anyhow!("cannot read {}: {e} (train with `pincer_tool_id train` or launch_scripts/tool_id_eval)", jp.display())
            })?)?;
        anyhow::ensure!(meta.version == MODEL_VERSION, "{}: model version {}, this build reads {MODEL_VERSION}: retrain", jp.display(), meta.version);
        let n = (OUT_W * OUT_H) as usize;
        let raw = std::fs::read(dir.join("pca.bin"))?;
        let k = meta.components as usize;
        anyhow::ensure!(raw.len() == (k + 1) * n * 4, "{}: {} bytes, expected {}", dir.join("pca.bin").display(), raw.len(), (k + 1) * n * 4);
        let vals: Vec<f32> = raw.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let mean = Mat::from_slice(&vals[..n])?.try_clone()?;
        let vectors = Mat::from_slice(&vals[n..])?.reshape(1, k as i32)?.try_clone()?;
        let mp = dir.join("mlp.yml");
        anyhow::ensure!(mp.is_file(), "missing {}", mp.display());
        let mlp = ANN_MLP::load(mp.to_string_lossy().as_ref())?;
        Ok(Model { meta, mean, vectors, mlp })
    }
}

/// The image and its flips about the long axis, the short axis and both: a tool's canonical direction from its
/// third moments is a coin toss when the tool is nearly symmetric, so the classifier learns all four.
pub fn flips(img: &Mat) -> opencv::Result<Vec<Mat>> {
    let mut out = vec![img.try_clone()?];
    for code in [0, 1, -1] {
        let mut f = Mat::default();
        core::flip(img, &mut f, code)?;
        out.push(f);
    }
    Ok(out)
}

fn scaled(proj: &Mat, scale: &[f32]) -> opencv::Result<Mat> {
    let mut x = proj.try_clone()?;
    for i in 0..x.rows() {
        let r = x.at_row_mut::<f32>(i)?;
        for (v, s) in r.iter_mut().zip(scale) {
            *v /= s;
        }
    }
    Ok(x)
}
