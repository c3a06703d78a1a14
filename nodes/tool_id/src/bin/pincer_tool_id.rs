//! pincer_tool_id: train, evaluate and apply the hand-tool recogniser (issue 6).
use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use opencv::core::{self, Mat, Point, Rect, Scalar};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tool_id::model::{Model, Options};
use tool_id::{draw_region, grasp_region, preprocess, refine_mask, SIZES, TOOLS};

#[derive(Parser)]
#[command(
    about = "Hand-tool recognition (PCA + backprop MLP 200-100-7), size class and rule-based grasp region: train, evaluate, classify",
    after_help = "Write a dataset first: python -m pincer_sim.tool_dataset --out DIR (launch_scripts/tool_id_eval does all steps)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Train on the dataset's `train` split (the paper's angles 0, 90, 270, 360), save the model
    Train {
        #[arg(long)]
        data: PathBuf,
        #[arg(long, default_value = "out/tool_id/model")]
        out: PathBuf,
        /// stop here if the MLP has not converged (every training image right, mean squared error < 0.001)
        #[arg(long, default_value_t = Options::default().max_iterations)]
        max_iterations: usize,
        /// examples per weight update
        #[arg(long, default_value_t = Options::default().batch)]
        batch: usize,
        #[arg(long, default_value_t = Options::default().learning_rate)]
        learning_rate: f64,
        #[arg(long, default_value_t = Options::default().momentum)]
        momentum: f64,
        /// weight initialisation and example order
        #[arg(long, default_value_t = Options::default().seed)]
        seed: u64,
    },
    /// Recognition, grasp detection and size class per tool on every split; report.md, results.json, confusion.png, examples.png
    Evaluate {
        #[arg(long)]
        data: PathBuf,
        #[arg(long, default_value = "out/tool_id/model")]
        model: PathBuf,
        #[arg(long)]
        report: PathBuf,
    },
    /// The preprocessed 500x200 images of every split as images.u8 (row after row, one byte per pixel) plus labels.csv (for the scikit-learn bench)
    Export {
        #[arg(long)]
        data: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Classify one image: tool, scores, size class, grasp region
    Classify {
        image: PathBuf,
        #[arg(long, default_value = "out/tool_id/model")]
        model: PathBuf,
        #[arg(long)]
        annotate: Option<PathBuf>,
    },
}

#[derive(Clone, Debug, Deserialize)]
struct Rec {
    image: String,
    mask: String,
    tool: String,
    size: String,
    split: String,
}

struct Sample {
    rec: Rec,
    img: Mat,
    clean: Mat,
    frame: grasp_point::features::ObjectFrame,
    area: f64,
    truth: Mat,
    bgr: Mat,
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn load(dir: &Path, splits: &[&str], min_area: i32) -> Result<(Vec<Sample>, usize)> {
    let p = dir.join("manifest.jsonl");
    let text = std::fs::read_to_string(&p)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e} (write a dataset with `python -m pincer_sim.tool_dataset --out DIR`)", p.display()))?;
    let recs: Vec<Rec> = text.lines().filter(|l| !l.trim().is_empty()).map(serde_json::from_str).collect::<Result<_, _>>()?;
    let mut finder = contour::Finder::new(contour::Params::default())?;
    let (mut out, mut skipped) = (vec![], 0);
    let t0 = std::time::Instant::now();
    let recs: Vec<Rec> = recs.into_iter().filter(|r| splits.contains(&r.split.as_str())).collect();
    for (i, r) in recs.iter().enumerate() {
        let bgr = imgcodecs::imread(dir.join(&r.image), imgcodecs::IMREAD_COLOR)?;
        let truth = imgcodecs::imread(dir.join(&r.mask), imgcodecs::IMREAD_GRAYSCALE)?;
        if bgr.empty() || truth.empty() {
            bail!("cannot read {} or {}", r.image, r.mask);
        }
        match grasp_point::dataset::object_mask(&bgr, &mut finder)? {
            Ok((filled, obs)) => match preprocess(&bgr, &refine_mask(&bgr, &filled, obs.board_bgr, finder.params.diff_threshold)?, min_area)? {
                Some((img, clean, frame, area)) => out.push(Sample { rec: r.clone(), img, clean, frame, area, truth, bgr }),
                None => skipped += 1,
            },
            Err(_) => skipped += 1,
        }
        if (i + 1) % 100 == 0 || i + 1 == recs.len() {
            eprintln!("  preprocessed {}/{} images ({skipped} without a tool), {:.1} s", i + 1, recs.len(), t0.elapsed().as_secs_f64());
        }
    }
    Ok((out, skipped))
}

fn idx(list: &[&str], s: &str) -> Result<usize> {
    list.iter().position(|x| *x == s).ok_or_else(|| anyhow::anyhow!("unknown class '{s}'"))
}

/// Grasp detection: the grasp point lies on the tool's graspable part (within 1 px). The second
/// condition, no part of another object in the region, is not tested: every scene holds one tool.
fn grasp_ok(truth: &Mat, r: &tool_id::GraspRegion) -> Result<bool> {
    let (x, y) = (r.point.0.round() as i32, r.point.1.round() as i32);
    let mut on = false;
    for dy in -1..=1 {
        for dx in -1..=1 {
            let (u, v) = (x + dx, y + dy);
            if u >= 0 && v >= 0 && u < truth.cols() && v < truth.rows() && *truth.at_2d::<u8>(v, u)? == 255 {
                on = true;
            }
        }
    }
    Ok(on)
}

fn run(cli: Cli) -> Result<()> {
    core::set_num_threads(1).ok();
    let o = Options::default();
    match cli.cmd {
        Cmd::Train { data, out, max_iterations, batch, learning_rate, momentum, seed } => {
            let o = Options { max_iterations, batch, learning_rate, momentum, seed, ..o };
            anyhow::ensure!(
                batch > 0 && learning_rate > 0.0 && (0.0..1.0).contains(&momentum),
                "need --batch > 0, --learning-rate > 0, 0 <= --momentum < 1"
            );
            let (s, skipped) = load(&data, &["train"], o.min_area_px)?;
            if s.is_empty() {
                bail!("no training images in {}", data.display());
            }
            let tools: Vec<usize> = s.iter().map(|x| idx(&TOOLS, &x.rec.tool)).collect::<Result<_>>()?;
            let sizes: Vec<usize> = s.iter().map(|x| idx(&SIZES, &x.rec.size)).collect::<Result<_>>()?;
            eprintln!("train: {} images ({skipped} without a tool), PCA to {}, MLP {}-{}-7", s.len(), o.components, o.components, o.hidden);
            let imgs: Vec<Mat> = s.iter().map(|x| x.img.clone()).collect();
            let m = Model::train(&imgs, &tools, &sizes, &s.iter().map(|x| x.area).collect::<Vec<_>>(), &o, true)?;
            m.save(&out)?;
            eprintln!(
                "  trained in {:.1} s (PCA {:.1} s, MLP {:.1} s): {} PCA components, {} after {} iterations, training accuracy {:.1} % -> {}",
                m.meta.train_seconds,
                m.meta.pca_seconds,
                m.meta.mlp_seconds,
                m.meta.components,
                if m.meta.converged { "converged" } else { "stopped (iteration limit)" },
                m.meta.iterations,
                100.0 * m.meta.train_accuracy,
                out.display()
            );
            Ok(())
        }
        Cmd::Evaluate { data, model, report } => {
            let m = Model::load(&model)?;
            let (s, skipped) = load(&data, &["train", "test", "random"], m.meta.options.min_area_px)?;
            std::fs::create_dir_all(&report)?;
            // per split, per tool: [n, recognised, grasp ok, size ok]
            let mut tab: BTreeMap<(String, usize), [usize; 4]> = BTreeMap::new();
            let mut conf = [[0usize; 7]; 7];
            let mut examples: Vec<Mat> = vec![];
            let mut seen: BTreeMap<(usize, String), usize> = BTreeMap::new();
            for x in &s {
                let t = idx(&TOOLS, &x.rec.tool)?;
                let p = m.predict(&x.img, x.area)?;
                let r = grasp_region(TOOLS[p.tool], &x.clean, &x.frame, m.meta.options.half_band_px)?;
                let ok = grasp_ok(&x.truth, &r)?;
                let e = tab.entry((x.rec.split.clone(), t)).or_default();
                e[0] += 1;
                e[1] += (p.tool == t) as usize;
                e[2] += ok as usize;
                e[3] += (SIZES[p.size] == x.rec.size) as usize;
                if x.rec.split == "test" {
                    conf[t][p.tool] += 1;
                }
                let key = (t, x.rec.split.clone());
                if x.rec.split != "train" && !seen.contains_key(&key) {
                    seen.insert(key, 1);
                    let mut img = x.bgr.clone();
                    draw_region(&mut img, &r)?;
                    let bb = imgproc::bounding_rect(&x.clean)?;
                    let side = bb.width.max(bb.height) + 40;
                    let rc = Rect::new(
                        (bb.x + bb.width / 2 - side / 2).clamp(0, (img.cols() - side).max(0)),
                        (bb.y + bb.height / 2 - side / 2).clamp(0, (img.rows() - side).max(0)),
                        side.min(img.cols()),
                        side.min(img.rows()),
                    );
                    let mut tile = Mat::default();
                    imgproc::resize(&Mat::roi(&img, rc)?, &mut tile, core::Size::new(200, 200), 0.0, 0.0, imgproc::INTER_AREA)?;
                    imgproc::put_text(
                        &mut tile,
                        &format!("{} -> {} {}", x.rec.tool, TOOLS[p.tool], SIZES[p.size]),
                        Point::new(3, 13),
                        imgproc::FONT_HERSHEY_SIMPLEX,
                        0.38,
                        Scalar::all(255.0),
                        1,
                        imgproc::LINE_AA,
                        false,
                    )?;
                    imgproc::put_text(
                        &mut tile,
                        &format!("{} {}", x.rec.split, if ok { "grasp ok" } else { "grasp MISSED" }),
                        Point::new(3, 193),
                        imgproc::FONT_HERSHEY_SIMPLEX,
                        0.38,
                        Scalar::all(255.0),
                        1,
                        imgproc::LINE_AA,
                        false,
                    )?;
                    examples.push(tile);
                }
            }
            let pc = |a: usize, n: usize| format!("{:.1} %", 100.0 * a as f64 / n.max(1) as f64);
            let mut md =
                String::from("# Hand-tool recognition: evaluation\n\nWritten by `pincer_tool_id evaluate` (rerun: `launch_scripts/tool_id_eval`).\n");
            md += &format!(
                "Model: PCA to {} components, MLP {}-{}-7 (symmetric sigmoid, backprop), {} after {} iterations, {:.1} s; {} training images.\n\n",
                m.meta.components,
                m.meta.components,
                m.meta.options.hidden,
                if m.meta.converged { "converged" } else { "stopped at the iteration limit" },
                m.meta.iterations,
                m.meta.train_seconds,
                m.meta.train_images
            );
            let mut totals: BTreeMap<String, [usize; 4]> = BTreeMap::new();
            for split in ["train", "test", "random"] {
                md += &format!("## {split}\n\n| tool | images | recognition | grasp detection | size class |\n|---|---|---|---|---|\n");
                for t in 0..7 {
                    if let Some(e) = tab.get(&(split.to_string(), t)) {
                        md += &format!("| {} | {} | {} | {} | {} |\n", TOOLS[t], e[0], pc(e[1], e[0]), pc(e[2], e[0]), pc(e[3], e[0]));
                        let tt = totals.entry(split.to_string()).or_default();
                        for k in 0..4 {
                            tt[k] += e[k];
                        }
                    }
                }
                if let Some(tt) = totals.get(split) {
                    md += &format!("| **all** | {} | {} | {} | {} |\n\n", tt[0], pc(tt[1], tt[0]), pc(tt[2], tt[0]), pc(tt[3], tt[0]));
                }
            }
            md += "Paper: 100 % on training images, 88 % recognition and 89.5 % grasp detection on the unseen angles.\n\n";
            md += "## Confusion matrix (test split: the paper's unseen angles)\n\n| true \\ predicted | ";
            md += &TOOLS.join(" | ");
            md += " |\n|---|";
            md += &"---|".repeat(7);
            md += "\n";
            for t in 0..7 {
                md += &format!("| {} | {} |\n", TOOLS[t], conf[t].iter().map(|c| c.to_string()).collect::<Vec<_>>().join(" | "));
            }
            md += &format!("\nImages where no tool was found (left out): {skipped}.\n\n![confusion](confusion.png)\n\n![examples](examples.png)\n\nExamples: the red rectangle is the grasp region, the cross the grasp point.\n");
            std::fs::write(report.join("report.md"), &md)?;
            let json: BTreeMap<String, serde_json::Value> = tab
                .iter()
                .map(|((sp, t), e)| {
                    (format!("{sp}/{}", TOOLS[*t]), serde_json::json!({"images": e[0], "recognised": e[1], "grasp_ok": e[2], "size_ok": e[3]}))
                })
                .collect();
            std::fs::write(
                report.join("results.json"),
                serde_json::to_string_pretty(&serde_json::json!({"per_tool": json, "totals": totals, "confusion_test": conf,
                "iterations": m.meta.iterations, "train_seconds": m.meta.train_seconds, "skipped": skipped}))?
                    + "\n",
            )?;
            imgcodecs::imwrite(report.join("confusion.png"), &confusion_png(&conf)?, &core::Vector::new())?;
            let cols = 4;
            let rows = examples.len().div_ceil(cols).max(1) as i32;
            let mut grid = Mat::new_rows_cols_with_default(rows * 200, cols as i32 * 200, core::CV_8UC3, Scalar::all(0.0))?;
            for (i, t) in examples.iter().enumerate() {
                t.copy_to(&mut Mat::roi_mut(&mut grid, Rect::new((i % cols) as i32 * 200, (i / cols) as i32 * 200, 200, 200))?)?;
            }
            imgcodecs::imwrite(report.join("examples.png"), &grid, &core::Vector::new())?;
            println!("{md}");
            Ok(())
        }
        Cmd::Export { data, out } => {
            let (s, skipped) = load(&data, &["train", "test", "random"], o.min_area_px)?;
            std::fs::create_dir_all(&out)?;
            let mut csv = String::from("index,split,tool,size,area_px\n");
            let mut bytes = Vec::with_capacity(s.len() * (tool_id::OUT_W * tool_id::OUT_H) as usize);
            for (i, x) in s.iter().enumerate() {
                bytes.extend_from_slice(x.img.try_clone()?.data_bytes()?);
                csv += &format!("{i},{},{},{},{}\n", x.rec.split, x.rec.tool, x.rec.size, x.area);
            }
            std::fs::write(out.join("images.u8"), bytes)?;
            std::fs::write(out.join("labels.csv"), csv)?;
            eprintln!("wrote {} preprocessed images ({skipped} without a tool) to {}", s.len(), out.display());
            Ok(())
        }
        Cmd::Classify { image, model, annotate } => {
            let m = Model::load(&model)?;
            let bgr = imgcodecs::imread(&image, imgcodecs::IMREAD_COLOR)?;
            if bgr.empty() {
                bail!("cannot read image {}", image.display());
            }
            let mut finder = contour::Finder::new(contour::Params::default())?;
            let mask = match grasp_point::dataset::object_mask(&bgr, &mut finder)? {
                Ok((filled, obs)) => refine_mask(&bgr, &filled, obs.board_bgr, finder.params.diff_threshold)?,
                Err(s) => bail!("no tool to classify: {}", s.text()),
            };
            let Some((img, clean, frame, area)) = preprocess(&bgr, &mask, m.meta.options.min_area_px)? else {
                bail!("no tool left after the area opening")
            };
            let p = m.predict(&img, area)?;
            let r = grasp_region(TOOLS[p.tool], &clean, &frame, m.meta.options.half_band_px)?;
            println!(
                "tool: {} ({}), size: {} ({:.0} px)",
                TOOLS[p.tool],
                p.scores.iter().enumerate().map(|(i, s)| format!("{} {s:+.2}", TOOLS[i])).collect::<Vec<_>>().join(", "),
                SIZES[p.size],
                area
            );
            println!(
                "grasp point ({:.1}, {:.1}) by the {} rule; region {:?}",
                r.point.0,
                r.point.1,
                r.rule,
                r.corners.map(|c| ((c.0 * 10.0).round() / 10.0, (c.1 * 10.0).round() / 10.0))
            );
            if let Some(path) = annotate {
                let mut im = bgr.clone();
                draw_region(&mut im, &r)?;
                imgcodecs::imwrite(&path, &im, &core::Vector::new())?;
            }
            Ok(())
        }
    }
}

fn confusion_png(conf: &[[usize; 7]; 7]) -> opencv::Result<Mat> {
    let (cell, off) = (60, 150);
    let mut img = Mat::new_rows_cols_with_default(off + 7 * cell, off + 7 * cell, core::CV_8UC3, Scalar::all(255.0))?;
    for t in 0..7 {
        let n: usize = conf[t].iter().sum();
        for p in 0..7 {
            let f = conf[t][p] as f64 / n.max(1) as f64;
            let r = Rect::new(off + p as i32 * cell, off + t as i32 * cell, cell, cell);
            imgproc::rectangle(&mut img, r, Scalar::new(255.0 * (1.0 - f), 255.0 * (1.0 - f), 255.0, 0.0), -1, imgproc::LINE_8, 0)?;
            imgproc::rectangle(&mut img, r, Scalar::all(180.0), 1, imgproc::LINE_8, 0)?;
            imgproc::put_text(
                &mut img,
                &conf[t][p].to_string(),
                Point::new(r.x + 22, r.y + 36),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.5,
                Scalar::all(0.0),
                1,
                imgproc::LINE_AA,
                false,
            )?;
        }
        imgproc::put_text(
            &mut img,
            TOOLS[t],
            Point::new(4, off + t as i32 * cell + 36),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.42,
            Scalar::all(0.0),
            1,
            imgproc::LINE_AA,
            false,
        )?;
        imgproc::put_text(
            &mut img,
            &TOOLS[t][..TOOLS[t].len().min(8)],
            Point::new(off + t as i32 * cell + 2, off - 8),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.36,
            Scalar::all(0.0),
            1,
            imgproc::LINE_AA,
            false,
        )?;
    }
    imgproc::put_text(
        &mut img,
        "true (rows) vs predicted (columns), test angles",
        Point::new(4, 20),
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.5,
        Scalar::all(0.0),
        1,
        imgproc::LINE_AA,
        false,
    )?;
    Ok(img)
}
