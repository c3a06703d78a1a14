//! Writes ArUco marker images (PNG) for the simulator's marker plates, or checks the committed ones.
use anyhow::{bail, Context, Result};
use clap::Parser;
use opencv::core::Vector;
use opencv::prelude::*;
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "Writes ArUco marker PNGs (marker + one white quiet cell) for the simulator's marker plates")]
struct Cli {
    /// dictionary name, e.g. 4x4_50
    #[arg(long, default_value = "4x4_50")]
    dict: String,
    /// first id
    #[arg(long, default_value_t = 0)]
    first: i32,
    /// number of ids
    #[arg(long, default_value_t = 10)]
    count: i32,
    /// pixels per marker cell
    #[arg(long, default_value_t = 16)]
    cell_px: i32,
    /// output directory
    #[arg(long, default_value = "urdf/markers")]
    out: PathBuf,
    /// only check that the files exist and match (exit 1 if not)
    #[arg(long)]
    check: bool,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    if cli.count < 1 || cli.cell_px < 1 {
        bail!("--count and --cell-px must be at least 1");
    }
    std::fs::create_dir_all(&cli.out).with_context(|| format!("create {}", cli.out.display()))?;
    let mut stale = vec![];
    for id in cli.first..cli.first + cli.count {
        let img = aruco_pose::marker_image(&cli.dict, id, cli.cell_px, 1)?;
        let path = cli.out.join(format!("aruco_{}_{id}.png", cli.dict.to_ascii_lowercase()));
        let mut buf: Vector<u8> = Vector::new();
        opencv::imgcodecs::imencode(".png", &img, &mut buf, &Vector::new())?;
        if cli.check {
            let same = std::fs::read(&path).ok().and_then(|b| {
                let m = opencv::imgcodecs::imdecode(&Vector::from_slice(&b), opencv::imgcodecs::IMREAD_GRAYSCALE).ok()?;
                Some(m.data_bytes().ok()? == img.data_bytes().ok()?)
            });
            if same != Some(true) {
                stale.push(path.display().to_string());
            }
        } else {
            std::fs::write(&path, buf.as_slice()).with_context(|| format!("write {}", path.display()))?;
            println!("wrote {} ({}x{} px)", path.display(), img.cols(), img.rows());
        }
    }
    if !stale.is_empty() {
        bail!("missing or stale marker images (run pincer_aruco_marker): {}", stale.join(", "));
    }
    Ok(())
}
