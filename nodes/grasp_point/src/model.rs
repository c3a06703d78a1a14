//! The two classifiers: L2-regularised logistic regression fitted by Newton's method ([`crate::logistic`]: the
//! objective of scikit-learn's LogisticRegression with C = 1/`lr_alpha`) and an RBF-kernel SVM (OpenCV ml) whose C and gamma come from a
//! 5x5 grid search with cross-validation: leave-one-object-out when the samples carry their object (each setting
//! is judged on an object it never saw, which is what the never-trained objects ask of it), else OpenCV's
//! stratified k-fold `SVM::train_auto`. Features are
//! standardised with the training set's mean and deviation, stored with the model.
//!
//! Saved as `<dir>/<kind>.yml` (OpenCV's own format) next to `<dir>/<kind>.json` (standardisation, score sign,
//! the feature parameters and version, the chosen hyper-parameters and training statistics).
//!
//! The ground truth has two rules, chosen by the footprint's aspect ratio (`features::COMPACT_RATIO`): a band
//! across an elongated object's long axis, a disc about a compact one's centre. A [`Classifier`] holds one model
//! per rule: `<kind>.*` for elongated footprints and, when the training images hold compact ones,
//! `<kind>_compact.*`; each object is scored by the one its mask's footprint selects.
use crate::features::{Feature, FeatureParams, FEATURE_LEN, FEATURE_VERSION};
use opencv::core::{self, Mat, Ptr, TermCriteria};
use opencv::ml::{self, ParamGrid, TrainData, SVM};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    Lr,
    Svm,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Lr => "lr",
            Kind::Svm => "svm",
        }
    }
    pub fn parse(s: &str) -> Result<Kind, String> {
        match s {
            "lr" => Ok(Kind::Lr),
            "svm" => Ok(Kind::Svm),
            _ => Err(format!("unknown classifier '{s}': use lr or svm")),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainOptions {
    /// 5 values each: min, min*step, ... min*step^4
    pub c_min: f64,
    pub c_step: f64,
    pub gamma_min: f64,
    pub gamma_step: f64,
    pub grid_points: u32,
    pub folds: i32,
    /// logistic regression: weight of the L2 penalty (alpha/2 |w|^2 plus the summed log-loss; scikit-learn's C = 1/alpha)
    #[serde(default = "one")]
    pub lr_alpha: f64,
    /// logistic regression: Newton's method stops at this many steps or when the gradient's norm per training row
    /// is below the tolerance
    #[serde(default = "lr_iterations")]
    pub lr_max_iterations: u64,
    #[serde(default = "lr_tolerance")]
    pub lr_gradient_tolerance: f64,
    #[serde(default = "cap_3000")]
    pub max_per_class: usize,
}

// what models saved before these options existed were trained with
fn cap_3000() -> usize {
    3000
}
fn one() -> f64 {
    1.0
}
fn lr_iterations() -> u64 {
    100
}
fn lr_tolerance() -> f64 {
    1e-4
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            c_min: 0.1,
            c_step: 10.0,
            gamma_min: 0.0002,
            gamma_step: 5.0,
            grid_points: 5,
            folds: 5,
            lr_alpha: one(),
            lr_max_iterations: lr_iterations(),
            lr_gradient_tolerance: lr_tolerance(),
            max_per_class: 3000,
        }
    }
}

impl TrainOptions {
    pub fn c_values(&self) -> Vec<f64> {
        (0..self.grid_points).map(|k| self.c_min * self.c_step.powi(k as i32)).collect()
    }
    pub fn gamma_values(&self) -> Vec<f64> {
        (0..self.grid_points).map(|k| self.gamma_min * self.gamma_step.powi(k as i32)).collect()
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Meta {
    pub kind: Kind,
    pub feature_version: u32,
    pub features: FeatureParams,
    pub mean: Vec<f32>,
    pub scale: Vec<f32>,
    /// multiplies the raw output so that larger means "grasping point"
    pub sign: f32,
    /// decision threshold on the signed score (SVM 0, LR logit 0)
    pub threshold: f32,
    pub c: Option<f64>,
    pub gamma: Option<f64>,
    /// the chosen setting's mean balanced accuracy over the held-out groups (leave-one-object-out)
    #[serde(default)]
    pub cv_balanced_accuracy: Option<f64>,
    pub train_samples: usize,
    pub train_positives: usize,
    pub train_seconds: f64,
    pub options: TrainOptions,
    /// `compact` for the compact-footprint model (its grid search folds over images: it has one training
    /// object); absent for the elongated one
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub footprint: Option<String>,
}

pub struct Model {
    pub meta: Meta,
    svm: Option<Ptr<SVM>>,
    lr_theta: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("opencv: {0}")]
    Cv(#[from] opencv::Error),
    #[error("{0}")]
    Io(String),
    #[error("{0}")]
    Bad(String),
}

fn to_mat(rows: &[Feature], mean: &[f32], scale: &[f32]) -> Result<Mat, opencv::Error> {
    let mut m = Mat::new_rows_cols_with_default(rows.len() as i32, FEATURE_LEN as i32, core::CV_32F, core::Scalar::all(0.0))?;
    for (i, r) in rows.iter().enumerate() {
        let out = m.at_row_mut::<f32>(i as i32)?;
        for j in 0..FEATURE_LEN {
            out[j] = (r[j] - mean[j]) / scale[j];
        }
    }
    Ok(m)
}

/// Mean and deviation per feature (deviation floored so constant features stay finite).
pub fn standardisation(rows: &[Feature]) -> (Vec<f32>, Vec<f32>) {
    let n = rows.len().max(1) as f64;
    let mut mean = vec![0f64; FEATURE_LEN];
    for r in rows {
        for j in 0..FEATURE_LEN {
            mean[j] += r[j] as f64;
        }
    }
    mean.iter_mut().for_each(|m| *m /= n);
    let mut var = vec![0f64; FEATURE_LEN];
    for r in rows {
        for j in 0..FEATURE_LEN {
            let d = r[j] as f64 - mean[j];
            var[j] += d * d;
        }
    }
    (mean.iter().map(|&m| m as f32).collect(), var.iter().map(|&v| ((v / n).sqrt().max(1e-3)) as f32).collect())
}

fn new_svm(c: f64, gamma: f64) -> Result<Ptr<SVM>, opencv::Error> {
    let mut svm = SVM::create()?;
    svm.set_type(ml::SVM_C_SVC)?;
    svm.set_kernel(ml::SVM_RBF)?;
    svm.set_c(c)?;
    svm.set_gamma(gamma)?;
    svm.set_term_criteria(TermCriteria::new(core::TermCriteria_MAX_ITER + core::TermCriteria_EPS, 20000, 1e-4)?)?;
    Ok(svm)
}

fn rows_of(m: &Mat, idx: &[usize]) -> Result<Mat, opencv::Error> {
    let mut out = Mat::new_rows_cols_with_default(idx.len() as i32, m.cols(), m.typ(), core::Scalar::all(0.0))?;
    for (k, &i) in idx.iter().enumerate() {
        out.at_row_mut::<f32>(k as i32)?.copy_from_slice(m.at_row::<f32>(i as i32)?);
    }
    Ok(out)
}

/// Mean of the two classes' recalls.
pub fn balanced_accuracy(truth: &[i32], pred: &[i32]) -> f64 {
    let mut c = [[0usize; 2]; 2];
    for (&t, &p) in truth.iter().zip(pred) {
        c[(t == 1) as usize][(p == 1) as usize] += 1;
    }
    balanced_of_counts(&c)
}

/// The same from counts c[truth][predicted]; a class without samples is left out (NaN when both are empty).
pub fn balanced_of_counts(c: &[[usize; 2]; 2]) -> f64 {
    let r = |k: usize| {
        let n = c[k][0] + c[k][1];
        if n == 0 {
            f64::NAN
        } else {
            c[k][k] as f64 / n as f64
        }
    };
    match (r(0).is_nan(), r(1).is_nan()) {
        (false, false) => (r(0) + r(1)) / 2.0,
        (false, true) => r(0),
        _ => r(1),
    }
}

/// The 5x5 (grid_points^2) grid over C and gamma, each setting scored by leave-one-group-out balanced
/// accuracy; ties go to the first (smallest C, then smallest gamma). Returns (C, gamma, score).
fn grid_search_by_group(samples: &Mat, y: &[i32], groups: &[usize], o: &TrainOptions, progress: bool) -> Result<(f64, f64, f64), ModelError> {
    let ids: Vec<usize> = groups.iter().copied().collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let folds: Vec<(Mat, Mat, Mat, Vec<i32>)> = ids
        .iter()
        .map(|&g| {
            let tr: Vec<usize> = (0..y.len()).filter(|&i| groups[i] != g).collect();
            let te: Vec<usize> = (0..y.len()).filter(|&i| groups[i] == g).collect();
            let ytr: Vec<i32> = tr.iter().map(|&i| y[i]).collect();
            Ok((rows_of(samples, &tr)?, Mat::from_slice(&ytr)?.t()?.to_mat()?, rows_of(samples, &te)?, te.iter().map(|&i| y[i]).collect()))
        })
        .collect::<Result<_, opencv::Error>>()?;
    let mut best = (f64::NAN, f64::NAN, f64::MIN);
    let t0 = std::time::Instant::now();
    for (ci, &c) in o.c_values().iter().enumerate() {
        for &g in &o.gamma_values() {
            let mut sum = 0.0;
            for (xtr, ytr, xte, yte) in &folds {
                let mut svm = new_svm(c, g)?;
                svm.train(xtr, ml::ROW_SAMPLE, ytr)?;
                let mut res = Mat::default();
                svm.predict(xte, &mut res, 0)?;
                let pred: Vec<i32> = (0..res.rows()).map(|i| res.at_2d::<f32>(i, 0).map(|v| v.round() as i32)).collect::<Result<_, _>>()?;
                sum += balanced_accuracy(yte, &pred);
            }
            let score = sum / folds.len() as f64;
            if score > best.2 {
                best = (c, g, score);
            }
        }
        if progress {
            eprintln!(
                "  grid search: C {}/{} done, best so far C {} gamma {} ({:.2} %), {:.0} s",
                ci + 1,
                o.grid_points,
                best.0,
                best.1,
                100.0 * best.2,
                t0.elapsed().as_secs_f64()
            );
        }
    }
    Ok(best)
}

impl Model {
    /// Trains one classifier on features `x` with labels `y` (1 grasping point, 0 not); the caller balances.
    /// `groups` (one per sample, e.g. the object it came from) selects leave-one-group-out cross-validation
    /// for the SVM's grid search; with fewer than two groups, OpenCV's stratified k-fold `train_auto` runs.
    pub fn train(
        kind: Kind,
        x: &[Feature],
        y: &[i32],
        groups: &[usize],
        features: &FeatureParams,
        o: &TrainOptions,
        progress: bool,
    ) -> Result<Model, ModelError> {
        if x.len() != y.len() || x.is_empty() {
            return Err(ModelError::Bad(format!("{} samples, {} labels", x.len(), y.len())));
        }
        if groups.len() != x.len() {
            return Err(ModelError::Bad(format!("{} samples, {} groups", x.len(), groups.len())));
        }
        let pos = y.iter().filter(|&&l| l == 1).count();
        if pos == 0 || pos == y.len() {
            return Err(ModelError::Bad("training needs both classes".into()));
        }
        if o.folds < 2 {
            return Err(ModelError::Bad("folds must be >= 2".into()));
        }
        let t0 = std::time::Instant::now();
        let (mean, scale) = standardisation(x);
        let samples = to_mat(x, &mean, &scale)?;
        let mut meta = Meta {
            kind,
            feature_version: FEATURE_VERSION,
            features: features.clone(),
            mean,
            scale,
            sign: 1.0,
            threshold: 0.0,
            c: None,
            gamma: None,
            cv_balanced_accuracy: None,
            train_samples: x.len(),
            train_positives: pos,
            train_seconds: 0.0,
            options: o.clone(),
            footprint: None,
        };
        let mut model = match kind {
            Kind::Svm => {
                let responses = Mat::from_slice(y)?.t()?.to_mat()?;
                let n_groups = groups.iter().collect::<std::collections::BTreeSet<_>>().len();
                let svm = if n_groups >= 2 {
                    // leave-one-object-out grid search: each setting is scored on an object it was not trained on
                    let (c, g, cv) = grid_search_by_group(&samples, y, groups, o, progress)?;
                    meta.cv_balanced_accuracy = Some(cv);
                    let mut svm = new_svm(c, g)?;
                    svm.train(&samples, ml::ROW_SAMPLE, &responses)?;
                    svm
                } else {
                    let data = TrainData::create_def(&samples, ml::ROW_SAMPLE, &responses)?;
                    let mut svm = new_svm(1.0, 1.0)?;
                    // OpenCV steps a grid from min while below max: max just past the last wanted value
                    let grid = |min: f64, step: f64| ParamGrid::for_range(min, min * step.powi(o.grid_points as i32 - 1) * step.sqrt(), step);
                    let off = || ParamGrid::for_range(1.0, 1.0, 0.0);
                    svm.train_auto(&data, o.folds, grid(o.c_min, o.c_step)?, grid(o.gamma_min, o.gamma_step)?, off()?, off()?, off()?, off()?, true)?;
                    svm
                };
                meta.c = Some(svm.get_c()?);
                meta.gamma = Some(svm.get_gamma()?);
                Model { meta, svm: Some(svm), lr_theta: vec![] }
            }
            Kind::Lr => {
                let xs: Vec<f64> = x.iter().flat_map(|r| (0..FEATURE_LEN).map(|j| ((r[j] - meta.mean[j]) / meta.scale[j]) as f64)).collect();
                let ys: Vec<bool> = y.iter().map(|&l| l == 1).collect();
                let fit = crate::logistic::fit(&xs, x.len(), FEATURE_LEN, &ys, o.lr_alpha, o.lr_max_iterations as usize, o.lr_gradient_tolerance)
                    .map_err(|e| ModelError::Bad(format!("logistic regression: {e}")))?;
                let theta: Vec<f64> = std::iter::once(fit.intercept).chain(fit.weights).collect();
                if theta.len() != FEATURE_LEN + 1 || theta.iter().any(|v| !v.is_finite()) {
                    return Err(ModelError::Bad(format!("logistic regression gave {} weights, or one not finite", theta.len())));
                }
                Model { meta, svm: None, lr_theta: theta }
            }
        };
        // the sign that makes larger scores mean "grasping point", from the training data itself
        let raw = model.raw(&samples)?;
        let (mut s1, mut n1, mut s0, mut n0) = (0.0, 0, 0.0, 0);
        for (r, &l) in raw.iter().zip(y) {
            if l == 1 {
                s1 += *r as f64;
                n1 += 1
            } else {
                s0 += *r as f64;
                n0 += 1
            }
        }
        if s1 / (n1 as f64) < s0 / (n0 as f64) {
            model.meta.sign = -1.0;
        }
        model.meta.train_seconds = t0.elapsed().as_secs_f64();
        Ok(model)
    }

    fn raw(&self, samples: &Mat) -> Result<Vec<f32>, opencv::Error> {
        let mut out = Vec::with_capacity(samples.rows() as usize);
        if let Some(svm) = &self.svm {
            let mut res = Mat::default();
            svm.predict(samples, &mut res, ml::StatModel_RAW_OUTPUT)?;
            for i in 0..res.rows() {
                out.push(*res.at_2d::<f32>(i, 0)?);
            }
        } else {
            for i in 0..samples.rows() {
                let r = samples.at_row::<f32>(i)?;
                out.push((self.lr_theta[0] + r.iter().zip(&self.lr_theta[1..]).map(|(a, b)| *a as f64 * b).sum::<f64>()) as f32);
            }
        }
        Ok(out)
    }

    /// Scores of raw (unstandardised) features: larger means more likely a grasping point; > threshold is "yes".
    pub fn scores(&self, x: &[Feature]) -> Result<Vec<f32>, ModelError> {
        if x.is_empty() {
            return Ok(vec![]);
        }
        let m = to_mat(x, &self.meta.mean, &self.meta.scale)?;
        Ok(self.raw(&m)?.into_iter().map(|r| r * self.meta.sign).collect())
    }

    /// The file stem: `<kind>`, or `<kind>_compact` for the compact-footprint model.
    pub fn stem(kind: Kind, compact: bool) -> String {
        if compact {
            format!("{}_compact", kind.name())
        } else {
            kind.name().to_string()
        }
    }

    pub fn save(&self, dir: &Path) -> Result<(), ModelError> {
        std::fs::create_dir_all(dir).map_err(|e| ModelError::Io(format!("{}: {e}", dir.display())))?;
        let k = Model::stem(self.meta.kind, self.meta.footprint.is_some());
        if let Some(svm) = &self.svm {
            svm.save(dir.join(format!("{k}.yml")).to_string_lossy().as_ref())?;
        }
        let mut v = serde_json::to_value(&self.meta).map_err(|e| ModelError::Io(e.to_string()))?;
        if self.meta.kind == Kind::Lr {
            v["theta"] = serde_json::json!(self.lr_theta);
        }
        std::fs::write(dir.join(format!("{k}.json")), serde_json::to_string_pretty(&v).unwrap() + "\n").map_err(|e| ModelError::Io(e.to_string()))?;
        Ok(())
    }

    pub fn load(dir: &Path, kind: Kind) -> Result<Model, ModelError> {
        Model::load_stem(dir, kind, false)
    }

    /// `<dir>/<kind>.*`, or `<dir>/<kind>_compact.*` when `compact`.
    pub fn load_stem(dir: &Path, kind: Kind, compact: bool) -> Result<Model, ModelError> {
        let k = Model::stem(kind, compact);
        let k = k.as_str();
        let jp = dir.join(format!("{k}.json"));
        let text = std::fs::read_to_string(&jp)
            .map_err(|e| ModelError::Io(format!("cannot read {}: {e} (train with `pincer_grasp_point train`)", jp.display())))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| ModelError::Io(format!("{}: {e}", jp.display())))?;
        let meta: Meta = serde_json::from_value(v.clone()).map_err(|e| ModelError::Io(format!("{}: {e}", jp.display())))?;
        if meta.feature_version != FEATURE_VERSION {
            return Err(ModelError::Bad(format!(
                "{} was trained on feature version {}, this build computes version {FEATURE_VERSION}: retrain",
                jp.display(),
                meta.feature_version
            )));
        }
        if meta.kind != kind || meta.footprint.is_some() != compact || meta.mean.len() != FEATURE_LEN || meta.scale.len() != FEATURE_LEN {
            return Err(ModelError::Bad(format!("{}: not a {k} model of {FEATURE_LEN} features", jp.display())));
        }
        match kind {
            Kind::Svm => {
                let yp = dir.join(format!("{k}.yml"));
                if !yp.is_file() {
                    return Err(ModelError::Io(format!("missing {}", yp.display())));
                }
                let svm = <SVM>::load(yp.to_string_lossy().as_ref())?;
                if svm.get_var_count()? != FEATURE_LEN as i32 {
                    return Err(ModelError::Bad(format!("{}: SVM of {} features", yp.display(), svm.get_var_count()?)));
                }
                Ok(Model { meta, svm: Some(svm), lr_theta: vec![] })
            }
            Kind::Lr => {
                let theta: Vec<f64> =
                    serde_json::from_value(v["theta"].clone()).map_err(|e| ModelError::Io(format!("{}: theta: {e}", jp.display())))?;
                if theta.len() != FEATURE_LEN + 1 {
                    return Err(ModelError::Bad(format!("{}: {} weights", jp.display(), theta.len())));
                }
                Ok(Model { meta, svm: None, lr_theta: theta })
            }
        }
    }
}

/// One classifier kind as the node and the evaluation use it: the elongated-footprint model and, when one was
/// trained, the compact-footprint model; [`Classifier::for_footprint`] picks by the object's mask.
pub struct Classifier {
    pub kind: Kind,
    pub elongated: Model,
    pub compact: Option<Model>,
}

impl Classifier {
    /// `<dir>/<kind>.*` and, if present, `<dir>/<kind>_compact.*` (both on the same feature parameters).
    pub fn load(dir: &Path, kind: Kind) -> Result<Classifier, ModelError> {
        let elongated = Model::load(dir, kind)?;
        let compact = if dir.join(format!("{}.json", Model::stem(kind, true))).is_file() { Some(Model::load_stem(dir, kind, true)?) } else { None };
        if let Some(c) = &compact {
            if c.meta.features != elongated.meta.features {
                return Err(ModelError::Bad(format!(
                    "{}: {} and its compact model were trained on different feature parameters",
                    dir.display(),
                    kind.name()
                )));
            }
        }
        Ok(Classifier { kind, elongated, compact })
    }

    /// The model for an object whose footprint is (`compact`) or is not compact; the elongated one when no
    /// compact model was trained.
    pub fn for_footprint(&self, compact: bool) -> &Model {
        match (&self.compact, compact) {
            (Some(c), true) => c,
            _ => &self.elongated,
        }
    }

    pub fn features(&self) -> &FeatureParams {
        &self.elongated.meta.features
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(n: usize, shift: f32) -> (Vec<Feature>, Vec<i32>) {
        let x = (0..n)
            .map(|i| {
                let mut f = [0f32; FEATURE_LEN];
                f[0] = (i % 2) as f32 + shift;
                f[1] = (i % 7) as f32 * 0.1;
                f
            })
            .collect();
        (x, (0..n).map(|i| (i % 2) as i32).collect())
    }

    /// The fitted weights minimise scikit-learn's objective (C = 1): |w|^2 / 2 plus the summed log-loss, the
    /// intercept unpenalised. At the optimum its gradient vanishes.
    #[test]
    fn logistic_regression_reaches_the_penalised_log_loss_optimum() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let n = 400;
        let x: Vec<Feature> = (0..n)
            .map(|_| {
                let mut f = [0f32; FEATURE_LEN];
                f.iter_mut().for_each(|v| *v = rng.gen_range(-1.0..1.0));
                f
            })
            .collect();
        // noisy labels from a linear rule: not separable, so the optimum is finite even without the penalty
        let y: Vec<i32> = x.iter().map(|f| (f[0] + 0.5 * f[1] - 0.2 + rng.gen_range(-0.5f32..0.5) > 0.0) as i32).collect();
        let m = Model::train(Kind::Lr, &x, &y, &vec![0; n], &FeatureParams::default(), &TrainOptions::default(), false).unwrap();
        let z: Vec<Vec<f64>> = x.iter().map(|f| (0..FEATURE_LEN).map(|j| ((f[j] - m.meta.mean[j]) / m.meta.scale[j]) as f64).collect()).collect();
        // the score's sign makes "grasping point" positive: the weights of that class's logit
        let s = m.meta.sign as f64;
        let (b, w): (f64, Vec<f64>) = (s * m.lr_theta[0], m.lr_theta[1..].iter().map(|v| s * v).collect());
        let mut grad = w.clone();
        let mut gb = 0.0;
        for (zi, &yi) in z.iter().zip(&y) {
            let p = 1.0 / (1.0 + (-(b + zi.iter().zip(&w).map(|(a, c)| a * c).sum::<f64>())).exp());
            let r = p - yi as f64;
            gb += r;
            grad.iter_mut().zip(zi).for_each(|(g, a)| *g += r * a);
        }
        // the stopping rule: under the tolerance per row, far below the gradient at zero weights
        let norm = (grad.iter().map(|g| g * g).sum::<f64>() + gb * gb).sqrt() / n as f64;
        assert!(norm < 2e-4, "gradient norm per row {norm} at the fitted weights");
        let acc = balanced_accuracy(&y, &m.scores(&x).unwrap().iter().map(|&v| (v > m.meta.threshold) as i32).collect::<Vec<_>>());
        assert!(acc > 0.75, "training accuracy {acc}");
    }

    #[test]
    fn a_classifier_routes_compact_footprints_to_its_compact_model() {
        let dir = std::env::temp_dir().join(format!("pincer_clf_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let fp = FeatureParams::default();
        let o = TrainOptions { lr_max_iterations: 200, ..TrainOptions::default() };
        let (x, y) = rows(40, 0.0);
        Model::train(Kind::Lr, &x, &y, &vec![0; 40], &fp, &o, false).unwrap().save(&dir).unwrap();
        let only = Classifier::load(&dir, Kind::Lr).unwrap();
        assert!(only.compact.is_none());
        assert!(only.for_footprint(true).meta.footprint.is_none(), "no compact model: the elongated one scores all");
        let (x2, y2) = rows(40, 5.0);
        let mut c = Model::train(Kind::Lr, &x2, &y2, &vec![0; 40], &fp, &o, false).unwrap();
        c.meta.footprint = Some("compact".into());
        c.save(&dir).unwrap();
        assert!(dir.join("lr_compact.json").is_file() && dir.join("lr.json").is_file());
        let both = Classifier::load(&dir, Kind::Lr).unwrap();
        assert_eq!(both.for_footprint(true).meta.footprint.as_deref(), Some("compact"));
        assert!(both.for_footprint(false).meta.footprint.is_none());
        assert_ne!(both.for_footprint(true).meta.mean[0], both.for_footprint(false).meta.mean[0]);
        // the elongated file is not a compact model and the compact file is not an elongated one
        assert!(Model::load_stem(&dir, Kind::Lr, true).is_ok() && Model::load_stem(&dir, Kind::Lr, false).is_ok());
        std::fs::copy(dir.join("lr.json"), dir.join("lr_compact.json")).unwrap();
        assert!(Classifier::load(&dir, Kind::Lr).is_err());
        // models of different feature parameters do not pair
        let mut c = Model::train(Kind::Lr, &x2, &y2, &vec![0; 40], &FeatureParams { samples: 200, ..fp.clone() }, &o, false).unwrap();
        c.meta.footprint = Some("compact".into());
        c.save(&dir).unwrap();
        assert!(Classifier::load(&dir, Kind::Lr).err().unwrap().to_string().contains("different feature parameters"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
