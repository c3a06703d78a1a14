//! The approach MDP and its transition model.
//!
//! * **State** s = (c_u - u, c_v - v): from the object's centroid (u, v) to the image centre (c_u, c_v), px.
//! * **Actions**: the hand steps `step_m` (1 cm) forward (+x of base), back (-x), left (+y), right (-y).
//! * **Transition model** (pinhole, camera looking straight down from depth Z with its image x axis at yaw
//!   psi in base): a hand step d shifts the object's image by -(f/Z) R^T d, so the state changes by
//!   +(f/Z) (d . x_cam, d . y_cam). At Pincer's default view (psi = 90 deg) a step forward adds
//!   f/Z x 0.01 px to s_v: 12.3 px at Z = 0.35 m with f = 428.9 px. Optional Gaussian noise (px).
//! * **Reward**: -1 per step, +10 on reaching the goal |s| <= `goal_px` (10 px: axis steps of 12.3 px can
//!   always land within step/sqrt(2) = 8.7 px of the centre, not always within 8). Discount `gamma` 0.95.
//! * **Leaving the view**: in training, a step that would take the centroid out of the image leaves it at
//!   the border with reward `out_reward` (-5); in evaluation (and on the robot) it ends the episode as a
//!   failure. Two earlier designs failed, measured: a terminal -10 made walking out of view the better
//!   choice from far starts (a 25-step walk is worth -11.7; a quarter of the Q-learning episodes left the
//!   view), and a terminal -100 dominated LSPI's linear fit so much that its greedy policy pointed away
//!   from the centre (1 % success).
//! * **Shaping**: training rewards add gamma Phi(s') - Phi(s) with Phi = -(axis steps to go), which keeps
//!   the optimal policy (Ng et al. 1999) and gives every step a signal. Without it LSPI's greedy policy
//!   from a random-policy start reached the goal from 1-10 % of the starts and Q-learning 95-98 % (measured).
//! * **Episodes** start at a uniformly random centroid in the image and end at the goal, on leaving the
//!   view, or after `max_steps`.
use rand::Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Action {
    Forward,
    Back,
    Left,
    Right,
}

pub const ACTIONS: [Action; 4] = [Action::Forward, Action::Back, Action::Left, Action::Right];

impl Action {
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn name(self) -> &'static str {
        match self {
            Action::Forward => "forward",
            Action::Back => "back",
            Action::Left => "left",
            Action::Right => "right",
        }
    }
    /// The hand's step direction in base (x forward, y left).
    pub fn base_dir(self) -> (f64, f64) {
        match self {
            Action::Forward => (1.0, 0.0),
            Action::Back => (-1.0, 0.0),
            Action::Left => (0.0, 1.0),
            Action::Right => (0.0, -1.0),
        }
    }
}

/// Camera and step geometry: what a step does to the state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Model {
    pub fx: f64,
    pub fy: f64,
    /// depth of the object plane below the camera, m
    pub depth_m: f64,
    /// yaw of the camera's image x axis in base, rad (Pincer's default view: pi/2)
    pub yaw: f64,
    pub step_m: f64,
    /// standard deviation of the per-step noise on the state, px
    pub noise_px: f64,
}

impl Model {
    /// State change (px) of one step of `a`.
    pub fn delta(&self, a: Action) -> (f64, f64) {
        let (dx, dy) = a.base_dir();
        let (dx, dy) = (dx * self.step_m, dy * self.step_m);
        // image axes in base: x_cam = (cos, sin, 0), y_cam = z_cam x x_cam with z_cam = (0, 0, -1)
        let (xc, yc) = ((self.yaw.cos(), self.yaw.sin()), (self.yaw.sin(), -self.yaw.cos()));
        (self.fx / self.depth_m * (dx * xc.0 + dy * xc.1), self.fy / self.depth_m * (dx * yc.0 + dy * yc.1))
    }
    /// Pixels per step at this depth.
    pub fn step_px(&self) -> f64 {
        self.fx / self.depth_m * self.step_m
    }
}

/// The MDP: model plus image bounds, goal and reward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mdp {
    pub model: Model,
    pub width: f64,
    pub height: f64,
    pub goal_px: f64,
    pub max_steps: usize,
    pub gamma: f64,
    pub step_reward: f64,
    pub goal_reward: f64,
    pub out_reward: f64,
    /// potential-based shaping (Ng, Harada, Russell 1999): adds gamma Phi(s') - Phi(s) with
    /// Phi(s) = -(|s_u| + |s_v|) / step_px, the axis steps still to go; it leaves the optimal policy unchanged
    pub shaping: bool,
}

impl Mdp {
    /// Pincer's default camera (640x400, f = 428.9 px, image x along base +y) 0.35 m above the object.
    pub fn pincer_default() -> Mdp {
        Mdp {
            model: Model { fx: 428.9, fy: 428.9, depth_m: 0.35, yaw: std::f64::consts::FRAC_PI_2, step_m: 0.01, noise_px: 0.0 },
            width: 640.0,
            height: 400.0,
            goal_px: 10.0,
            max_steps: 60,
            gamma: 0.95,
            step_reward: -1.0,
            goal_reward: 10.0,
            out_reward: -5.0,
            shaping: true,
        }
    }
    /// Half extents of the state space: the centroid anywhere in the image.
    pub fn half(&self) -> (f64, f64) {
        (self.width / 2.0, self.height / 2.0)
    }
    pub fn is_goal(&self, s: (f64, f64)) -> bool {
        s.0.hypot(s.1) <= self.goal_px
    }
    pub fn in_view(&self, s: (f64, f64)) -> bool {
        let (hu, hv) = self.half();
        s.0.abs() <= hu && s.1.abs() <= hv
    }
    /// Where one step of `a` takes the state (unclamped: it may be out of view).
    pub fn next<R: Rng>(&self, s: (f64, f64), a: Action, rng: &mut R) -> (f64, f64) {
        let (du, dv) = self.model.delta(a);
        if self.model.noise_px > 0.0 {
            let k = self.model.noise_px * 12f64.sqrt(); // uniform noise with std noise_px
            return (s.0 + du + (rng.gen::<f64>() - 0.5) * k, s.1 + dv + (rng.gen::<f64>() - 0.5) * k);
        }
        (s.0 + du, s.1 + dv)
    }
    /// The shaping potential Phi(s) (0 without shaping).
    pub fn potential(&self, s: (f64, f64)) -> f64 {
        if self.shaping {
            -(s.0.abs() + s.1.abs()) / self.model.step_px()
        } else {
            0.0
        }
    }
    /// One training step of the model: next state (kept in view), reward, episode over.
    pub fn step<R: Rng>(&self, s: (f64, f64), a: Action, rng: &mut R) -> ((f64, f64), f64, bool) {
        let n = self.next(s, a, rng);
        let (n, r, done) = if self.is_goal(n) {
            (n, self.goal_reward, true)
        } else if !self.in_view(n) {
            let (hu, hv) = self.half();
            ((n.0.clamp(-hu, hu), n.1.clamp(-hv, hv)), self.out_reward, false)
        } else {
            (n, self.step_reward, false)
        };
        // the potential of a terminal state is 0 (keeps the shaping policy-invariant)
        let phi_n = if done { 0.0 } else { self.potential(n) };
        (n, r + self.gamma * phi_n - self.potential(s), done)
    }
    pub fn random_state<R: Rng>(&self, rng: &mut R) -> (f64, f64) {
        let (hu, hv) = self.half();
        (rng.gen_range(-hu..hu), rng.gen_range(-hv..hv))
    }
}

/// Result of running a policy from one start in the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Episode {
    pub reached: bool,
    pub steps: usize,
    pub final_error_px: f64,
}

/// Runs `choose` from `s` in the model until the goal, leaving the view (a failure), or `max_steps`.
pub fn rollout<R: Rng>(mdp: &Mdp, mut s: (f64, f64), mut choose: impl FnMut((f64, f64)) -> Action, rng: &mut R) -> Episode {
    if mdp.is_goal(s) {
        return Episode { reached: true, steps: 0, final_error_px: s.0.hypot(s.1) };
    }
    for k in 1..=mdp.max_steps {
        s = mdp.next(s, choose(s), rng);
        if mdp.is_goal(s) {
            return Episode { reached: true, steps: k, final_error_px: s.0.hypot(s.1) };
        }
        if !mdp.in_view(s) {
            return Episode { reached: false, steps: k, final_error_px: s.0.hypot(s.1) };
        }
    }
    Episode { reached: false, steps: mdp.max_steps, final_error_px: s.0.hypot(s.1) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_sizes_follow_the_pinhole_model() {
        let m = Mdp::pincer_default().model;
        assert!((m.step_px() - 428.9 * 0.01 / 0.35).abs() < 1e-12);
        // default view: image x = base +y, image y = base +x. Forward moves the camera over +x: the object's
        // image moves to -v, so s_v = c_v - v grows
        let (du, dv) = m.delta(Action::Forward);
        assert!(du.abs() < 1e-9 && (dv - m.step_px()).abs() < 1e-9, "{du} {dv}");
        let (du, dv) = m.delta(Action::Left);
        assert!((du - m.step_px()).abs() < 1e-9 && dv.abs() < 1e-9, "{du} {dv}");
    }

    #[test]
    fn greedy_oracle_reaches_the_goal() {
        let mdp = Mdp::pincer_default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        use rand::SeedableRng;
        // step against the larger state component
        let oracle = |s: (f64, f64)| {
            if s.0.abs() > s.1.abs() {
                if s.0 > 0.0 {
                    Action::Right
                } else {
                    Action::Left
                }
            } else if s.1 > 0.0 {
                Action::Back
            } else {
                Action::Forward
            }
        };
        for _ in 0..50 {
            let s = mdp.random_state(&mut rng);
            let e = rollout(&mdp, s, oracle, &mut rng);
            assert!(e.reached, "{s:?} {e:?}");
        }
    }
}
