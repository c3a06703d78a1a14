//! pincer_track: finds the grasp patch of one image in another with grasp_exec's SIFT tracker and prints where
//! the grasp pixel went (JSON). For checking the tracker on your own frames.
use clap::Parser;
use grasp_exec::track::{Patch, TrackOptions};
use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;

#[derive(Parser)]
#[command(about = "Finds the grasp patch around PIXEL of image A in image B (SIFT per colour channel, RANSAC rigid motion)")]
struct Cli {
    /// the image the patch is taken from
    a: std::path::PathBuf,
    /// the image to find it in
    b: std::path::PathBuf,
    /// grasp pixel in A, "u,v"
    #[arg(long, value_delimiter = ',')]
    pixel: Vec<f64>,
    /// optional mask PNG for A (non-zero = where the patch's keypoints may come from)
    #[arg(long)]
    mask: Option<std::path::PathBuf>,
    #[arg(long, default_value_t = 160)]
    half_window: i32,
    /// px the mask is grown by
    #[arg(long, default_value_t = 15)]
    mask_grow: i32,
    /// SIFT contrast threshold
    #[arg(long, default_value_t = 0.005)]
    contrast: f64,
}

fn main() {
    let cli = Cli::parse();
    let fail = |m: String| -> ! {
        eprintln!("pincer_track: {m}");
        std::process::exit(2)
    };
    if cli.pixel.len() != 2 {
        fail("--pixel needs u,v".into())
    }
    let read = |p: &std::path::Path, flags| {
        let m = imgcodecs::imread(p, flags).unwrap_or_else(|e| fail(format!("{}: {e}", p.display())));
        if m.empty() {
            fail(format!("cannot read {}", p.display()))
        }
        m
    };
    let a = read(&cli.a, imgcodecs::IMREAD_COLOR);
    let b = read(&cli.b, imgcodecs::IMREAD_COLOR);
    let mask = cli.mask.as_ref().map(|p| read(p, imgcodecs::IMREAD_GRAYSCALE)).unwrap_or_default();
    let o = TrackOptions { half_window: cli.half_window, mask_grow: cli.mask_grow, contrast: cli.contrast, ..TrackOptions::default() };
    let patch = Patch::capture(&a, &mask, (cli.pixel[0], cli.pixel[1]), &o).unwrap_or_else(|e| fail(e.to_string()));
    match patch.locate(&b, &Mat::default()) {
        Ok(l) => println!("{{\"ok\": true, \"keypoints\": {}, \"pixel\": [{:.2}, {:.2}], \"angle_deg\": {:.2}, \"inliers\": {}, \"candidates\": {}, \"distinctive\": {}}}",
                          patch.keypoints(), l.pixel.0, l.pixel.1, l.angle.to_degrees(), l.inliers, l.candidates, l.distinctive),
        Err(e) => println!("{{\"ok\": false, \"keypoints\": {}, \"error\": \"{e}\"}}", patch.keypoints()),
    }
}
