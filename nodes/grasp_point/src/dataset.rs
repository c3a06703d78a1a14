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
pub struct Record {
    pub index: u32,
    pub image: String,
    pub mask: String,
    pub object: String,
    pub split: String,
    pub seed: u64,
    /// the camera's height above the board, m
    pub height: f64,
    #[serde(default)]
    pub camera: Option<CameraRecord>,
    /// the URDF rendered (`martini_glass_upright`: the glass standing on its foot)
    #[serde(default)]
    pub urdf: Option<String>,
    /// the ground truth's grasp region: its rule ("band" or "disc") and parameters
    #[serde(default)]
    pub region: Option<Vec<serde_json::Value>>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CameraRecord {
    pub fx: f64,
}

impl Record {
    /// Whether the ground truth labelled this image by its compact-footprint rule (a disc), when the manifest says.
    pub fn disc_rule(&self) -> Option<bool> {
        self.region.as_ref()?.first()?.as_str().map(|r| r == "disc")
    }

    /// The object as the evaluation tables name it: `<object>_standing` for an object rendered standing up.
    pub fn shown_as(&self) -> String {
        match &self.urdf {
            Some(u) if u.ends_with("_upright") => format!("{}_standing", self.object),
            _ => self.object.clone(),
        }
    }
}

pub struct ImageSamples {
    pub rec: Record,
    pub patches: Vec<Patch>,
    pub feats: Vec<Feature>,
    pub labels: Vec<i32>,
    /// the share of each patch's object pixels that are grasp pixels (its label is 1 when this is at least 0.5)
    pub fractions: Vec<f32>,
    /// truth: 255 where the image shows the object's grasp region
    pub grasp: Mat,
    /// the object as the contour algorithm found it (non-zero)
    pub object: Mat,
    /// its footprint is compact (`features::is_compact`): the compact-footprint classifier scores it
    pub compact: bool,
}

pub fn load_manifest(dir: &Path) -> anyhow::Result<Vec<Record>> {
    let p = dir.join("manifest.jsonl");
    let text = std::fs::read_to_string(&p)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e} (write a dataset with `python -m pincer_sim.grasp_dataset --out DIR`)", p.display()))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .enumerate()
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

/// Per patch of `patches`: (grasp pixels, object pixels) among its object pixels, with `truth`. A patch is a
/// grasping point (label 1) when at least half of its object pixels are grasp pixels.
fn grasp_counts(patches: &[Patch], object: &Mat, truth: &Mat) -> opencv::Result<Vec<(u32, u32)>> {
    patches
        .iter()
        .map(|p| {
            let mut g = 0u32;
            for y in p.y..(p.y + PATCH_PX).min(object.rows()) {
                let (o, t) = (object.at_row::<u8>(y)?, truth.at_row::<u8>(y)?);
                for x in p.x..(p.x + PATCH_PX).min(object.cols()) {
                    if o[x as usize] != 0 && t[x as usize] == 255 {
                        g += 1;
                    }
                }
            }
            Ok((g, p.object_px))
        })
        .collect()
}

/// One image's labelled patches; `Ok(None)` when the contour node would not see an object in it.
pub fn image_samples(dir: &Path, rec: &Record, fp: &FeatureParams, finder: &mut Finder) -> anyhow::Result<Option<ImageSamples>> {
    let read = |name: &str, flags| -> anyhow::Result<Mat> {
        let p = dir.join(name);
        let m = imgcodecs::imread(&p, flags)?;
        if m.empty() {
            anyhow::bail!("cannot read image {}", p.display());
        }
        Ok(m)
    };
    let bgr = read(&rec.image, imgcodecs::IMREAD_COLOR)?;
    let truth = read(&rec.mask, imgcodecs::IMREAD_GRAYSCALE)?;
    if truth.size()? != bgr.size()? {
        anyhow::bail!("{}: mask size differs from the image", rec.mask);
    }
    let Ok((object, _)) = object_mask(&bgr, finder)? else { return Ok(None) };
    let (patches, feats, frame) = describe(&bgr, &object, fp)?;
    let compact = frame.as_ref().is_some_and(crate::features::is_compact);
    let counts = grasp_counts(&patches, &object, &truth)?;
    let labels = counts.iter().map(|&(g, n)| (2 * g >= n) as i32).collect();
    let fractions = counts.iter().map(|&(g, n)| if n == 0 { 0.0 } else { g as f32 / n as f32 }).collect();
    Ok(Some(ImageSamples { rec: rec.clone(), patches, feats, labels, fractions, grasp: truth, object, compact }))
}

/// All images of the given splits (progress on stderr every `progress` images, 0 = quiet).
pub fn load(dir: &Path, splits: &[&str], fp: &FeatureParams, progress: usize) -> anyhow::Result<(Vec<ImageSamples>, usize)> {
    let recs: Vec<Record> = load_manifest(dir)?.into_iter().filter(|r| splits.contains(&r.split.as_str())).collect();
    let mut finder = Finder::new(contour::Params::default())?;
    let (mut out, mut skipped) = (Vec::new(), 0);
    let t0 = std::time::Instant::now();
    for (i, r) in recs.iter().enumerate() {
        match image_samples(dir, r, fp, &mut finder)? {
            Some(s) => out.push(s),
            None => skipped += 1,
        }
        if progress > 0 && ((i + 1) % progress == 0 || i + 1 == recs.len()) {
            eprintln!("  features: {}/{} images ({} without an object), {:.1} s", i + 1, recs.len(), skipped, t0.elapsed().as_secs_f64());
        }
    }
    Ok((out, skipped))
}

/// The class-balanced training set of `balanced`.
pub struct Balanced {
    pub x: Vec<Feature>,
    pub y: Vec<i32>,
    /// each sample's group: the index of its object in `objects`, for leave-one-object-out cross-validation
    pub groups: Vec<usize>,
    /// the training objects' names, sorted
    pub objects: Vec<String>,
    /// each sample's source: (index into the images given, index of the patch in that image)
    pub refs: Vec<(usize, usize)>,
}

/// The training set: every patch of the images, the majority class subsampled over all patches (seeded; so
/// each object weighs by its number of patches), each class capped at `max_per_class` (0 = no cap).
pub fn balanced(images: &[&ImageSamples], seed: u64, max_per_class: usize) -> Balanced {
    let objects: Vec<String> = images.iter().map(|s| s.rec.object.clone()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    // (image, patch, object) of every grasping point and of every other patch
    let (mut pos, mut neg) = (vec![], vec![]);
    for (i, s) in images.iter().enumerate() {
        let g = objects.iter().position(|o| *o == s.rec.object).unwrap();
        for (k, &l) in s.labels.iter().enumerate() {
            if l == 1 {
                pos.push((i, k, g))
            } else {
                neg.push((i, k, g))
            }
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    pos.shuffle(&mut rng);
    neg.shuffle(&mut rng);
    let n = pos.len().min(neg.len()).min(if max_per_class > 0 { max_per_class } else { usize::MAX });
    let mut b = Balanced {
        x: Vec::with_capacity(2 * n),
        y: Vec::with_capacity(2 * n),
        groups: Vec::with_capacity(2 * n),
        objects,
        refs: Vec::with_capacity(2 * n),
    };
    for i in 0..n {
        for (&(im, k, g), l) in [(&pos[i], 1), (&neg[i], 0)] {
            b.x.push(images[im].feats[k]);
            b.y.push(l);
            b.groups.push(g);
            b.refs.push((im, k));
        }
    }
    b
}

/// The training rows of the two footprint models (model.rs, `Classifier`), each with the images its `refs`
/// index into. A training image goes to the model of the rule that labelled it (the manifest's region: band or
/// disc; by its mask's footprint when the manifest does not say), so each model learns one rule; at run time
/// the mask's footprint picks the model.
pub struct TrainSets<'a> {
    /// images labelled by the band rule: balanced as asked, grouped by object (leave-one-object-out)
    pub elongated: (Vec<&'a ImageSamples>, Balanced),
    /// images labelled by the disc rule, when there are at least `folds` of them: balanced over all, grouped into
    /// `folds` folds by image (round robin), since one training object has a compact footprint
    pub compact: Option<(Vec<&'a ImageSamples>, Balanced)>,
}

pub fn train_sets<'a>(images: &[&'a ImageSamples], seed: u64, max_per_class: usize, folds: usize) -> TrainSets<'a> {
    let (el, co): (Vec<&ImageSamples>, Vec<&ImageSamples>) = images.iter().copied().partition(|s| !s.rec.disc_rule().unwrap_or(s.compact));
    let elongated = balanced(&el, seed, max_per_class);
    let compact = (folds >= 2 && co.len() >= folds)
        .then(|| {
            let mut b = balanced(&co, seed, max_per_class);
            b.groups = b.refs.iter().map(|&(im, _)| im % folds).collect();
            (co, b)
        })
        .filter(|(_, b)| !b.y.is_empty());
    TrainSets { elongated: (el, elongated), compact }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(object: &str, labels: Vec<i32>) -> ImageSamples {
        let n = labels.len();
        ImageSamples {
            rec: Record {
                index: 0,
                image: String::new(),
                mask: String::new(),
                object: object.into(),
                split: "train".into(),
                seed: 0,
                height: 0.3,
                camera: None,
                urdf: None,
                region: None,
            },
            patches: vec![],
            feats: (0..n).map(|i| [i as f32; crate::features::FEATURE_LEN]).collect(),
            labels,
            fractions: vec![0.0; n],
            grasp: Mat::default(),
            object: Mat::default(),
            compact: false,
        }
    }

    #[test]
    fn balancing_over_all_and_the_cap() {
        // object a: 10 grasping points, 50 others; object b: 40 and 40
        let a = image("a", (0..60).map(|i| (i < 10) as i32).collect());
        let b = image("b", (0..80).map(|i| (i < 40) as i32).collect());
        let imgs = [&a, &b];
        let all = balanced(&imgs, 1, 0);
        assert_eq!(all.y.iter().filter(|&&l| l == 1).count(), 50);
        assert_eq!(all.y.len(), 100);
        // the cap is per class in all
        let capped = balanced(&imgs, 1, 30);
        assert_eq!(capped.y.len(), 60);
        assert_eq!(capped.y.iter().filter(|&&l| l == 1).count(), 30);
        // every row is the patch it refers to, with its label, in its object's group; the draw is seeded
        for bal in [&all, &capped] {
            for (((x, &y), &(im, k)), &g) in bal.x.iter().zip(&bal.y).zip(&bal.refs).zip(&bal.groups) {
                assert_eq!(x[0], imgs[im].feats[k][0]);
                assert_eq!(y, imgs[im].labels[k]);
                assert_eq!(bal.objects[g], imgs[im].rec.object);
            }
        }
        assert_eq!(balanced(&imgs, 1, 30).refs, capped.refs);
        assert_ne!(balanced(&imgs, 2, 30).refs, capped.refs);
    }

    #[test]
    fn each_rule_trains_its_own_model_and_compact_rows_fold_by_image() {
        let with = |object: &str, rule: Option<&str>, mask_compact: bool| {
            let mut s = image(object, (0..20).map(|i| (i < 8) as i32).collect());
            s.rec.region = rule.map(|r| vec![serde_json::json!(r)]);
            s.compact = mask_compact;
            s
        };
        // a standing glass whose mask came out elongated still trains the disc rule's model, a lying one the band's;
        // without a region in the manifest the mask decides
        let imgs: Vec<ImageSamples> = vec![
            with("pencil", Some("band"), false),
            with("glass", Some("band"), true),
            with("glass", Some("disc"), false),
            with("glass", Some("disc"), true),
            with("glass", Some("disc"), true),
            with("cup", None, true),
            with("pen", None, false),
        ];
        let refs: Vec<&ImageSamples> = imgs.iter().collect();
        let sets = train_sets(&refs, 1, 0, 2);
        let (el, _) = &sets.elongated;
        assert_eq!(
            el.iter().map(|s| (s.rec.object.as_str(), s.rec.disc_rule())).collect::<Vec<_>>(),
            [("pencil", Some(false)), ("glass", Some(false)), ("pen", None)]
        );
        let (co, b) = sets.compact.as_ref().expect("4 disc-rule images and 2 folds");
        assert_eq!(co.len(), 4);
        assert_eq!(b.y.len(), 2 * 4 * 8);
        for (&(im, _), &g) in b.refs.iter().zip(&b.groups) {
            assert_eq!(g, im % 2, "round robin over images");
        }
        // too few disc-rule images for the folds: no compact model
        assert!(train_sets(&refs, 1, 0, 5).compact.is_none());
        assert!(train_sets(&refs[..2], 1, 0, 2).compact.is_none());
    }

    #[test]
    fn a_standing_object_is_named_apart() {
        let mut s = image("martini_glass", vec![1, 0]);
        assert_eq!(s.rec.shown_as(), "martini_glass");
        s.rec.urdf = Some("martini_glass_upright".into());
        assert_eq!(s.rec.shown_as(), "martini_glass_standing");
    }
}
