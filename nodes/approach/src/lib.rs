//! The Baxter project's approach: the state is the vector from the object's centroid to the image
//! centre (pixels), the actions are 1 cm steps of the hand forward/back/left/right in the base frame,
//! the goal is the camera centre over the centroid. Learned by tabular Q-learning on 100 length x 36
//! angle bins and by LSPI on a 201x201 grid of the vector. Plain library code: no DDS.
pub mod lspi;
pub mod mdp;
pub mod plot;
pub mod policy;
pub mod qlearning;

pub use mdp::{Action, Mdp, Model, ACTIONS};
pub use policy::{Policy, PolicyKind};

pincer_common::node_config! {
    /// The approach node's parameters (`config/approach.yaml`).
    pub struct ApproachConfig {
        /// the robot description
        urdf: String = "urdf/baxter_right_arm.urdf".into(),
        /// where lspi.json and q.json are (pincer_approach_train writes them)
        policy_dir: String = "config/policies".into(),
        /// the policy a goal with an empty name uses: lspi or q
        default_policy: String = "lspi".into(),
        /// steps before a goal without its own budget gives up
        max_steps: u32 = 60,
        /// one hand step, m
        step_m: f64 = 0.01,
        /// the camera first goes this high above the board (the policies' training depth), m
        approach_height: f64 = 0.35,
        /// camera above the marker after the hand-off, m
        hover_height: f64 = 0.20,
        /// the board's top in the base frame, m (config/scene.yaml)
        board_plane_z: f64 = pincer_common::scene::Scene::defaults().board_plane_z,
        /// smaller markers are not used for the hand-off, px
        marker_min_side_px: f64 = 30.0,
        /// corrections after the hand-off: the marker measured again from the hover view (nearer, so its pose
        /// is better) and the camera moved by the residual, at most this often (0: none)
        hover_corrections: u32 = 2,
        /// a correction is made only when the hover view is further than this from the new target, m
        hover_tolerance_m: f64 = 0.001,
        /// frames without an object before "lost"
        lost_frames: u32 = 3,
        /// each step's duration asked of motion, sim s
        move_time_s: f64 = 0.15,
        /// wait after arriving before the frame that decides the next step, sim s
        settle_s: f64 = 0.1,
        /// longest wait for motion's answer or a fresh frame, sim s
        wait_timeout_s: f64 = 10.0,
    }
}

impl ApproachConfig {
    /// Parameters fixed at start-up: the robot, the policies' files (loaded at start-up) and the scene's shared
    /// board plane. The others may be set while the node runs and apply from the next approach.
    pub const READ_ONLY: [&'static str; 3] = ["urdf", "policy_dir", "board_plane_z"];
}

impl pincer_common::config::Validate for ApproachConfig {
    fn validate(&self) -> Result<(), String> {
        use pincer_common::config::{non_negative, one_of, positive};
        positive(&[
            ("step_m", self.step_m),
            ("approach_height", self.approach_height),
            ("hover_height", self.hover_height),
            ("move_time_s", self.move_time_s),
            ("wait_timeout_s", self.wait_timeout_s),
        ])?;
        non_negative(&[("settle_s", self.settle_s), ("hover_tolerance_m", self.hover_tolerance_m)])?;
        if !self.board_plane_z.is_finite() {
            return Err(format!("board_plane_z must be finite, got {}", self.board_plane_z));
        }
        one_of("default_policy", &self.default_policy, &["lspi", "q"])?;
        if self.max_steps == 0 {
            return Err("max_steps must be >= 1".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::mdp::rollout;
    use super::policy::{Learned, FORMAT};
    use super::*;
    use rand::{Rng, SeedableRng};

    fn success(mdp: &Mdp, mut act: impl FnMut((f64, f64)) -> Action, n: usize) -> (f64, usize) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
        let mut steps = vec![];
        let mut ok = 0;
        for _ in 0..n {
            let s = mdp.random_state(&mut rng);
            let e = rollout(mdp, s, &mut act, &mut rng);
            if e.reached {
                ok += 1;
                steps.push(e.steps);
            }
        }
        steps.sort();
        (ok as f64 / n as f64, steps.get(steps.len() * 95 / 100).copied().unwrap_or(usize::MAX))
    }

    #[test]
    fn trained_policies_reach_the_goal_and_beat_random() {
        let mdp = Mdp::pincer_default();
        let q = qlearning::train(&mdp, qlearning::QParams::default());
        let l = lspi::train(&mdp, lspi::LspiParams::default());
        let (sq, pq) = success(&mdp, |s| q.greedy(s), 1000);
        let (sl, pl) = success(&mdp, |s| l.greedy(s), 1000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (sr, _) = success(&mdp, |_| ACTIONS[rng.gen_range(0..4)], 1000);
        // LSPI is Pincer's default policy (target: 99 % within 60 steps); tabular Q-learning on 100 x 36 bins
        // reaches about 95-98 % in 20000 episodes (the failures are loops in coarse far-away bins)
        assert!(sl >= 0.99 && pl <= 60, "LSPI: {sl} success, p95 {pl} steps");
        assert!(sq >= 0.90 && pq <= 60, "Q-learning: {sq} success, p95 {pq} steps");
        assert!(sr < 0.2 && sq > sr + 0.5 && sl > sr + 0.5, "random {sr}");
    }

    /// The committed policies (what the node loads) are what the default training produces.
    #[test]
    fn committed_policies_are_current() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/policies");
        let mdp = Mdp::pincer_default();
        let q = Policy::load(&dir.join("q.json")).unwrap();
        let fresh = qlearning::train(&mdp, qlearning::QParams::default());
        if let Learned::Q(t) = &q.learned {
            let first = t.q.iter().zip(&fresh.q).position(|(a, b)| a != b);
            assert!(
                first.is_none(),
                "q.json differs from a fresh training at entry {first:?}: {:?} vs {:?}; params {:?} vs {:?}",
                first.map(|i| t.q[i]),
                first.map(|i| fresh.q[i]),
                t.params,
                fresh.params
            );
        }
        assert_eq!(q.learned, Learned::Q(fresh), "rerun pincer_approach_train");
        let l = Policy::load(&dir.join("lspi.json")).unwrap();
        assert_eq!(l.learned, Learned::Lspi(lspi::train(&mdp, lspi::LspiParams::default())), "rerun pincer_approach_train");
        assert_eq!((q.mdp, l.mdp), (mdp, mdp));
    }

    #[test]
    fn training_is_deterministic_and_saved_policies_act_the_same() {
        let mdp = Mdp::pincer_default();
        let p = qlearning::QParams { iterations: 3000, ..Default::default() };
        let (a, b) = (qlearning::train(&mdp, p), qlearning::train(&mdp, p));
        assert_eq!(a, b);
        let c = qlearning::train(&mdp, qlearning::QParams { seed: 2, ..p });
        assert_ne!(a, c);
        let dir = std::env::temp_dir().join(format!("pincer_policy_{}", std::process::id()));
        let l = lspi::train(&mdp, lspi::LspiParams::default());
        for learned in [Learned::Q(a), Learned::Lspi(l)] {
            let pol = Policy { format: FORMAT.into(), mdp, learned, train_seconds: 0.0 };
            let path = dir.join("p.json");
            pol.save(&path).unwrap();
            let back = Policy::load(&path).unwrap();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            for _ in 0..2000 {
                let s = mdp.random_state(&mut rng);
                assert_eq!(pol.act(s), back.act(s));
            }
        }
        std::fs::write(dir.join("bad.json"), b"{}").unwrap();
        assert!(Policy::load(&dir.join("bad.json")).is_err());
        assert!(Policy::load(&dir.join("missing.json")).is_err());
        let _ = std::fs::remove_dir_all(dir);
    }
}
