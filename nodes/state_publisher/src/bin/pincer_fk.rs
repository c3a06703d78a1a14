//! pincer_fk: forward kinematics from the URDF for joint configurations read as JSON lines on stdin.
//! Each input line: {"right_s0": 0.1, ...}; each output line: {"LINK": [x, y, z, qx, qy, qz, qw], ...} in the root frame.
use clap::Parser;
use pincer_common::kinematics::Robot;
use std::collections::HashMap;
use std::io::BufRead;

#[derive(Parser)]
#[command(about = "Forward kinematics from a URDF: JSON joint maps on stdin, link poses (root frame) on stdout")]
struct Cli {
    /// URDF file
    #[arg(long, default_value = "urdf/baxter_right_arm.urdf")]
    urdf: std::path::PathBuf,
    /// Links to report
    #[arg(long, value_delimiter = ',', default_value = "right_hand,right_hand_camera,right_hand_camera_optical,right_gripper")]
    links: Vec<String>,
}

fn main() {
    let cli = Cli::parse();
    let robot = match Robot::from_file(&cli.urdf) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("pincer_fk: {e:#}");
            std::process::exit(2)
        }
    };
    for l in &cli.links {
        if !robot.has_link(l) {
            eprintln!("pincer_fk: unknown link '{l}'");
            std::process::exit(2)
        }
    }
    for (i, line) in std::io::stdin().lock().lines().enumerate() {
        let Ok(line) = line else { break };
        if line.trim().is_empty() {
            continue;
        }
        let q: HashMap<String, f64> = match serde_json::from_str(&line) {
            Ok(q) => q,
            Err(e) => {
                eprintln!("pincer_fk: line {}: {e}", i + 1);
                std::process::exit(2)
            }
        };
        let mut out = serde_json::Map::new();
        for l in &cli.links {
            let p = robot.link_pose(l, &q).expect("link checked above");
            let (t, r) = (p.translation.vector, p.rotation.quaternion());
            out.insert(l.clone(), serde_json::json!([t.x, t.y, t.z, r.i, r.j, r.k, r.w]));
        }
        println!("{}", serde_json::Value::Object(out));
    }
}
