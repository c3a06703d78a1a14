//! Grasp points from shape context (issue 5): features ([`features`]), the two OpenCV classifiers
//! ([`model`]), the synthetic dataset's labelled patches ([`dataset`]) and the evaluation ([`eval`]).
//! No DDS here; the node (`src/main.rs`) is a thin shell over [`score_frame`].
pub mod dataset;
pub mod eval;
pub mod features;
pub mod logistic;
pub mod model;

pincer_common::node_config! {
    /// The grasp_point node's parameters (`config/grasp_point.yaml`).
    pub struct GraspPointConfig {
        /// lr.json, svm.json + svm.yml (pincer_grasp_point train writes them)
        model_dir: String = "config/grasp_point".into(),
        /// the classifier: svm or lr
        classifier: String = "svm".into(),
        /// candidates published per frame, best first
        top_k: u32 = 5,
        /// the grasp pixel is the mean of this many best candidates' pixels
        consensus_k: u32 = 5,
        /// period of the /diagnostics status, wall s
        diagnostics_period_s: f64 = 1.0,
        /// the camera's frame rate in sim time, Hz (config/scene.yaml): frames missed are counted against it
        camera_hz: f64 = pincer_common::scene::Scene::defaults().camera_hz,
    }
}

impl GraspPointConfig {
    /// Parameters fixed at start-up (where the models are, the node's rates); the classifier and the candidate
    /// counts may be set while the node runs and apply from the next frame.
    pub const READ_ONLY: [&'static str; 3] = ["model_dir", "diagnostics_period_s", "camera_hz"];
}

impl pincer_common::config::Validate for GraspPointConfig {
    fn validate(&self) -> Result<(), String> {
        model::Kind::parse(&self.classifier)?;
        if self.top_k < 1 || self.consensus_k < 1 {
            return Err(format!("top_k and consensus_k must be >= 1, got {} and {}", self.top_k, self.consensus_k));
        }
        pincer_common::config::positive(&[("diagnostics_period_s", self.diagnostics_period_s), ("camera_hz", self.camera_hz)])
    }
}

use features::{describe, Patch};
use model::{Classifier, ModelError};
use opencv::core::Mat;

/// One scored candidate: the patch's pixel and its score (larger is better; > the model's threshold is "yes").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub u: f64,
    pub v: f64,
    pub score: f32,
    pub patch: Patch,
}

/// A scored frame: its candidates best first, and whether the compact-footprint model scored it (its footprint
/// was compact and the classifier has one).
pub struct Scored {
    pub candidates: Vec<Candidate>,
    pub by_compact_model: bool,
}

/// Scores every patch of the object in `mask` with the model its footprint selects and returns the candidates
/// best first.
pub fn score_frame(clf: &Classifier, img: &Mat, mask: &Mat) -> Result<Scored, ModelError> {
    let (patches, feats, frame) = describe(img, mask, clf.features())?;
    let compact = frame.as_ref().is_some_and(features::is_compact);
    Ok(Scored { candidates: candidates(&patches, &clf.for_footprint(compact).scores(&feats)?), by_compact_model: compact && clf.compact.is_some() })
}

/// Patches with their scores as candidates, best first.
pub fn candidates(patches: &[Patch], scores: &[f32]) -> Vec<Candidate> {
    let mut c: Vec<Candidate> = patches.iter().zip(scores).map(|(p, &s)| Candidate { u: p.u, v: p.v, score: s, patch: *p }).collect();
    c.sort_by(|a, b| b.score.total_cmp(&a.score));
    c
}

/// The grasp pixel of a frame: the mean of the best `k` candidates' pixels (a consensus, robust to one stray
/// top patch), or the best candidate's own pixel when that mean falls off the object (`mask` zero there).
pub fn grasp_pixel(best_first: &[Candidate], mask: &Mat, k: usize) -> Option<(f64, f64)> {
    use opencv::prelude::*;
    let top = best_first.first()?;
    let n = k.max(1).min(best_first.len());
    let u = best_first[..n].iter().map(|c| c.u).sum::<f64>() / n as f64;
    let v = best_first[..n].iter().map(|c| c.v).sum::<f64>() / n as f64;
    let (x, y) = (u.round() as i32, v.round() as i32);
    let on = x >= 0 && y >= 0 && x < mask.cols() && y < mask.rows() && mask.at_2d::<u8>(y, x).map(|&m| m != 0).unwrap_or(false);
    Some(if on { (u, v) } else { (top.u, top.v) })
}
