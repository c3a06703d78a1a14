//! Scores of a classifier on labelled images: patch accuracy per object (plain and on a class-balanced set,
//! i.e. the mean of the two classes' recalls, the accuracy a balanced test set has in expectation) and
//! grasp-point success: the grasp pixel (the consensus of the best patches, what the node publishes) lies in the
//! true grasp region, and the same for the single top-scored patch's pixel.
use crate::dataset::ImageSamples;
use crate::features::Patch;
use crate::model::{balanced_of_counts, Classifier, ModelError};
use opencv::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, Default, Serialize)]
pub struct ObjectScore {
    pub split: String,
    pub object: String,
    pub images: usize,
    pub patches: usize,
    pub positives: usize,
    pub accuracy: f64,
    pub balanced_accuracy: f64,
    /// the grasp pixel (the consensus of the best `consensus_k` patches, as the node publishes it) in the region
    pub grasp_success: f64,
    pub grasp_hits: usize,
    /// the single top-scored patch's pixel in the region
    pub top1_success: f64,
    pub top1_hits: usize,
    /// images whose footprint was compact (scored by the compact-footprint model, when there is one)
    pub compact_images: usize,
}

/// The best patch of one image: index, its pixel (centroid of the patch's object pixels) and score.
pub fn best(patches: &[Patch], scores: &[f32]) -> Option<(usize, (f64, f64), f32)> {
    scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, &s)| (i, (patches[i].u, patches[i].v), s))
}

pub fn in_truth(img: &ImageSamples, px: (f64, f64)) -> bool {
    let (x, y) = (px.0.round() as i32, px.1.round() as i32);
    if x < 0 || y < 0 || x >= img.grasp.cols() || y >= img.grasp.rows() {
        return false;
    }
    img.grasp.at_2d::<u8>(y, x).map(|&v| v == 255).unwrap_or(false)
}

/// Per (split, object as `Record::shown_as` names it), each image scored by the model its footprint selects.
pub fn evaluate(clf: &Classifier, images: &[ImageSamples], consensus_k: usize) -> Result<Vec<ObjectScore>, ModelError> {
    let mut acc: BTreeMap<(String, String), (ObjectScore, [[usize; 2]; 2])> = BTreeMap::new();
    for img in images {
        let key = (img.rec.split.clone(), img.rec.shown_as());
        let e = acc
            .entry(key.clone())
            .or_insert_with(|| (ObjectScore { split: key.0.clone(), object: key.1.clone(), ..Default::default() }, [[0; 2]; 2]));
        let model = clf.for_footprint(img.compact);
        let scores = model.scores(&img.feats)?;
        e.0.images += 1;
        e.0.compact_images += img.compact as usize;
        for (s, &l) in scores.iter().zip(&img.labels) {
            let p = (*s > model.meta.threshold) as usize;
            e.1[l as usize][p] += 1;
        }
        if let Some((_, px, _)) = best(&img.patches, &scores) {
            if in_truth(img, px) {
                e.0.top1_hits += 1;
            }
        }
        if let Some(px) = crate::grasp_pixel(&crate::candidates(&img.patches, &scores), &img.object, consensus_k) {
            if in_truth(img, px) {
                e.0.grasp_hits += 1;
            }
        }
    }
    Ok(acc
        .into_values()
        .map(|(mut s, c)| {
            let (n0, n1) = (c[0][0] + c[0][1], c[1][0] + c[1][1]);
            s.patches = n0 + n1;
            s.positives = n1;
            s.accuracy = (c[0][0] + c[1][1]) as f64 / s.patches.max(1) as f64;
            s.balanced_accuracy = balanced_of_counts(&c);
            s.grasp_success = s.grasp_hits as f64 / s.images.max(1) as f64;
            s.top1_success = s.top1_hits as f64 / s.images.max(1) as f64;
            s
        })
        .collect())
}
