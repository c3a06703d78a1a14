//! pincer_ik: inverse kinematics on the URDF chain for targets read as JSON lines on stdin.
//! Input line: {"position": [x, y, z], "quaternion": [qx, qy, qz, qw]} or {"look_down": [x, y, z], "yaw": rad},
//! optionally "seed": [7 joints]. Output line: {"ok": true, "joints": [...], "position_error": m, ...}
//! or {"ok": false, "error": "..."}. Poses are in the base frame.
use clap::Parser;
use motion::{look_down, Chain, IkOptions};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use pincer_common::kinematics::Robot;
use serde::Deserialize;
use std::io::{BufRead, Write};

#[derive(Parser)]
#[command(about = "Inverse kinematics on a URDF chain: JSON targets on stdin, joint positions on stdout")]
struct Cli {
    #[arg(long, default_value = "urdf/baxter_right_arm.urdf")]
    urdf: std::path::PathBuf,
    #[arg(long, default_value = "base")]
    base: String,
    /// link to place at the target
    #[arg(long, default_value = "right_hand_camera_optical")]
    tip: String,
    /// seed joints when a line has none (comma separated)
    #[arg(long, value_delimiter = ',', default_value = "0.5404,-1.2782,0.2351,1.6175,-0.0711,1.2397,0.0035")]
    seed: Vec<f64>,
}

#[derive(Deserialize)]
struct Target {
    position: Option<[f64; 3]>,
    quaternion: Option<[f64; 4]>,
    look_down: Option<[f64; 3]>,
    #[serde(default)]
    yaw: f64,
    seed: Option<Vec<f64>>,
}

fn main() {
    let cli = Cli::parse();
    let fail = |m: String| -> ! {
        eprintln!("pincer_ik: {m}");
        std::process::exit(2)
    };
    let robot = Robot::from_file(&cli.urdf).unwrap_or_else(|e| fail(format!("{e:#}")));
    let chain = Chain::new(&robot, &cli.base, &cli.tip).unwrap_or_else(|e| fail(e.to_string()));
    if cli.seed.len() != chain.dof() {
        fail(format!("--seed needs {} values", chain.dof()));
    }
    let out = std::io::stdout();
    let mut out = out.lock();
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        if line.trim().is_empty() {
            continue;
        }
        let reply = match serde_json::from_str::<Target>(&line) {
            Err(e) => serde_json::json!({"ok": false, "error": format!("bad target line: {e}")}),
            Ok(t) => {
                let target = match (t.look_down, t.position, t.quaternion) {
                    (Some(p), _, _) => Some(look_down(Vector3::from(p), t.yaw)),
                    (None, Some(p), Some(q)) => Some(Isometry3::from_parts(
                        Translation3::new(p[0], p[1], p[2]),
                        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
                    )),
                    _ => None,
                };
                match target {
                    None => serde_json::json!({"ok": false, "error": "need \"look_down\" or \"position\" + \"quaternion\""}),
                    Some(target) => match chain.solve(&target, t.seed.as_deref().unwrap_or(&cli.seed), &IkOptions::default()) {
                        Ok(s) => serde_json::json!({"ok": true, "joints": s.joints, "joint_names": chain.joint_names,
                            "position_error": s.position_error, "orientation_error": s.orientation_error, "iterations": s.iterations}),
                        Err(e) => serde_json::json!({"ok": false, "error": e.to_string()}),
                    },
                }
            }
        };
        let _ = writeln!(out, "{reply}");
        let _ = out.flush();
    }
}
