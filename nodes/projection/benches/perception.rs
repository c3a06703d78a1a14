//! Per-frame time of contour, ArUco and projection on a 640x400 simulator frame (camera 20 cm above a
//! marked cylinder), OpenCV restricted to one thread. Target (issue 3): each under 3 ms median.
//!   cargo bench -p projection --bench perception
use criterion::{criterion_group, criterion_main, Criterion};
use pincer_common::image::Pinhole;
use pincer_common::kinematics::Robot;
use std::collections::HashMap;
use std::path::Path;

fn setup() -> (opencv::core::Mat, Pinhole, nalgebra::Isometry3<f64>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let img =
        opencv::imgcodecs::imread(root.join("bench/data/hover_marker_cylinder.png").to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("bench/data/hover_marker_cylinder.json")).unwrap()).unwrap();
    let c = &meta["camera"];
    let k = Pinhole {
        fx: c["fx"].as_f64().unwrap(),
        fy: c["fy"].as_f64().unwrap(),
        cx: c["cx"].as_f64().unwrap(),
        cy: c["cy"].as_f64().unwrap(),
        width: 640,
        height: 400,
    };
    let q: HashMap<String, f64> = serde_json::from_value(meta["joints"].clone()).unwrap();
    let cam = Robot::from_file(&root.join("urdf/baxter_right_arm.urdf")).unwrap().link_pose("right_hand_camera_optical", &q).unwrap();
    (img, k, cam)
}

fn bench(c: &mut Criterion) {
    opencv::core::set_num_threads(1).unwrap();
    let (img, k, cam) = setup();
    let mut finder = contour::Finder::new(contour::Params::default()).unwrap();
    let obs = finder.observe(&img).unwrap();
    assert_eq!(obs.status(), contour::Status::Ok);
    c.bench_function("contour 640x400", |b| b.iter(|| finder.observe(&img).unwrap()));
    let det = aruco_pose::Detector::new("4x4_50").unwrap();
    assert_eq!(det.detect(&img).unwrap().len(), 1);
    c.bench_function("aruco detect+pose 640x400", |b| {
        b.iter(|| {
            let d = det.detect(&img).unwrap();
            aruco_pose::estimate_pose(&d[0], 0.03, &k).unwrap()
        })
    });
    let marker = aruco_pose::estimate_pose(&det.detect(&img).unwrap()[0], 0.03, &k).unwrap();
    let plane = (cam * nalgebra::Point3::from(marker.position)).z;
    c.bench_function("projection grasp", |b| {
        b.iter(|| projection::grasp(&k, &cam, obs.centroid, &obs.rect, plane, projection::DepthSource::Marker).unwrap())
    });
    let overlay = projection::draw::Overlay {
        hull: obs.hull.clone(),
        contour: obs.contour.clone(),
        centroid: Some(obs.centroid),
        rect: Some(obs.rect),
        ..Default::default()
    };
    c.bench_function("debug image annotate+jpeg", |b| {
        b.iter(|| {
            let a = projection::draw::annotate(&img, &k, &overlay).unwrap();
            projection::draw::encode(&a, "jpeg", 80).unwrap()
        })
    });
}

criterion_group! { name = benches; config = Criterion::default().sample_size(60).measurement_time(std::time::Duration::from_secs(4)); targets = bench }
criterion_main!(benches);
