//! The synthetic dataset written by `python -m pincer_sim.grasp_dataset`: images, truth masks, manifest; and
//! the labelled patches the classifiers learn from. The object's region comes from the contour node's own
//! algorithm (as on the live stream); labels come from the truth mask: a patch is a grasping point when at
//! least half of its object pixels lie in the object's grasp region.
use crate::features::{describe, mask_from_contour, Feature, FeatureParams, Patch, PATCH_PX};
use contour::{Finder, Status};
use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Record { pub index: u32, pub image: String, pub mask: String, pub object: String, pub split: String, pub seed: u64, pub height: f64 }

pub struct ImageSamples {
    pub rec: Record,
    pub patches: Vec<Patch>,
    pub feats: Vec<Feature>,
    pub labels: Vec<i32>,
    /// truth: 255 where the image shows the object's grasp region
    pub grasp: Mat,
    /// the object as the contour algorithm found it (non-zero)
    pub object: Mat,
}

pub fn load_manifest(dir: &Path) -> anyhow::Result<Vec<Record>> {
    let p = dir.join("manifest.jsonl");
    let text = std::fs::read_to_string(&p).map_err(|e| anyhow::anyhow!("cannot read {}: {e} (write a dataset with `python -m pincer_sim.grasp_dataset --out DIR`)", p.display()))?;
    text.lines().filter(|l| !l.trim().is_empty()).enumerate()
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| anyhow::anyhow!("{} line {}: {e}", p.display(), i + 1)))
        .collect()
}

/// The object's mask as the contour node finds it, or why there is none.
pub fn object_mask(bgr: &Mat, finder: &mut Finder) -> anyhow::Result<Result<(Mat, contour::Observation), Status>> {
    finder.reset_model();
    let obs = finder.observe(bgr)?;
    match obs.status() {
        Status::Ok | Status::TouchesEdge | Status::SeveralBlobs if obs.contour.len() >= 3 => {
            Ok(Ok((mask_from_contour(bgr.cols(), bgr.rows(), &obs.contour)?, obs)))
        }
        s => Ok(Err(s)),
    }
}

/// Labels of `patches`: 1 when at least half of the patch's object pixels are grasp pixels of `truth`.
pub fn labels(patches: &[Patch], object: &Mat, truth: &Mat) -> opencv::Result<Vec<i32>> {
    patches.iter().map(|p| {
        let mut g = 0u32;
        for y in p.y..(p.y + PATCH_PX).min(object.rows()) {
            let (o, t) = (object.at_row::<u8>(y)?, truth.at_row::<u8>(y)?);
            for x in p.x..(p.x + PATCH_PX).min(object.cols()) { if o[x as usize] != 0 && t[x as usize] == 255 { g += 1; } }
        }
        Ok((2 * g >= p.object_px) as i32)
    }).collect()
}

/// One image's labelled patches; `Ok(None)` when the contour node would not see an object in it.
pub fn image_samples(dir: &Path, rec: &Record, fp: &FeatureParams, finder: &mut Finder) -> anyhow::Result<Option<ImageSamples>> {
    let read = |name: &str, flags| -> anyhow::Result<Mat> {
        let p = dir.join(name);
        let m = imgcodecs::imread(&p, flags)?;
        if m.empty() { anyhow::bail!("cannot read image {}", p.display()); }
        Ok(m)
    };
    let bgr = read(&rec.image, imgcodecs::IMREAD_COLOR)?;
    let truth = read(&rec.mask, imgcodecs::IMREAD_GRAYSCALE)?;
    if truth.size()? != bgr.size()? { anyhow::bail!("{}: mask size differs from the image", rec.mask); }
    let Ok((object, _)) = object_mask(&bgr, finder)? else { return Ok(None) };
    let (patches, feats, _) = describe(&bgr, &object, fp)?;
    let labels = labels(&patches, &object, &truth)?;
    Ok(Some(ImageSamples { rec: rec.clone(), patches, feats, labels, grasp: truth, object }))
}

/// All images of the given splits (progress on stderr every `progress` images, 0 = quiet).
pub fn load(dir: &Path, splits: &[&str], fp: &FeatureParams, progress: usize) -> anyhow::Result<(Vec<ImageSamples>, usize)> {
    let recs: Vec<Record> = load_manifest(dir)?.into_iter().filter(|r| splits.contains(&r.split.as_str())).collect();
    let mut finder = Finder::new(contour::Params::default())?;
    let (mut out, mut skipped) = (Vec::new(), 0);
    let t0 = std::time::Instant::now();
    for (i, r) in recs.iter().enumerate() {
        match image_samples(dir, r, fp, &mut finder)? { Some(s) => out.push(s), None => skipped += 1 }
        if progress > 0 && ((i + 1) % progress == 0 || i + 1 == recs.len()) {
            eprintln!("  features: {}/{} images ({} without an object), {:.1} s", i + 1, recs.len(), skipped, t0.elapsed().as_secs_f64());
        }
    }
    Ok((out, skipped))
}

/// The training set: every patch of the images, the majority class subsampled (seeded) to the minority's
/// size, each class capped at `max_per_class` (0 = no cap). Also returns each sample's group: the index of its
/// object in `objects` (sorted names), for leave-one-object-out cross-validation.
pub fn balanced(images: &[&ImageSamples], seed: u64, max_per_class: usize) -> (Vec<Feature>, Vec<i32>, Vec<usize>, Vec<String>) {
    let objects: Vec<String> = images.iter().map(|s| s.rec.object.clone()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let mut pos: Vec<(&Feature, usize)> = vec![];
    let mut neg: Vec<(&Feature, usize)> = vec![];
    for s in images {
        let g = objects.iter().position(|o| *o == s.rec.object).unwrap();
        for (f, &l) in s.feats.iter().zip(&s.labels) { if l == 1 { pos.push((f, g)) } else { neg.push((f, g)) } }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut n = pos.len().min(neg.len());
    if max_per_class > 0 { n = n.min(max_per_class); }
    pos.shuffle(&mut rng);
    neg.shuffle(&mut rng);
    let (mut x, mut y, mut g) = (Vec::with_capacity(2 * n), Vec::with_capacity(2 * n), Vec::with_capacity(2 * n));
    for i in 0..n { x.push(*pos[i].0); y.push(1); g.push(pos[i].1); x.push(*neg[i].0); y.push(0); g.push(neg[i].1); }
    (x, y, g, objects)
}
