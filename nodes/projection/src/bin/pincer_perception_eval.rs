//! pincer_perception_eval: runs contour, ArUco pose and projection on a perception dataset written by
//! `python -m pincer_sim.perception_dataset` and compares every output with the simulator's truth.
//! Writes report.json (per scene and summary) and report.md; prints the summary.
use anyhow::{bail, Context, Result};
use clap::Parser;
use nalgebra::Vector3;
use pincer_common::image::Pinhole;
use pincer_common::kinematics::Robot;
use projection::parallax::{outline_height, Axis};
use projection::{grasp, grasp_plane, half_turn_error, DepthSource};
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap};
use std::io::BufRead;
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "Perception accuracy against simulator ground truth (contour, ArUco, projection) on a dataset directory")]
struct Cli {
    /// dataset directory with manifest.jsonl and the PNGs
    #[arg(long)]
    dataset: PathBuf,
    /// report directory (default: the dataset directory)
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long, default_value = "urdf/baxter_right_arm.urdf")]
    urdf: PathBuf,
    /// parameter files of the nodes (the same settings the graph uses)
    #[arg(long, default_value = "config/contour.yaml")]
    contour_params: PathBuf,
    #[arg(long, default_value = "config/aruco_pose.yaml")]
    aruco_params: PathBuf,
    #[arg(long, default_value = "config/projection.yaml")]
    projection_params: PathBuf,
}

fn stats(v: &[f64]) -> Value {
    if v.is_empty() {
        return json!({"n": 0});
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |p: f64| s[((p * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)];
    json!({"n": s.len(), "median": q(0.5), "p95": q(0.95), "max": s[s.len() - 1], "mean": s.iter().sum::<f64>() / s.len() as f64})
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let out_dir = cli.out.clone().unwrap_or_else(|| cli.dataset.clone());
    std::fs::create_dir_all(&out_dir)?;
    let load = |defaults: Vec<(&str, ros2_client::ParameterValue)>, file: &PathBuf, node: &str| -> Result<pincer_common::params::Params> {
        let mut p = pincer_common::params::Params::new(&defaults);
        if file.exists() {
            p.load_file_known(file, node)?;
        }
        Ok(p)
    };
    let cp = contour::Params::from_ros(&load(contour::Params::defaults(), &cli.contour_params, "contour")?)?;
    let ap = aruco_pose::ArucoConfig::from_params(&load(aruco_pose::ArucoConfig::defaults(), &cli.aruco_params, "aruco_pose")?)?;
    let pp = projection::ProjectionConfig::from_params(&load(projection::ProjectionConfig::defaults(), &cli.projection_params, "projection")?)?;
    let (dict, side) = (ap.dictionary.clone(), ap.marker_side);
    let (board_z, grasp_h) = (pp.board_plane_z, pp.grasp_height);
    let (marker_min_px, max_height) = (pp.marker_min_side_px, pp.max_object_height);
    let detector = aruco_pose::Detector::new(&dict)?;
    let robot = Robot::from_file(&cli.urdf)?;
    let manifest =
        std::fs::File::open(cli.dataset.join("manifest.jsonl")).with_context(|| format!("open {}/manifest.jsonl", cli.dataset.display()))?;
    let mut rows = vec![];
    let mut m: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    let mut per_object: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let (mut specials_ok, mut specials) = (0, 0);
    let mut status_fail = vec![];
    for (ln, line) in std::io::BufReader::new(manifest).lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let s: Value = serde_json::from_str(&line).with_context(|| format!("manifest line {}", ln + 1))?;
        let img_path = cli.dataset.join(s["image"].as_str().unwrap_or_default());
        let img = opencv::imgcodecs::imread(img_path.to_str().unwrap_or_default(), opencv::imgcodecs::IMREAD_COLOR)?;
        if opencv::prelude::MatTraitConst::empty(&img) {
            bail!("cannot read {}", img_path.display());
        }
        let c = &s["camera"];
        let k = Pinhole {
            fx: c["fx"].as_f64().unwrap(),
            fy: c["fy"].as_f64().unwrap(),
            cx: c["cx"].as_f64().unwrap(),
            cy: c["cy"].as_f64().unwrap(),
            width: c["width"].as_u64().unwrap() as u32,
            height: c["height"].as_u64().unwrap() as u32,
        };
        let q: HashMap<String, f64> = serde_json::from_value(s["joints"].clone())?;
        let cam = robot.link_pose("right_hand_camera_optical", &q)?;
        let recorded: Vec<f64> = serde_json::from_value(s["camera_position_base"].clone())?;
        let fk_err = (cam.translation.vector - Vector3::new(recorded[0], recorded[1], recorded[2])).norm();
        let mut finder = contour::Finder::new(cp.clone())?;
        let obs = finder.observe(&img)?;
        let markers = detector.detect(&img)?;
        let marker = markers.first().map(|d| aruco_pose::estimate_pose(d, side, &k).map(|p| (p, d.corners))).transpose()?;
        let kind = s["kind"].as_str().unwrap_or("regular");
        let expect = s["expect_status"].as_str().unwrap_or("ok");
        let got = obs.status().name();
        let mut row = json!({"index": s["index"], "object": s["object"], "kind": kind, "status": got, "expect_status": expect,
                             "blob_count": obs.blob_count, "fk_vs_sim_mm": fk_err * 1e3, "markers_found": markers.len(),
                             "touches_board_edge": obs.touches_board_edge, "touches_image_border": obs.touches_image_border});
        if kind != "regular" {
            specials += 1;
            if got == expect {
                specials_ok += 1
            } else {
                status_fail.push(format!("{kind}: {got} (expected {expect})"))
            }
        } else if got != expect {
            status_fail.push(format!("scene {}: {got} (expected {expect})", s["index"]));
        }
        let truth = &s["truth"];
        if obs.status.is_some_and(|st| matches!(st, contour::Status::Ok | contour::Status::SeveralBlobs)) && !truth.is_null() {
            if let Some(t) = truth["centroid_px"].as_array() {
                let e = (obs.centroid.0 - t[0].as_f64().unwrap()).hypot(obs.centroid.1 - t[1].as_f64().unwrap());
                row["centroid_error_px"] = json!(e);
                if kind == "regular" || kind.starts_with("light") {
                    m.entry("centroid_error_px").or_default().push(e);
                    per_object.entry(s["object"].as_str().unwrap_or("").to_string()).or_default().push(e);
                }
            }
            // the same centroid against the top face's centre projected (differs by parallax for tall objects)
            if let (Some(t), "regular") = (truth["centroid_top_px"].as_array(), kind) {
                let e = (obs.centroid.0 - t[0].as_f64().unwrap()).hypot(obs.centroid.1 - t[1].as_f64().unwrap());
                row["centroid_vs_top_centre_px"] = json!(e);
                m.entry("centroid_vs_top_centre_px").or_default().push(e);
            }
            // marker: distance and normal
            let tm = &truth["marker"];
            let mut plane = (board_z + grasp_h, DepthSource::Board);
            if let (Some((mp, corners)), false) = (&marker, tm.is_null()) {
                let dist = tm["distance"].as_f64().unwrap();
                let n: Vec<f64> = serde_json::from_value(tm["normal_optical"].clone())?;
                let de = (mp.position.norm() - dist).abs() * 1e3;
                let ne = mp.normal().angle(&Vector3::new(n[0], n[1], n[2])).to_degrees();
                row["marker_distance_error_mm"] = json!(de);
                row["marker_normal_error_deg"] = json!(ne);
                row["marker_id_ok"] = json!(mp.id as i64 == s["marker_id"].as_i64().unwrap_or(-2));
                m.entry("marker_distance_error_mm").or_default().push(de);
                m.entry("marker_normal_error_deg").or_default().push(ne);
                if let Some(z) = projection::marker_plane_z(&cam, &mp.position, corners, board_z, marker_min_px, max_height) {
                    plane = (z, DepthSource::Marker);
                }
            } else if !tm.is_null() {
                row["marker_missed"] = json!(true);
                m.entry("marker_missed").or_default().push(1.0);
            }
            // the object's height from the scene's second, sideways view (as grasp_exec measures it at check_reach)
            let mut height = None;
            // the view along the axis grasp_exec would move (Axis::across)
            let axis = Axis::across(obs.rect.angle, obs.rect.long, obs.rect.short);
            let axis_key = if axis == Axis::U { "u" } else { "v" };
            if let (Some(v), "regular") = (s.get("parallax_views").and_then(|p| p.get(axis_key)).filter(|v| !v.is_null()), kind) {
                let img2 = opencv::imgcodecs::imread(
                    cli.dataset.join(v["image"].as_str().unwrap_or_default()).to_str().unwrap_or_default(),
                    opencv::imgcodecs::IMREAD_COLOR,
                )?;
                let q2: HashMap<String, f64> = serde_json::from_value(v["joints"].clone())?;
                let cam2 = robot.link_pose("right_hand_camera_optical", &q2)?;
                let obs2 = contour::Finder::new(cp.clone())?.observe(&img2)?;
                let ok = |o: &contour::Observation| o.status() == contour::Status::Ok;
                if ok(&obs) && ok(&obs2) {
                    let pts = |o: &contour::Observation| o.contour.iter().map(|p| (p.0 as f64, p.1 as f64)).collect::<Vec<_>>();
                    height = outline_height(&k, &cam, &pts(&obs), &cam2, &pts(&obs2), axis, board_z, max_height).1;
                }
                row["height_parallax_mm"] = json!(height.map(|h| h.0 * 1e3));
                row["height_sigma_mm"] = json!(height.map(|h| h.1 * 1e3));
                m.entry("height_measured").or_default().push(if height.is_some() { 1.0 } else { 0.0 });
                if let (Some((h, _)), Some(t)) = (height, truth["height"].as_f64()) {
                    row["height_error_mm"] = json!((h - t).abs() * 1e3);
                    m.entry("height_error_mm").or_default().push((h - t).abs() * 1e3);
                }
            }
            // without a marker: the grasp on the board plane and on the plane of the parallax height (the board's
            // when unmeasured, as in the graph), against the footprint centre
            if kind == "regular" && tm.is_null() {
                let tp: Vec<f64> = serde_json::from_value(truth["centroid_mid_base"].clone())?;
                for (key, h) in [("grasp_xy_error_mm_no_marker_board", None), ("grasp_xy_error_mm_no_marker_parallax", height.map(|h| h.0))] {
                    let (z, src) = grasp_plane(None, h, board_z, grasp_h);
                    let g = grasp(&k, &cam, obs.centroid, &obs.rect, z, src)?;
                    let e = (g.pose.translation.vector.xy() - Vector3::new(tp[0], tp[1], tp[2]).xy()).norm() * 1e3;
                    row[key] = json!(e);
                    m.entry(key).or_default().push(e);
                }
            }
            let g = grasp(&k, &cam, obs.centroid, &obs.rect, plane.0, plane.1)?;
            let key = if plane.1 == DepthSource::Marker { "centroid_top_base" } else { "centroid_mid_base" };
            let tp: Vec<f64> = serde_json::from_value(truth[key].clone())?;
            let d = g.pose.translation.vector - Vector3::new(tp[0], tp[1], tp[2]);
            row["grasp_depth_source"] = json!(plane.1.name());
            row["grasp_xy_error_mm"] = json!(d.xy().norm() * 1e3);
            row["grasp_3d_error_mm"] = json!(d.norm() * 1e3);
            if kind == "regular" {
                m.entry("grasp_xy_error_mm").or_default().push(d.xy().norm() * 1e3);
                if plane.1 == DepthSource::Marker {
                    m.entry("grasp_3d_error_mm_marker").or_default().push(d.norm() * 1e3);
                }
            }
            if truth["elongated"].as_bool() == Some(true) {
                let ye = half_turn_error(g.yaw, truth["yaw"].as_f64().unwrap()).to_degrees();
                row["yaw_error_deg"] = json!(ye);
                if kind == "regular" {
                    m.entry("yaw_error_deg").or_default().push(ye);
                }
            }
        }
        rows.push(row);
    }
    let regular = rows.iter().filter(|r| r["kind"] == "regular").count();
    let mut summary = serde_json::Map::new();
    for (k, v) in &m {
        summary.insert(k.to_string(), stats(v));
    }
    let objects: serde_json::Map<String, Value> = per_object.iter().map(|(k, v)| (k.clone(), stats(v))).collect();
    let report = json!({"dataset": cli.dataset, "scenes": rows.len(), "regular_scenes": regular, "specials": specials, "specials_ok": specials_ok,
                        "status_failures": status_fail, "summary": summary, "centroid_by_object": objects,
                        "params": {"dictionary": dict, "marker_side": side, "board_plane_z": board_z, "grasp_height": grasp_h}, "rows": rows});
    std::fs::write(out_dir.join("report.json"), serde_json::to_string_pretty(&report)?)?;
    let g = |k: &str, f: &str| summary.get(k).and_then(|v| v.get(f)).and_then(|v| v.as_f64()).map(|v| format!("{v:.2}")).unwrap_or("-".into());
    let mut md = format!("# Perception accuracy against simulator ground truth\n\n{} scenes ({} regular, {} bad-input scenes, {} of them with the expected result).\n\n", rows.len(), regular, specials, specials_ok);
    md += "| metric | n | median | p95 | max |\n|---|---|---|---|---|\n";
    for k in [
        "centroid_error_px",
        "centroid_vs_top_centre_px",
        "marker_distance_error_mm",
        "marker_normal_error_deg",
        "grasp_3d_error_mm_marker",
        "grasp_xy_error_mm",
        "grasp_xy_error_mm_no_marker_board",
        "grasp_xy_error_mm_no_marker_parallax",
        "height_error_mm",
        "yaw_error_deg",
    ] {
        let n = summary.get(k).and_then(|v| v["n"].as_u64()).unwrap_or(0);
        md += &format!("| {k} | {n} | {} | {} | {} |\n", g(k, "median"), g(k, "p95"), g(k, "max"));
    }
    md += "\n| object | scenes | centroid median px | p95 px |\n|---|---|---|---|\n";
    for (k, v) in &objects {
        md += &format!("| {k} | {} | {:.2} | {:.2} |\n", v["n"], v["median"].as_f64().unwrap_or(0.0), v["p95"].as_f64().unwrap_or(0.0));
    }
    if let Some(h) = m.get("height_measured") {
        md += &format!(
            "\nHeight from parallax measured in {} of {} regular scenes with a sideways view.\n",
            h.iter().filter(|x| **x > 0.0).count(),
            h.len()
        );
    }
    if !status_fail.is_empty() {
        md += &format!("\nUnexpected statuses: {}\n", status_fail.join("; "));
    }
    std::fs::write(out_dir.join("report.md"), &md)?;
    print!("{md}");
    println!("\nreport: {}", out_dir.join("report.json").display());
    Ok(())
}
