//! The annotated debug image: board hull, object contour, centroid, minimum-area rectangle, marker
//! axes, grasp point and the gripper's jaw line, JPEG-encoded for sensor_msgs/CompressedImage.
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Point, Scalar, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use pincer_common::image::Pinhole;

/// Marker pose in the optical frame, for its axes.
#[derive(Debug, Clone)]
pub struct MarkerAxes {
    pub id: i32,
    pub position: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
    pub side: f64,
}

#[derive(Debug, Clone, Default)]
pub struct Overlay {
    pub hull: Vec<(i32, i32)>,
    pub contour: Vec<(i32, i32)>,
    pub centroid: Option<(f64, f64)>,
    pub rect: Option<contour::RotRect>,
    pub markers: Vec<MarkerAxes>,
    pub grasp_pixel: Option<(f64, f64)>,
    /// the two fingertip positions in pixels
    pub jaws: Option<((f64, f64), (f64, f64))>,
    pub lines: Vec<String>,
    /// the grasp planner's top grasps: the two finger footprints (4 pixel corners each), their rank, and
    /// whether it is the one the attempt takes
    pub planned: Vec<([[(f64, f64); 4]; 2], usize, bool)>,
}

/// Pixel of a base-frame point seen from the optical frame at `cam` (pose in base).
pub fn project_base(k: &Pinhole, cam: &Isometry3<f64>, p: &Vector3<f64>) -> Option<(f64, f64)> {
    let c = cam.inverse() * nalgebra::Point3::from(*p);
    k.project([c.x, c.y, c.z])
}

fn pt(p: (f64, f64)) -> Point {
    Point::new(p.0.round() as i32, p.1.round() as i32)
}
fn bgr(b: f64, g: f64, r: f64) -> Scalar {
    Scalar::new(b, g, r, 0.0)
}

fn poly(img: &mut Mat, pts: &[(i32, i32)], closed: bool, colour: Scalar, thick: i32) -> opencv::Result<()> {
    if pts.len() < 2 {
        return Ok(());
    }
    let v: Vector<Point> = pts.iter().map(|&(x, y)| Point::new(x, y)).collect();
    let all: Vector<Vector<Point>> = Vector::from_iter([v]);
    imgproc::polylines(img, &all, closed, colour, thick, imgproc::LINE_AA, 0)
}

/// A copy of `img` with the overlay drawn on it.
pub fn annotate(img: &Mat, k: &Pinhole, o: &Overlay) -> opencv::Result<Mat> {
    let mut out = img.clone();
    poly(&mut out, &o.hull, true, bgr(255.0, 255.0, 0.0), 2)?;
    poly(&mut out, &o.contour, true, bgr(0.0, 255.0, 0.0), 1)?;
    if let Some(r) = o.rect {
        let (c, s) = (r.angle.cos(), r.angle.sin());
        let (hl, hs) = (r.long / 2.0, r.short / 2.0);
        let corners: Vec<(i32, i32)> = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .map(|&(a, b)| {
                let p = pt((r.center.0 + a * hl * c - b * hs * s, r.center.1 + a * hl * s + b * hs * c));
                (p.x, p.y)
            })
            .collect();
        poly(&mut out, &corners, true, bgr(0.0, 200.0, 255.0), 1)?;
    }
    if let Some(c) = o.centroid {
        imgproc::draw_marker(&mut out, pt(c), bgr(0.0, 0.0, 255.0), imgproc::MARKER_CROSS, 14, 2, imgproc::LINE_AA)?;
    }
    for m in &o.markers {
        let origin = m.position;
        let axis = |v: Vector3<f64>| {
            k.project({
                let p = origin + m.rotation * (v * m.side);
                [p.x, p.y, p.z]
            })
        };
        if let Some(o0) = k.project([origin.x, origin.y, origin.z]) {
            for (v, col) in [(Vector3::x(), bgr(0.0, 0.0, 255.0)), (Vector3::y(), bgr(0.0, 255.0, 0.0)), (Vector3::z(), bgr(255.0, 0.0, 0.0))] {
                if let Some(e) = axis(v) {
                    imgproc::line(&mut out, pt(o0), pt(e), col, 2, imgproc::LINE_AA, 0)?;
                }
            }
            imgproc::put_text(
                &mut out,
                &format!("id {}", m.id),
                pt((o0.0 + 6.0, o0.1 - 6.0)),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.45,
                bgr(255.0, 255.0, 255.0),
                1,
                imgproc::LINE_AA,
                false,
            )?;
        }
    }
    if let Some((a, b)) = o.jaws {
        imgproc::line(&mut out, pt(a), pt(b), bgr(255.0, 0.0, 255.0), 2, imgproc::LINE_AA, 0)?;
        for p in [a, b] {
            imgproc::circle(&mut out, pt(p), 4, bgr(255.0, 0.0, 255.0), -1, imgproc::LINE_AA, 0)?;
        }
    }
    for (feet, rank, chosen) in &o.planned {
        let col = if *chosen { bgr(0.0, 255.0, 255.0) } else { bgr(200.0, 120.0, 255.0) };
        for f in feet {
            poly(
                &mut out,
                &f.iter()
                    .map(|&p| {
                        let q = pt(p);
                        (q.x, q.y)
                    })
                    .collect::<Vec<_>>(),
                true,
                col,
                if *chosen { 2 } else { 1 },
            )?;
        }
        let mid = |f: &[(f64, f64); 4]| ((f[0].0 + f[2].0) / 2.0, (f[0].1 + f[2].1) / 2.0);
        let (a, b) = (mid(&feet[0]), mid(&feet[1]));
        imgproc::line(&mut out, pt(a), pt(b), col, 1, imgproc::LINE_AA, 0)?;
        imgproc::put_text(
            &mut out,
            &format!("{}", rank + 1),
            pt((a.0 + 4.0, a.1 - 4.0)),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.45,
            col,
            1,
            imgproc::LINE_AA,
            false,
        )?;
    }
    if let Some(g) = o.grasp_pixel {
        imgproc::circle(&mut out, pt(g), 6, bgr(255.0, 255.0, 255.0), 2, imgproc::LINE_AA, 0)?;
    }
    for (i, l) in o.lines.iter().enumerate() {
        let at = Point::new(8, 18 + 18 * i as i32);
        imgproc::put_text(&mut out, l, at, imgproc::FONT_HERSHEY_SIMPLEX, 0.5, bgr(0.0, 0.0, 0.0), 3, imgproc::LINE_AA, false)?;
        imgproc::put_text(&mut out, l, at, imgproc::FONT_HERSHEY_SIMPLEX, 0.5, bgr(255.0, 255.0, 255.0), 1, imgproc::LINE_AA, false)?;
    }
    Ok(out)
}

/// JPEG bytes of an image.
pub fn encode(img: &Mat, format: &str, quality: i32) -> opencv::Result<Vec<u8>> {
    let mut buf: Vector<u8> = Vector::new();
    let params: Vector<i32> = if format == "jpeg" { Vector::from_iter([imgcodecs::IMWRITE_JPEG_QUALITY, quality]) } else { Vector::new() };
    let ext = if format == "jpeg" { ".jpg" } else { ".png" };
    imgcodecs::imencode(ext, img, &mut buf, &params)?;
    Ok(buf.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core;

    #[test]
    fn draws_every_layer_and_encodes() {
        let k = Pinhole { fx: 428.9, fy: 428.9, cx: 319.5, cy: 199.5, width: 640, height: 400 };
        let img = contour::synthetic_board(640, 400, core::Rect::new(80, 0, 480, 400), 1.0).unwrap();
        let o = Overlay {
            hull: vec![(80, 0), (559, 0), (559, 399), (80, 399)],
            contour: vec![(300, 190), (340, 190), (340, 210), (300, 210)],
            centroid: Some((320.0, 200.0)),
            rect: Some(contour::RotRect { center: (320.0, 200.0), long: 40.0, short: 20.0, angle: 0.3 }),
            markers: vec![MarkerAxes {
                id: 4,
                position: Vector3::new(0.0, 0.0, 0.2),
                rotation: UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
                side: 0.03,
            }],
            grasp_pixel: Some((320.0, 200.0)),
            jaws: Some(((320.0, 180.0), (320.0, 220.0))),
            lines: vec!["test".into()],
            planned: vec![(
                [[(400.0, 100.0), (420.0, 100.0), (420.0, 130.0), (400.0, 130.0)], [(400.0, 300.0), (420.0, 300.0), (420.0, 330.0), (400.0, 330.0)]],
                0,
                true,
            )],
        };
        let a = annotate(&img, &k, &o).unwrap();
        let mut diff = Mat::default();
        core::absdiff(&img, &a, &mut diff).unwrap();
        let changed = core::count_non_zero(&diff.reshape(1, 0).unwrap()).unwrap();
        assert!(changed > 500, "overlay drew {changed} values");
        // the jaw line is magenta at its midpoint's side
        let px = *a.at_2d::<core::Vec3b>(185, 320).unwrap();
        assert_eq!((px[0], px[1], px[2]), (255, 0, 255));
        // the chosen planned grasp's finger footprint is drawn in yellow
        let px = *a.at_2d::<core::Vec3b>(100, 410).unwrap();
        assert_eq!((px[0], px[1], px[2]), (0, 255, 255));
        let jpg = encode(&a, "jpeg", 80).unwrap();
        assert_eq!(&jpg[..2], &[0xff, 0xd8]);
        let back = imgcodecs::imdecode(&Vector::from_slice(&jpg), imgcodecs::IMREAD_COLOR).unwrap();
        assert_eq!((back.cols(), back.rows()), (640, 400));
    }
}
