//! camera_ingest's library: pairing and checking of image + camera_info (no DDS here).
use pincer_common::image::{self, CameraInfoError, ImageError, Pinhole};
use pincer_common::msg::{CameraInfo, Image};
use std::collections::VecDeque;

pincer_common::node_config! {
    /// The camera_ingest node's parameters (`config/camera_ingest.yaml`).
    pub struct IngestConfig {
        /// the camera's frame rate in sim time, Hz (config/scene.yaml, the one source the simulator renders at)
        camera_hz: f64 = pincer_common::scene::Scene::defaults().camera_hz,
        /// period of the /diagnostics status, wall s
        diagnostics_period_s: f64 = 1.0,
    }
}

impl pincer_common::config::Validate for IngestConfig {
    fn validate(&self) -> Result<(), String> {
        pincer_common::config::positive(&[("camera_hz", self.camera_hz), ("diagnostics_period_s", self.diagnostics_period_s)])
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Reject {
    #[error("bad image: {0}")]
    Image(#[from] ImageError),
    #[error("bad camera_info: {0}")]
    Info(#[from] CameraInfoError),
    #[error("no camera_info received yet")]
    NoInfo,
    #[error("no camera_info with the image's stamp {0}.{1:09}")]
    Unpaired(i32, u32),
    #[error("zero stamp")]
    ZeroStamp,
    #[error("stamp {0:.6} s is not after the previous frame's {1:.6} s")]
    StampNotIncreasing(f64, f64),
}

impl Reject {
    /// Short key for counting rejections by kind.
    pub fn kind(&self) -> &'static str {
        match self {
            Reject::Image(ImageError::Encoding(_)) => "encoding",
            Reject::Image(ImageError::ZeroSize { .. }) => "zero_size",
            Reject::Image(ImageError::StepTooSmall { .. }) | Reject::Image(ImageError::DataLength { .. }) => "size_step",
            Reject::Image(ImageError::OpenCv(_)) => "opencv",
            Reject::Info(CameraInfoError::Uncalibrated { .. }) => "uncalibrated",
            Reject::Info(CameraInfoError::SizeMismatch { .. }) => "info_size",
            Reject::NoInfo => "no_info",
            Reject::Unpaired(..) => "unpaired",
            Reject::ZeroStamp => "zero_stamp",
            Reject::StampNotIncreasing(..) => "stamp_order",
        }
    }
}

/// Keeps recent camera_info messages and checks each image against the one with its stamp.
#[derive(Default)]
pub struct Checker {
    infos: VecDeque<CameraInfo>,
    last_stamp: Option<i64>,
}

impl Checker {
    pub fn add_info(&mut self, ci: CameraInfo) {
        self.infos.push_back(ci);
        while self.infos.len() > 20 {
            self.infos.pop_front();
        }
    }

    /// The image is good: returns its camera_info and, when it is not already canonical (bgr8 or mono8
    /// with a tight step), its OpenCV Mat converted to BGR. Otherwise the reason it was rejected.
    pub fn check(&mut self, img: &Image) -> Result<(CameraInfo, Option<opencv::core::Mat>), Reject> {
        image::validate(img)?;
        let t = img.header.stamp.to_nanos();
        if t == 0 {
            return Err(Reject::ZeroStamp);
        }
        if self.infos.is_empty() {
            return Err(Reject::NoInfo);
        }
        let ci = self
            .infos
            .iter()
            .rev()
            .find(|c| c.header.stamp == img.header.stamp)
            .cloned()
            .ok_or(Reject::Unpaired(img.header.stamp.sec, img.header.stamp.nanosec))?;
        let pin = Pinhole::from_info(&ci)?;
        pin.check_image(img)?;
        if let Some(last) = self.last_stamp {
            if t <= last {
                return Err(Reject::StampNotIncreasing(t as f64 * 1e-9, last as f64 * 1e-9));
            }
        }
        let canonical = matches!(img.encoding.as_str(), "bgr8" | "mono8") && img.step == img.width * image::channels(&img.encoding)?;
        let mat = if canonical { None } else { Some(image::to_mat(img)?) };
        self.last_stamp = Some(t);
        Ok((ci, mat))
    }
}

/// Frames per second over a sliding window of stamps (seconds).
pub fn rate(stamps: &VecDeque<f64>) -> f64 {
    if stamps.len() < 2 {
        return 0.0;
    }
    let span = stamps.back().unwrap() - stamps.front().unwrap();
    if span <= 0.0 {
        0.0
    } else {
        (stamps.len() - 1) as f64 / span
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pincer_common::msg::{Bytes, Header, Time};

    fn info(sec: i32) -> CameraInfo {
        CameraInfo {
            header: Header { stamp: Time { sec, nanosec: 0 }, frame_id: "cam".into() },
            width: 4,
            height: 2,
            k: [100.0, 0.0, 2.0, 0.0, 100.0, 1.0, 0.0, 0.0, 1.0],
            ..Default::default()
        }
    }
    fn img(sec: i32) -> Image {
        Image {
            header: Header { stamp: Time { sec, nanosec: 0 }, frame_id: "cam".into() },
            width: 4,
            height: 2,
            encoding: "bgr8".into(),
            step: 12,
            data: Bytes(vec![0; 24]),
            is_bigendian: 0,
        }
    }

    #[test]
    fn pairs_and_rejects() {
        let mut c = Checker::default();
        assert_eq!(c.check(&img(1)).unwrap_err(), Reject::NoInfo);
        c.add_info(info(1));
        assert!(c.check(&img(1)).is_ok());
        assert_eq!(c.check(&img(1)).unwrap_err().kind(), "stamp_order");
        assert_eq!(c.check(&img(2)).unwrap_err().kind(), "unpaired");
        let mut bad = info(3);
        bad.k = [0.0; 9];
        c.add_info(bad);
        assert_eq!(c.check(&img(3)).unwrap_err().kind(), "uncalibrated");
        c.add_info(info(4));
        let mut wrong_step = img(4);
        wrong_step.step = 13;
        assert_eq!(c.check(&wrong_step).unwrap_err().kind(), "size_step");
        let mut enc = img(4);
        enc.encoding = "yuv422".into();
        assert_eq!(c.check(&enc).unwrap_err().kind(), "encoding");
        assert!(c.check(&img(4)).is_ok(), "a good frame after bad ones still passes");
    }
}
