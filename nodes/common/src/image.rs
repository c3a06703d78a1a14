//! sensor_msgs/Image and CameraInfo <-> OpenCV, with the checks a camera consumer needs.
use crate::msg::{CameraInfo, Header, Image};
use opencv::core::{Mat, CV_8UC1, CV_8UC3, CV_8UC4};
use opencv::prelude::*;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum ImageError {
    #[error("unsupported encoding '{0}' (supported: bgr8, rgb8, mono8, bgra8, rgba8)")]
    Encoding(String),
    #[error("zero-size image {width}x{height}")]
    ZeroSize { width: u32, height: u32 },
    #[error("step {step} is less than width {width} x {channels} bytes")]
    StepTooSmall { step: u32, width: u32, channels: u32 },
    #[error("data is {len} bytes, expected step {step} x height {height} = {expected}")]
    DataLength { len: usize, step: u32, height: u32, expected: usize },
    #[error("opencv: {0}")]
    OpenCv(String),
}

#[derive(Debug, Error, PartialEq)]
pub enum CameraInfoError {
    #[error("camera_info is uncalibrated (K has fx={fx}, fy={fy})")]
    Uncalibrated { fx: f64, fy: f64 },
    #[error("camera_info is {ci_w}x{ci_h} but the image is {img_w}x{img_h}")]
    SizeMismatch { ci_w: u32, ci_h: u32, img_w: u32, img_h: u32 },
}

/// Bytes per pixel of a supported encoding.
pub fn channels(encoding: &str) -> Result<u32, ImageError> {
    match encoding {
        "bgr8" | "rgb8" => Ok(3),
        "mono8" => Ok(1),
        "bgra8" | "rgba8" => Ok(4),
        other => Err(ImageError::Encoding(other.to_string())),
    }
}

/// Checks encoding, size, step and data length.
pub fn validate(img: &Image) -> Result<(), ImageError> {
    let c = channels(&img.encoding)?;
    if img.width == 0 || img.height == 0 {
        return Err(ImageError::ZeroSize { width: img.width, height: img.height });
    }
    if (img.step as u64) < img.width as u64 * c as u64 {
        return Err(ImageError::StepTooSmall { step: img.step, width: img.width, channels: c });
    }
    let expected = img.step as usize * img.height as usize;
    if img.data.0.len() != expected {
        return Err(ImageError::DataLength { len: img.data.0.len(), step: img.step, height: img.height, expected });
    }
    Ok(())
}

/// A validated image as an OpenCV Mat: BGR (CV_8UC3) for colour encodings, CV_8UC1 for mono8.
pub fn to_mat(img: &Image) -> Result<Mat, ImageError> {
    validate(img)?;
    let c = channels(&img.encoding)?;
    let typ = match c {
        1 => CV_8UC1,
        3 => CV_8UC3,
        _ => CV_8UC4,
    };
    let cv = |e: opencv::Error| ImageError::OpenCv(e.to_string());
    let row = (img.width * c) as usize;
    let mut m = Mat::new_rows_cols_with_default(img.height as i32, img.width as i32, typ, opencv::core::Scalar::all(0.0)).map_err(cv)?;
    {
        let dst = m.data_bytes_mut().map_err(cv)?;
        for y in 0..img.height as usize {
            let s = y * img.step as usize;
            dst[y * row..(y + 1) * row].copy_from_slice(&img.data.0[s..s + row]);
        }
    }
    let code = match img.encoding.as_str() {
        "rgb8" => Some(opencv::imgproc::COLOR_RGB2BGR),
        "bgra8" => Some(opencv::imgproc::COLOR_BGRA2BGR),
        "rgba8" => Some(opencv::imgproc::COLOR_RGBA2BGR),
        _ => None,
    };
    if let Some(code) = code {
        let mut out = Mat::default();
        opencv::imgproc::cvt_color_def(&m, &mut out, code).map_err(cv)?;
        return Ok(out);
    }
    Ok(m)
}

/// An 8-bit Mat (1 or 3 channels, BGR) as an Image with a tight step.
pub fn from_mat(m: &Mat, header: Header) -> Result<Image, ImageError> {
    let cv = |e: opencv::Error| ImageError::OpenCv(e.to_string());
    let (encoding, c) = match m.typ() {
        t if t == CV_8UC3 => ("bgr8", 3),
        t if t == CV_8UC1 => ("mono8", 1),
        t => return Err(ImageError::Encoding(format!("opencv type {t}"))),
    };
    let m = if m.is_continuous() { m.clone() } else { m.try_clone().map_err(cv)? };
    Ok(Image {
        header,
        height: m.rows() as u32,
        width: m.cols() as u32,
        encoding: encoding.to_string(),
        is_bigendian: 0,
        step: (m.cols() * c) as u32,
        data: crate::msg::Bytes(m.data_bytes().map_err(cv)?.to_vec()),
    })
}

/// Pinhole intrinsics from a CameraInfo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Pinhole {
    pub fn from_info(ci: &CameraInfo) -> Result<Pinhole, CameraInfoError> {
        let (fx, fy) = (ci.k[0], ci.k[4]);
        if !(fx > 0.0 && fy > 0.0) || !fx.is_finite() || !fy.is_finite() {
            return Err(CameraInfoError::Uncalibrated { fx, fy });
        }
        Ok(Pinhole { fx, fy, cx: ci.k[2], cy: ci.k[5], width: ci.width, height: ci.height })
    }
    pub fn check_image(&self, img: &Image) -> Result<(), CameraInfoError> {
        if img.width != self.width || img.height != self.height {
            return Err(CameraInfoError::SizeMismatch { ci_w: self.width, ci_h: self.height, img_w: img.width, img_h: img.height });
        }
        Ok(())
    }
    /// Pixel of a point in the optical frame (z forward), None behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        (p[2] > 0.0).then(|| (self.fx * p[0] / p[2] + self.cx, self.fy * p[1] / p[2] + self.cy))
    }
    /// The point at depth z on the ray through pixel (u, v): x/X = f/Z.
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        [(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Bytes;

    fn img(w: u32, h: u32, enc: &str, step: u32, len: usize) -> Image {
        Image { width: w, height: h, encoding: enc.into(), step, data: Bytes(vec![7; len]), ..Default::default() }
    }

    #[test]
    fn validation_catches_each_fault() {
        assert!(validate(&img(4, 2, "bgr8", 12, 24)).is_ok());
        assert!(validate(&img(4, 2, "bgr8", 16, 32)).is_ok()); // padded rows
        assert!(matches!(validate(&img(4, 2, "yuv422", 8, 16)), Err(ImageError::Encoding(_))));
        assert!(matches!(validate(&img(0, 0, "bgr8", 0, 0)), Err(ImageError::ZeroSize { .. })));
        assert!(matches!(validate(&img(4, 2, "bgr8", 10, 20)), Err(ImageError::StepTooSmall { .. })));
        assert!(matches!(validate(&img(4, 2, "bgr8", 12, 23)), Err(ImageError::DataLength { .. })));
    }

    #[test]
    fn mat_round_trip_and_rgb_swap() {
        let mut i = img(3, 2, "rgb8", 12, 24); // padded step
        for (k, b) in i.data.0.iter_mut().enumerate() {
            *b = k as u8;
        }
        let m = to_mat(&i).unwrap();
        assert_eq!((m.rows(), m.cols()), (2, 3));
        let px = *m.at_2d::<opencv::core::Vec3b>(1, 2).unwrap();
        // row 1 starts at byte 12; pixel 2 is bytes 18,19,20 in RGB order -> BGR 20,19,18
        assert_eq!([px[0], px[1], px[2]], [20, 19, 18]);
        let back = from_mat(&m, Header::default()).unwrap();
        assert_eq!((back.step, back.encoding.as_str(), back.data.0.len()), (9, "bgr8", 18));
    }

    #[test]
    fn pinhole_round_trip_and_uncalibrated() {
        let mut ci = CameraInfo { width: 640, height: 400, ..Default::default() };
        assert!(matches!(Pinhole::from_info(&ci), Err(CameraInfoError::Uncalibrated { .. })));
        ci.k = [430.0, 0.0, 319.5, 0.0, 430.0, 199.5, 0.0, 0.0, 1.0];
        let p = Pinhole::from_info(&ci).unwrap();
        let (u, v) = p.project([0.1, -0.05, 0.4]).unwrap();
        let b = p.back_project(u, v, 0.4);
        assert!((b[0] - 0.1).abs() < 1e-12 && (b[1] + 0.05).abs() < 1e-12);
        assert!(p.project([0.0, 0.0, -1.0]).is_none());
    }
}
