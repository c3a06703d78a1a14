//! Pictures of a policy over the state space (as the Baxter project's figures 3 and 4): the value
//! function as a colour map and the policy as arrows, in image coordinates (the centroid's position in
//! the image; the arrow shows where the chosen step moves it).
use crate::mdp::Mdp;
use crate::policy::Policy;
use opencv::core::{self, Mat, Point, Scalar, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};

fn state_of(mdp: &Mdp, u: f64, v: f64) -> (f64, f64) {
    (mdp.width / 2.0 - u, mdp.height / 2.0 - v)
}

/// Value function over the image, `scale` output pixels per image pixel, JET colour map, goal circle.
pub fn value_image(p: &Policy, scale: f64) -> opencv::Result<Mat> {
    let m = &p.mdp;
    let (w, h) = ((m.width * scale) as i32, (m.height * scale) as i32);
    let mut vals = vec![0.0f64; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            vals[(y * w + x) as usize] = p.value(state_of(m, x as f64 / scale, y as f64 / scale));
        }
    }
    let (lo, hi) = vals.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let mut grey = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0))?;
    {
        let d = grey.data_bytes_mut()?;
        for (i, v) in vals.iter().enumerate() {
            d[i] = (((v - lo) / (hi - lo).max(1e-9)) * 255.0) as u8;
        }
    }
    let mut out = Mat::default();
    imgproc::apply_color_map(&grey, &mut out, imgproc::COLORMAP_JET)?;
    imgproc::circle(&mut out, Point::new(w / 2, h / 2), (m.goal_px * scale).max(2.0) as i32, Scalar::all(255.0), 1, imgproc::LINE_AA, 0)?;
    imgproc::put_text(
        &mut out,
        &format!("V: {lo:.1} .. {hi:.1}"),
        Point::new(6, 16),
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.45,
        Scalar::all(255.0),
        1,
        imgproc::LINE_AA,
        false,
    )?;
    Ok(out)
}

/// The greedy policy as arrows every `spacing` image pixels.
pub fn policy_image(p: &Policy, spacing: f64) -> opencv::Result<Mat> {
    let m = &p.mdp;
    let mut out = Mat::new_rows_cols_with_default(m.height as i32, m.width as i32, core::CV_8UC3, Scalar::all(255.0))?;
    let mut y = spacing / 2.0;
    while y < m.height {
        let mut x = spacing / 2.0;
        while x < m.width {
            let a = p.act(state_of(m, x, y));
            let (ds0, ds1) = m.model.delta(a);
            let n = (ds0.hypot(ds1)).max(1e-9);
            let len = spacing * 0.4;
            // the centroid moves by -delta(s) in the image
            let e = Point::new((x - ds0 / n * len) as i32, (y - ds1 / n * len) as i32);
            imgproc::arrowed_line(&mut out, Point::new(x as i32, y as i32), e, Scalar::new(120.0, 40.0, 0.0, 0.0), 1, imgproc::LINE_AA, 0, 0.35)?;
            x += spacing;
        }
        y += spacing;
    }
    imgproc::circle(
        &mut out,
        Point::new((m.width / 2.0) as i32, (m.height / 2.0) as i32),
        m.goal_px as i32,
        Scalar::new(0.0, 0.0, 255.0, 0.0),
        1,
        imgproc::LINE_AA,
        0,
    )?;
    Ok(out)
}

pub fn write_png(path: &std::path::Path, img: &Mat) -> anyhow::Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).ok();
    }
    let ok = imgcodecs::imwrite(path.to_str().unwrap_or_default(), img, &Vector::new())?;
    anyhow::ensure!(ok, "could not write {}", path.display());
    Ok(())
}
