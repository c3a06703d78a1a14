//! pincer_grasp_point: train, evaluate and apply the grasp-point classifiers (issue 5).
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use grasp_point::dataset::{self, ImageSamples};
use grasp_point::eval::{best, evaluate, in_truth, ObjectScore};
use grasp_point::features::{FeatureParams, COMPACT_RATIO, FEATURE_LEN, PATCH_PX};
use grasp_point::model::{Classifier, Kind, Model, TrainOptions};
use opencv::core::{self, Mat, Point, Rect, Scalar};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    about = "Grasp-point classifiers (shape context + logistic regression / RBF-SVM): train, evaluate, export features, score an image",
    after_help = "Write a dataset first: python -m pincer_sim.grasp_dataset --out DIR (launch_scripts/grasp_point_eval does all steps)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Train LR and/or SVM on the dataset's `train` split (balanced, 5x5 grid search for the SVM), one pair on the band rule's images and, when there are disc-rule images, one for compact footprints; save the models
    Train {
        #[arg(long)]
        data: PathBuf,
        #[arg(long, default_value = "config/grasp_point")]
        out: PathBuf,
        /// lr, svm or both
        #[arg(long, default_value = "both")]
        kind: String,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// cap on training patches per class, in all (0 = all)
        #[arg(long, default_value_t = 3000)]
        max_per_class: usize,
        #[arg(long, default_value_t = 5)]
        folds: i32,
        /// smallest gamma of the 5-point grid (gamma_min * gamma_step^k, k = 0..4)
        #[arg(long)]
        gamma_min: Option<f64>,
        #[arg(long)]
        gamma_step: Option<f64>,
        /// smallest C of the 5-point grid (c_min * c_step^k)
        #[arg(long)]
        c_min: Option<f64>,
        #[arg(long)]
        c_step: Option<f64>,
    },
    /// Patch accuracy per object and grasp-point success on the `test` and `novel` splits; writes report.md, results.json, examples.png
    Evaluate {
        #[arg(long)]
        data: PathBuf,
        #[arg(long, default_value = "config/grasp_point")]
        models: PathBuf,
        #[arg(long)]
        report: PathBuf,
        /// the grasp pixel is the mean of this many best patches (the node's consensus_k)
        #[arg(long, default_value_t = 5)]
        consensus_k: usize,
    },
    /// Features and labels as CSV (for the scikit-learn benches): split,object,image,label,f0..f59,u,v,x,y,grasp_fraction,footprint,group,shown_as (u, v: the patch's pixel, the mean of its object pixels; x, y: its 10x10 cell's top-left corner; grasp_fraction: the share of its object pixels in the grasp region; footprint: elongated or compact, the model a training row trains (the rule that labelled it) or that scores another row (its mask's footprint); group: a training row's cross-validation group, the object's index for elongated rows and the fold for compact ones, -1 for others; shown_as: the object as the report names it)
    Export {
        #[arg(long)]
        data: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 3000)]
        max_per_class: usize,
        /// as for train: the compact-footprint rows' folds (their `group`)
        #[arg(long, default_value_t = 5)]
        folds: usize,
    },
    /// Best grasp pixel of one image (the object found as the contour node finds it, scored by the model its footprint selects)
    Score {
        image: PathBuf,
        #[arg(long, default_value = "config/grasp_point")]
        models: PathBuf,
        #[arg(long, default_value = "svm")]
        kind: String,
        #[arg(long, default_value_t = 5)]
        top: usize,
    },
}

fn report_trained(m: &Model, cv: &str, out: &Path) {
    eprintln!(
        "  {}{} trained in {:.2} s{} -> {}",
        m.meta.kind.name(),
        if m.meta.footprint.is_some() { " (compact)" } else { "" },
        m.meta.train_seconds,
        m.meta
            .c
            .map(|c| format!(
                " (C {c}, gamma {}, {cv} balanced accuracy {:.2} %)",
                m.meta.gamma.unwrap_or(0.0),
                100.0 * m.meta.cv_balanced_accuracy.unwrap_or(f64::NAN)
            ))
            .unwrap_or_default(),
        out.display()
    );
}

fn kinds(s: &str) -> Result<Vec<Kind>> {
    if s == "both" {
        return Ok(vec![Kind::Lr, Kind::Svm]);
    }
    Ok(vec![Kind::parse(s).map_err(anyhow::Error::msg)?])
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    opencv::core::set_num_threads(1).ok();
    match cli.cmd {
        Cmd::Train { data, out, kind, seed, max_per_class, folds, gamma_min, gamma_step, c_min, c_step } => {
            let fp = FeatureParams::default();
            let ks = kinds(&kind)?;
            let (images, skipped) = dataset::load(&data, &["train"], &fp, 50)?;
            if images.is_empty() {
                bail!("no training images in {}", data.display());
            }
            if folds < 2 {
                bail!("--folds must be >= 2, got {folds}");
            }
            let sets = dataset::train_sets(&images.iter().collect::<Vec<_>>(), seed, max_per_class, folds as usize);
            let (el, dataset::Balanced { x, y, groups, objects, .. }) = &sets.elongated;
            let all: usize = el.iter().map(|s| s.labels.len()).sum();
            let pos: usize = el.iter().map(|s| s.labels.iter().filter(|&&l| l == 1).count()).sum();
            let per: Vec<String> = objects.iter().enumerate().map(|(g, o)| format!("{o} {}", groups.iter().filter(|&&h| h == g).count())).collect();
            eprintln!("train: {} images ({skipped} without an object), {} labelled by the band rule: {all} patches, {pos} grasping points; balanced set {} patches: {}",
                      images.len(), el.len(), x.len(), per.join(", "));
            let d = TrainOptions::default();
            let opts = TrainOptions {
                folds,
                gamma_min: gamma_min.unwrap_or(d.gamma_min),
                gamma_step: gamma_step.unwrap_or(d.gamma_step),
                c_min: c_min.unwrap_or(d.c_min),
                c_step: c_step.unwrap_or(d.c_step),
                max_per_class,
                ..d
            };
            for (name, v) in [("gamma-min", opts.gamma_min), ("gamma-step", opts.gamma_step), ("c-min", opts.c_min), ("c-step", opts.c_step)] {
                if !(v > 0.0) || !v.is_finite() {
                    bail!("--{name} must be > 0, got {v}")
                }
            }
            match &sets.compact {
                Some((co, b)) => eprintln!(
                    "train: {} images labelled by the compact footprints' disc rule ({}): balanced set {} patches, {folds} folds by image",
                    co.len(),
                    b.objects.join(", "),
                    b.x.len()
                ),
                None => eprintln!(
                    "train: fewer than {folds} images labelled by the disc rule: no compact-footprint model (compact objects use the elongated one)"
                ),
            }
            for k in ks {
                eprintln!(
                    "train {}: {}",
                    k.name(),
                    if k == Kind::Svm {
                        format!("C in {:?}, gamma in {:?}, leave-one-object-out", opts.c_values(), opts.gamma_values())
                    } else {
                        format!("Newton's method, L2 weight {} (scikit-learn's C = {})", opts.lr_alpha, 1.0 / opts.lr_alpha)
                    }
                );
                let m = Model::train(k, x, y, groups, &fp, &opts, true)?;
                m.save(&out)?;
                report_trained(&m, "held-out-object", &out);
                let stem = Model::stem(k, true);
                match &sets.compact {
                    Some((_, b)) => {
                        eprintln!(
                            "train {} for compact footprints: {}",
                            k.name(),
                            if k == Kind::Svm { format!("the same grid, {folds} folds by image") } else { "as above".into() }
                        );
                        let mut m = Model::train(k, &b.x, &b.y, &b.groups, &fp, &opts, true)?;
                        m.meta.footprint = Some("compact".into());
                        m.save(&out)?;
                        report_trained(&m, "held-out-image", &out);
                    }
                    None if out.join(format!("{stem}.json")).is_file() => {
                        for ext in ["json", "yml"] {
                            let _ = std::fs::remove_file(out.join(format!("{stem}.{ext}")));
                        }
                        eprintln!("  removed the earlier {stem} model from {}", out.display());
                    }
                    None => {}
                }
            }
            Ok(())
        }
        Cmd::Evaluate { data, models, report, consensus_k } => {
            let lr = Classifier::load(&models, Kind::Lr)?;
            let svm = Classifier::load(&models, Kind::Svm)?;
            if lr.features() != svm.features() {
                bail!("{}: lr and svm were trained on different feature parameters", models.display());
            }
            let fp = svm.features().clone();
            let (images, skipped) = dataset::load(&data, &["test", "novel"], &fp, 50)?;
            if images.is_empty() {
                bail!("no test or novel images in {}", data.display());
            }
            let t_lr = evaluate(&lr, &images, consensus_k)?;
            let t_svm = evaluate(&svm, &images, consensus_k)?;
            let timing = score_timing(&svm, &data, &images)?;
            std::fs::create_dir_all(&report)?;
            let md = report_md(&t_lr, &t_svm, &lr, &svm, skipped, &timing, consensus_k);
            std::fs::write(report.join("report.md"), &md)?;
            std::fs::write(
                report.join("results.json"),
                serde_json::to_string_pretty(&serde_json::json!({
                "lr": t_lr, "svm": t_svm, "skipped_images": skipped, "score_ms": timing, "consensus_k": consensus_k,
                "lr_train_seconds": lr.elongated.meta.train_seconds, "svm_train_seconds": svm.elongated.meta.train_seconds,
                "svm_c": svm.elongated.meta.c, "svm_gamma": svm.elongated.meta.gamma,
                "compact": svm.compact.as_ref().map(|c| serde_json::json!({ "svm_c": c.meta.c, "svm_gamma": c.meta.gamma,
                    "svm_train_seconds": c.meta.train_seconds, "lr_train_seconds": lr.compact.as_ref().map(|l| l.meta.train_seconds),
                    "cv_balanced_accuracy": c.meta.cv_balanced_accuracy, "train_samples": c.meta.train_samples })) }))?
                    + "\n",
            )?;
            let ex = examples(&svm, &data, &images)?;
            imgcodecs::imwrite(report.join("examples.png"), &ex, &core::Vector::new())?;
            println!("{md}");
            eprintln!("wrote {}/report.md, results.json, examples.png", report.display());
            Ok(())
        }
        Cmd::Export { data, out, seed, max_per_class, folds } => {
            if folds < 2 {
                bail!("--folds must be >= 2, got {folds}");
            }
            let fp = FeatureParams::default();
            let (images, _) = dataset::load(&data, &["train", "test", "novel"], &fp, 50)?;
            let train: Vec<&ImageSamples> = images.iter().filter(|s| s.rec.split == "train").collect();
            let sets = dataset::train_sets(&train, seed, max_per_class, folds);
            let mut f = std::io::BufWriter::new(std::fs::File::create(&out).with_context(|| format!("create {}", out.display()))?);
            write!(f, "split,object,image,label")?;
            for j in 0..FEATURE_LEN {
                write!(f, ",f{j}")?;
            }
            writeln!(f, ",u,v,x,y,grasp_fraction,footprint,group,shown_as")?;
            // footprint: a training row's model (the rule that labelled it), another row's (its mask, as at run time)
            let row = |f: &mut std::io::BufWriter<std::fs::File>,
                       split: &str,
                       s: &ImageSamples,
                       k: usize,
                       group: i64,
                       compact: bool|
             -> std::io::Result<()> {
                let p = &s.patches[k];
                write!(f, "{split},{},{},{}", s.rec.object, s.rec.index, s.labels[k])?;
                for v in &s.feats[k] {
                    write!(f, ",{v}")?;
                }
                writeln!(
                    f,
                    ",{:.2},{:.2},{},{},{:.4},{},{group},{}",
                    p.u,
                    p.v,
                    p.x,
                    p.y,
                    s.fractions[k],
                    if compact { "compact" } else { "elongated" },
                    s.rec.shown_as()
                )
            };
            let mut n = 0;
            for ((imgs, b), compact) in [(&sets.elongated, false)].into_iter().chain(sets.compact.as_ref().map(|c| (c, true))) {
                for (&(im, k), &g) in b.refs.iter().zip(&b.groups) {
                    row(&mut f, "balanced_train", imgs[im], k, g as i64, compact)?;
                }
                n += b.refs.len();
            }
            for s in images.iter().filter(|s| s.rec.split != "train") {
                for k in 0..s.patches.len() {
                    row(&mut f, &s.rec.split, s, k, -1, s.compact)?;
                }
            }
            eprintln!(
                "wrote {} ({n} balanced training rows, {} of them compact footprints)",
                out.display(),
                sets.compact.as_ref().map_or(0, |c| c.1.refs.len())
            );
            Ok(())
        }
        Cmd::Score { image, models, kind, top } => {
            let m = Classifier::load(&models, Kind::parse(&kind).map_err(anyhow::Error::msg)?)?;
            let bgr = imgcodecs::imread(&image, imgcodecs::IMREAD_COLOR)?;
            if bgr.empty() {
                bail!("cannot read image {}", image.display());
            }
            let mut finder = contour::Finder::new(contour::Params::default())?;
            let (mask, obs) = match dataset::object_mask(&bgr, &mut finder)? {
                Ok(x) => x,
                Err(s) => bail!("no object to score: {}", s.text()),
            };
            let scored = grasp_point::score_frame(&m, &bgr, &mask)?;
            let c = scored.candidates;
            println!(
                "object: status {}, centroid ({:.1}, {:.1}), {} patches scored by {}{}",
                obs.status().name(),
                obs.centroid.0,
                obs.centroid.1,
                c.len(),
                kind,
                if scored.by_compact_model { " (compact footprint model)" } else { "" }
            );
            if let Some(g) = grasp_point::grasp_pixel(&c, &mask, 5) {
                println!("grasp pixel (mean of the 5 best): ({:.1}, {:.1})", g.0, g.1);
            }
            for (i, x) in c.iter().take(top).enumerate() {
                println!("{:2}. pixel ({:.1}, {:.1}) score {:+.3}", i + 1, x.u, x.v, x.score);
            }
            Ok(())
        }
    }
}

/// Per-frame scoring time (features + SVM over the object's bounding box, 640x400), median and p95 in ms.
fn score_timing(m: &Classifier, data: &Path, images: &[ImageSamples]) -> Result<serde_json::Value> {
    let mut t = vec![];
    for s in images.iter().take(60) {
        let bgr = imgcodecs::imread(data.join(&s.rec.image), imgcodecs::IMREAD_COLOR)?;
        for _ in 0..3 {
            let t0 = std::time::Instant::now();
            let c = grasp_point::score_frame(m, &bgr, &s.object)?;
            t.push(t0.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(c);
        }
    }
    t.sort_by(f64::total_cmp);
    let q = |p: f64| if t.is_empty() { f64::NAN } else { t[((t.len() - 1) as f64 * p).round() as usize] };
    Ok(serde_json::json!({ "median": q(0.5), "p95": q(0.95), "frames": t.len() }))
}

const BAXTER_LR: [(&str, f64); 5] =
    [("martini_glass", 77.34), ("eraser", 58.08), ("thick_pencil", 79.58), ("screwdriver", 76.84), ("cylinder", 77.42)];

fn report_md(
    lr: &[ObjectScore],
    svm: &[ObjectScore],
    clr: &Classifier,
    csvm: &Classifier,
    skipped: usize,
    timing: &serde_json::Value,
    k: usize,
) -> String {
    let (mlr, msvm) = (&clr.elongated, &csvm.elongated);
    let pc = |x: f64| if x.is_nan() { "-".to_string() } else { format!("{:.2} %", 100.0 * x) };
    let mut s = String::new();
    s += "# Grasp-point classification: evaluation\n\n";
    s += "Written by `pincer_grasp_point evaluate` (rerun: `launch_scripts/grasp_point_eval`). Patch accuracy on a class-balanced\n";
    s += "test set (the mean of the two classes' recalls), as the Baxter project balanced its data; plain accuracy over all\n";
    s += "patches in brackets. Grasp-point success: the share of images whose grasp pixel lies in the true grasp region; the grasp\n";
    s += &format!("pixel is the mean of the {k} best patches' pixels (the node's consensus), in brackets the single top-scored patch's pixel.\n\n");
    for (title, split) in
        [("Table I: held-out synthetic images of the training objects", "test"), ("Table II: objects never used in training", "novel")]
    {
        s += &format!("## {title}\n\n| object | images | patches (grasp) | LR accuracy | SVM accuracy | LR grasp-point success (top patch) | SVM grasp-point success (top patch) | Baxter project LR |\n|---|---|---|---|---|---|---|---|\n");
        for (a, b) in lr.iter().zip(svm).filter(|(a, _)| a.split == split) {
            let baxter = BAXTER_LR.iter().find(|(o, _)| *o == a.object).map(|(_, v)| format!("{v:.2} %")).unwrap_or("-".into());
            s += &format!(
                "| {} | {} | {} ({}) | {} ({}) | {} ({}) | {} ({}) | {} ({}) | {} |\n",
                a.object,
                a.images,
                a.patches,
                a.positives,
                pc(a.balanced_accuracy),
                pc(a.accuracy),
                pc(b.balanced_accuracy),
                pc(b.accuracy),
                pc(a.grasp_success),
                pc(a.top1_success),
                pc(b.grasp_success),
                pc(b.top1_success),
                baxter
            );
        }
        s += "\n";
    }
    s += &format!("Training: {} balanced patches; LR {:.2} s; SVM {:.2} s for the 5x5 grid search (C {:?}, gamma {:?}, leave-one-object-out) and the final fit, chosen C = {}, gamma = {} (held-out-object balanced accuracy {:.2} %).\n",
        msvm.meta.train_samples, mlr.meta.train_seconds, msvm.meta.train_seconds, msvm.meta.options.c_values(), msvm.meta.options.gamma_values(),
        msvm.meta.c.unwrap_or(f64::NAN), msvm.meta.gamma.unwrap_or(f64::NAN), 100.0 * msvm.meta.cv_balanced_accuracy.unwrap_or(f64::NAN));
    match (&csvm.compact, &clr.compact) {
        (Some(c), l) => {
            s += &format!("Compact footprints (mask extents within {COMPACT_RATIO}, the ground truth's own threshold between its band and disc rules) are scored by the compact-footprint models, trained on the training images the ground truth labelled by its disc rule: {} balanced patches; LR {}; SVM {:.2} s for the same grid with {} folds by image, chosen C = {}, gamma = {} (held-out-image balanced accuracy {:.2} %).\n",
                c.meta.train_samples, l.as_ref().map_or("none (the elongated LR scores them)".to_string(), |l| format!("{:.2} s", l.meta.train_seconds)), c.meta.train_seconds, c.meta.options.folds,
                c.meta.c.unwrap_or(f64::NAN), c.meta.gamma.unwrap_or(f64::NAN), 100.0 * c.meta.cv_balanced_accuracy.unwrap_or(f64::NAN));
            let routed: Vec<String> = svm.iter().map(|o| format!("{} {}/{}", o.object, o.compact_images, o.images)).collect();
            s += &format!("Images scored as compact, per object: {}.\n", routed.join(", "));
        }
        (None, _) => s += "No compact-footprint model (no compact training images): every object is scored by the models above.\n",
    }
    s += &format!("Images where the contour algorithm found no object (left out): {skipped}.\n");
    s += &format!(
        "Scoring time per 640x400 frame (features + SVM over the object's box, one thread): median {:.2} ms, p95 {:.2} ms over {} runs.\n",
        timing["median"].as_f64().unwrap_or(f64::NAN),
        timing["p95"].as_f64().unwrap_or(f64::NAN),
        timing["frames"]
    );
    s += "\n![examples](examples.png)\n\nExamples (SVM): the true grasp region tinted green, patches shaded by score (blue low, red high), the top patch boxed, the grasp pixel crossed (green: inside the region, red: outside).\n";
    s
}

/// Up to two examples per (split, object): crops with the truth region, patch scores and the top patch.
fn examples(clf: &Classifier, data: &Path, images: &[ImageSamples]) -> Result<Mat> {
    let mut tiles: Vec<Mat> = vec![];
    let mut seen: std::collections::BTreeMap<(String, String), usize> = Default::default();
    const T: i32 = 220;
    for s in images {
        let n = seen.entry((s.rec.split.clone(), s.rec.shown_as())).or_default();
        if *n >= 2 {
            continue;
        }
        *n += 1;
        let m = clf.for_footprint(s.compact);
        let mut img = imgcodecs::imread(data.join(&s.rec.image), imgcodecs::IMREAD_COLOR)?;
        let scores = m.scores(&s.feats)?;
        let (lo, hi) = scores.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        for y in 0..img.rows() {
            let g = s.grasp.at_row::<u8>(y)?.to_vec();
            let row = img.at_row_mut::<core::Vec3b>(y)?;
            for (x, px) in row.iter_mut().enumerate() {
                if g[x] == 255 {
                    px[1] = px[1].saturating_add(90);
                }
            }
        }
        for (p, &sc) in s.patches.iter().zip(&scores) {
            let t = ((sc - lo) / (hi - lo).max(1e-6)) as f64;
            imgproc::rectangle(
                &mut img,
                Rect::new(p.x, p.y, PATCH_PX, PATCH_PX),
                Scalar::new(255.0 * (1.0 - t), 0.0, 255.0 * t, 0.0),
                1,
                imgproc::LINE_8,
                0,
            )?;
        }
        let mut bb = Rect::new(0, 0, 0, 0);
        if let Some((i, px, _)) = best(&s.patches, &scores) {
            let p = &s.patches[i];
            let ok = in_truth(s, px);
            imgproc::rectangle(
                &mut img,
                Rect::new(p.x - 2, p.y - 2, PATCH_PX + 4, PATCH_PX + 4),
                if ok { Scalar::new(0.0, 255.0, 0.0, 0.0) } else { Scalar::new(0.0, 0.0, 255.0, 0.0) },
                1,
                imgproc::LINE_8,
                0,
            )?;
        }
        if let Some(px) = grasp_point::grasp_pixel(&grasp_point::candidates(&s.patches, &scores), &s.object, 5) {
            let col = if in_truth(s, px) { Scalar::new(0.0, 255.0, 0.0, 0.0) } else { Scalar::new(0.0, 0.0, 255.0, 0.0) };
            imgproc::draw_marker(&mut img, Point::new(px.0.round() as i32, px.1.round() as i32), col, imgproc::MARKER_CROSS, 14, 2, imgproc::LINE_8)?;
        }
        for p in &s.patches {
            bb = if bb.width == 0 { Rect::new(p.x, p.y, PATCH_PX, PATCH_PX) } else { bb | Rect::new(p.x, p.y, PATCH_PX, PATCH_PX) };
        }
        let side = bb.width.max(bb.height) + 30;
        let cx = bb.x + bb.width / 2;
        let cy = bb.y + bb.height / 2;
        let r = Rect::new(
            (cx - side / 2).clamp(0, (img.cols() - side).max(0)),
            (cy - side / 2).clamp(0, (img.rows() - side).max(0)),
            side.min(img.cols()),
            side.min(img.rows()),
        );
        let crop = Mat::roi(&img, r)?.try_clone()?;
        let mut tile = Mat::default();
        imgproc::resize(&crop, &mut tile, core::Size::new(T, T), 0.0, 0.0, imgproc::INTER_AREA)?;
        imgproc::put_text(
            &mut tile,
            &format!("{} ({})", s.rec.shown_as(), s.rec.split),
            Point::new(4, 14),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.42,
            Scalar::all(255.0),
            1,
            imgproc::LINE_AA,
            false,
        )?;
        tiles.push(tile);
    }
    let cols = 4;
    let rows = (tiles.len() as i32 + cols - 1) / cols;
    let mut out = Mat::new_rows_cols_with_default(rows.max(1) * T, cols * T, core::CV_8UC3, Scalar::all(0.0))?;
    for (i, t) in tiles.iter().enumerate() {
        let (r, c) = (i as i32 / cols, i as i32 % cols);
        let mut dst = Mat::roi_mut(&mut out, Rect::new(c * T, r * T, T, T))?;
        t.copy_to(&mut dst)?;
    }
    Ok(out)
}
