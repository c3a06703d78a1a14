//! The grasp planner in the trial: the gripper's heights for the object's (parallax) height, and the memory
//! of grasps that failed, so that a retry on an object that did not move takes the next distinct grasp.
use grasp_planner::{Plan, PlannerParams, P2};

/// The gripper's heights in a grasp, m above the board for the TCP (the point between the fingertip pads).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripHeights {
    /// the grasp, the pre-grasp above it, and the lift's end, for a flat object
    pub grasp: f64,
    pub pregrasp: f64,
    pub lift: f64,
    /// how far each finger reaches above the TCP (to the palm) and below it (to the fingertips)
    pub finger_above_tcp: f64,
    pub tip_below_tcp: f64,
    /// the room kept between the palm or the fingertips and the object's top
    pub clearance: f64,
}

impl GripHeights {
    /// The heights for an object `height` m tall (None: not measured, the flat object's): the grasp low on
    /// the object, raised only as far as the palm needs to clear the top; the pre-grasp with the fingertips
    /// above the top; the lift the same distance above the grasp as for a flat object.
    pub fn for_object(&self, height: Option<f64>) -> (f64, f64, f64) {
        let h = height.filter(|h| h.is_finite()).unwrap_or(0.0).max(0.0);
        let grasp = self.grasp.max(h - self.finger_above_tcp + self.clearance);
        let pregrasp = self.pregrasp.max(h + self.tip_below_tcp + self.clearance).max(grasp);
        (grasp, pregrasp, grasp + (self.lift - self.grasp))
    }
}

/// Grasps that failed on the object where it lay then (centre, closing angle), forgotten once it moves.
#[derive(Debug, Default, Clone)]
pub struct FailedGrasps {
    at: Option<P2>,
    failed: Vec<(P2, f64)>,
}

impl FailedGrasps {
    /// The failed grasps that still apply to an object whose centre of area is now `centroid`: all of them
    /// while it stayed within `moved` m of where they failed, none after it moved.
    pub fn for_object(&mut self, centroid: P2, moved: f64) -> &[(P2, f64)] {
        if let Some(a) = self.at {
            if (a[0] - centroid[0]).hypot(a[1] - centroid[1]) > moved {
                self.failed.clear();
                self.at = None;
            }
        }
        &self.failed
    }

    pub fn record(&mut self, centroid: P2, center: P2, angle: f64) {
        self.at = Some(centroid);
        self.failed.push((center, angle));
    }

    pub fn len(&self) -> usize {
        self.failed.len()
    }
    pub fn is_empty(&self) -> bool {
        self.failed.is_empty()
    }
}

/// What a plan offers the next attempt.
#[derive(Debug, PartialEq)]
pub enum Choice<'a> {
    /// the best grasp distinct from every failed one, and its rank in the plan (0 = best)
    Grasp(&'a grasp_planner::Grasp, usize),
    /// no grasp fits at all
    NoGrasp,
    /// grasps fit, but every distinct one already failed here
    Exhausted,
}

pub fn choose<'a>(plan: &'a Plan, failed: &[(P2, f64)], p: &PlannerParams) -> Choice<'a> {
    if plan.grasps.is_empty() {
        return Choice::NoGrasp;
    }
    match plan.next_distinct(failed, p) {
        Some((rank, g)) => Choice::Grasp(g, rank),
        None => Choice::Exhausted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_planner::{plan, shapes, Gripper, Scene};

    #[test]
    fn a_tall_object_is_gripped_below_its_top_with_the_palm_clear_and_approached_from_above_it() {
        let g = GripHeights { grasp: 0.011, pregrasp: 0.10, lift: 0.10, finger_above_tcp: 0.08, tip_below_tcp: 0.01, clearance: 0.015 };
        assert_eq!(g.for_object(None), (0.011, 0.10, 0.10));
        assert_eq!(g.for_object(Some(0.03)), (0.011, 0.10, 0.10));
        let (grasp, pre, lift) = g.for_object(Some(0.15));
        assert!((grasp - 0.085).abs() < 1e-9 && grasp < 0.15, "{grasp}");
        assert!(grasp + g.finger_above_tcp >= 0.15 + g.clearance - 1e-9, "the palm clears the top");
        assert!(pre - g.tip_below_tcp >= 0.15 + g.clearance - 1e-9, "the fingertips pass over the top");
        assert!((lift - grasp - 0.089).abs() < 1e-9);
        assert_eq!(g.for_object(Some(f64::NAN)), g.for_object(None));
    }

    #[test]
    fn a_retry_on_an_unmoved_object_takes_the_next_distinct_grasp_and_a_moved_one_starts_over() {
        let pp = PlannerParams::default();
        let pl = plan(&Scene { object: shapes::rect([0.0, 0.0], 0.15, 0.02, 0.0), ..Default::default() }, &Gripper::default(), &pp).unwrap();
        let mut failed = FailedGrasps::default();
        let Choice::Grasp(g1, 0) = choose(&pl, failed.for_object(pl.centroid, 0.005), &pp) else { panic!() };
        failed.record(pl.centroid, g1.center, g1.angle);
        let Choice::Grasp(g2, r2) = choose(&pl, failed.for_object(pl.centroid, 0.005), &pp) else { panic!() };
        assert!(r2 > 0);
        let d = (g2.center[0] - g1.center[0]).hypot(g2.center[1] - g1.center[1]);
        assert!(d >= 0.01 || grasp_planner::half_turn_error(g1.angle, g2.angle).to_degrees() >= 20.0);
        // every grasp failed: exhausted; then the object moves 2 cm: the best grasp again
        for g in &pl.grasps {
            failed.record(pl.centroid, g.center, g.angle);
        }
        assert_eq!(choose(&pl, failed.for_object(pl.centroid, 0.005), &pp), Choice::Exhausted);
        assert!(matches!(choose(&pl, failed.for_object([0.02, 0.0], 0.005), &pp), Choice::Grasp(_, 0)));
        assert!(failed.is_empty());
        let none = plan(&Scene { object: shapes::disc([0.0, 0.0], 0.05, 32), ..Default::default() }, &Gripper::default(), &pp).unwrap();
        assert_eq!(choose(&none, &[], &pp), Choice::NoGrasp);
    }
}
