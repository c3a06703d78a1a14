//! Which object of a cluttered view to pick first: every object in view is planned with the others as the
//! fingers' obstacles, and the objects are ranked easiest first: an object alone on the board with a grasp,
//! then one that crosses the board's edge, then a blob of objects that touch (a grasp there may lift two),
//! each class by its best grasp's score; then the objects asked to be picked last (a pick failed on them);
//! objects with no grasp come last, with the planner's reason.
use grasp_planner::Plan;
use pincer_common::msg::pincer::DetectedObject;

/// One object in view (contour's /pincer/objects entry).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Seen {
    pub id: u32,
    /// DetectedObject's STATUS_OK, STATUS_TOUCHES_EDGE or STATUS_TOUCHING
    pub status: u8,
    pub centroid: (f64, f64),
    pub area: f64,
    /// the outline, pixels
    pub contour: Vec<(f64, f64)>,
}

impl Seen {
    pub fn from_msg(o: &DetectedObject) -> Seen {
        Seen {
            id: o.id,
            status: o.status,
            centroid: (o.centroid_u, o.centroid_v),
            area: o.area_px,
            contour: o.contour.iter().map(|q| (q.x as f64, q.y as f64)).collect(),
        }
    }
}

/// One object's place in the order.
#[derive(Debug, Clone, PartialEq)]
pub struct Ranked {
    pub id: u32,
    /// 0 alone, 1 crossing the board's edge, 2 touching another object, 3 asked to be picked last, 4 no grasp
    pub class: u8,
    /// the best grasp's score (NaN without one)
    pub score: f64,
    pub grasps: usize,
    /// why it ranks where it does
    pub why: String,
}

impl Ranked {
    pub fn graspable(&self) -> bool {
        self.grasps > 0
    }
}

/// Ranks `objects` easiest first; `plan(i)` plans object `i` with every other object as an obstacle;
/// `last[i]`: object `i` is to be picked only after every other object with a grasp.
pub fn rank(objects: &[Seen], last: &[bool], mut plan: impl FnMut(usize) -> Result<Plan, String>) -> Vec<Ranked> {
    let mut out: Vec<Ranked> = objects
        .iter()
        .enumerate()
        .map(|(i, o)| match plan(i) {
            Ok(pl) if !pl.grasps.is_empty() => {
                let (class, what) = match o.status {
                    _ if last.get(i).copied().unwrap_or(false) => (3, "asked to be picked last"),
                    DetectedObject::STATUS_TOUCHES_EDGE => (1, "crosses the board's edge"),
                    DetectedObject::STATUS_TOUCHING => (2, "touches another object"),
                    _ => (0, "alone"),
                };
                let score = pl.grasps[0].score;
                Ranked { id: o.id, class, score, grasps: pl.grasps.len(), why: format!("{what}, best grasp {score:.2} of {}", pl.grasps.len()) }
            }
            Ok(pl) => Ranked { id: o.id, class: 4, score: f64::NAN, grasps: 0, why: format!("no grasp: {}", pl.summary()) },
            Err(e) => Ranked { id: o.id, class: 4, score: f64::NAN, grasps: 0, why: format!("not planned: {e}") },
        })
        .collect();
    // stable: equal classes and scores keep contour's order (largest first)
    out.sort_by(|a, b| a.class.cmp(&b.class).then(b.score.total_cmp(&a.score).then(std::cmp::Ordering::Equal)));
    out
}

/// The order in one line: `id (why); ...`.
pub fn summary(ranked: &[Ranked]) -> String {
    ranked.iter().map(|r| format!("{} ({})", r.id, r.why)).collect::<Vec<_>>().join("; ")
}

/// The object nearest `p` of `points` (one per object, on the board plane), as an index.
pub fn nearest(points: &[Option<[f64; 2]>], p: [f64; 2]) -> Option<usize> {
    points.iter().enumerate().filter_map(|(i, q)| q.map(|q| (i, (q[0] - p[0]).hypot(q[1] - p[1])))).min_by(|a, b| a.1.total_cmp(&b.1)).map(|(i, _)| i)
}

/// Which objects a pick failed on, from the points `pick_last` gives (where each failed pick's last attempt
/// gripped, board plane) and each object's outline on the board plane (None: not on it). A point marks the
/// object whose outline holds it or, when none does, the object nearest it within `reach` (a failed close or
/// lift can push its object that far off the point: the open jaws' gap). One object per point, so a
/// neighbour of a pushed object is not marked as well.
pub fn picked_last(outlines: &[Option<Vec<[f64; 2]>>], points: &[[f64; 2]], reach: f64) -> Vec<bool> {
    let mut last = vec![false; outlines.len()];
    for &p in points {
        let near = outlines
            .iter()
            .enumerate()
            .filter_map(|(i, o)| o.as_ref().map(|o| (i, grasp_planner::distance_to(o, p))))
            .filter(|(_, d)| *d <= reach)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = near {
            last[i] = true;
        }
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_planner::{Gripper, PlannerParams, Scene};

    /// A w x h m rectangle centred at (x, y), as outline points.
    fn rect(x: f64, y: f64, w: f64, h: f64) -> Vec<[f64; 2]> {
        vec![[x - w / 2.0, y - h / 2.0], [x + w / 2.0, y - h / 2.0], [x + w / 2.0, y + h / 2.0], [x - w / 2.0, y + h / 2.0]]
    }

    fn seen(id: u32, status: u8) -> Seen {
        Seen { id, status, ..Default::default() }
    }

    /// Plans each of `outlines` with the others as obstacles, as grasp_exec does on the board plane.
    fn ranked(outlines: &[Vec<[f64; 2]>], status: &[u8]) -> Vec<Ranked> {
        ranked_last(outlines, status, &[])
    }

    fn ranked_last(outlines: &[Vec<[f64; 2]>], status: &[u8], last: &[bool]) -> Vec<Ranked> {
        let objects: Vec<Seen> = (0..outlines.len()).map(|i| seen(i as u32 + 1, status[i])).collect();
        let g = Gripper::default();
        rank(&objects, last, |i| {
            let obstacles = outlines.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, o)| o.clone()).collect();
            grasp_planner::plan(&Scene { object: outlines[i].clone(), obstacles, workspace: None, priors: vec![] }, &g, &PlannerParams::default())
                .map_err(|e| e.to_string())
        })
    }

    #[test]
    fn a_free_object_comes_before_one_hemmed_in_and_one_too_wide_comes_last() {
        let ok = DetectedObject::STATUS_OK;
        let jaws = Gripper::default().open_gap;
        // 1: a block wider than the jaws every way; 2: a bar with a small part (3) close beside its middle, so
        // that only grasps off its centre are left; 4: the same bar alone
        let outlines =
            vec![rect(0.0, 0.0, jaws * 1.6, jaws * 1.6), rect(0.3, 0.0, 0.12, 0.03), rect(0.3, 0.035, 0.03, 0.02), rect(0.6, 0.0, 0.12, 0.03)];
        let r = ranked(&outlines, &[ok; 4]);
        let order: Vec<u32> = r.iter().map(|x| x.id).collect();
        assert_eq!(*order.last().unwrap(), 1, "{}", summary(&r));
        assert!(!r.last().unwrap().graspable() && r.last().unwrap().why.starts_with("no grasp"), "{}", summary(&r));
        assert!(r[..3].iter().all(|x| x.graspable()), "{}", summary(&r));
        let pos = |id| order.iter().position(|&x| x == id).unwrap();
        assert!(pos(4) < pos(2), "the free bar first: {}", summary(&r));
    }

    #[test]
    fn a_failed_pick_marks_its_object_even_after_it_was_pushed_off_the_point() {
        // a spans x -20..20 mm, b 50..90 mm
        let (a, b) = (rect(0.0, 0.0, 0.04, 0.03), rect(0.07, 0.0, 0.04, 0.03));
        let reach = Gripper::default().open_gap;
        let both = [Some(a), Some(b.clone())];
        assert_eq!(picked_last(&both, &[[0.0, 0.0]], reach), vec![true, false], "the object under the point");
        assert_eq!(picked_last(&both, &[[0.0, 0.03]], reach), vec![true, false], "pushed 15 mm off the point");
        assert_eq!(picked_last(&both, &[[0.025, 0.0]], reach), vec![true, false], "one object per point, the nearer");
        assert_eq!(picked_last(&both, &[[0.0, 0.2]], reach), vec![false, false], "nothing within the jaws' reach");
        assert_eq!(picked_last(&[None, Some(b)], &[[0.0, 0.0]], reach), vec![false, true], "its object gone, the one 50 mm off");
        assert_eq!(picked_last(&both, &[], reach), vec![false, false]);
    }

    #[test]
    fn touching_and_edge_objects_rank_after_free_ones_whatever_their_scores() {
        let outlines = vec![rect(0.0, 0.0, 0.04, 0.03), rect(0.3, 0.0, 0.04, 0.03), rect(0.6, 0.0, 0.04, 0.03)];
        let r = ranked(&outlines, &[DetectedObject::STATUS_TOUCHING, DetectedObject::STATUS_TOUCHES_EDGE, DetectedObject::STATUS_OK]);
        assert_eq!(r.iter().map(|x| x.id).collect::<Vec<_>>(), vec![3, 2, 1], "{}", summary(&r));
        assert!(r.iter().all(|x| x.graspable()));
    }

    #[test]
    fn an_object_asked_to_be_picked_last_comes_after_every_other_with_a_grasp() {
        let jaws = Gripper::default().open_gap;
        let outlines = vec![rect(0.0, 0.0, 0.04, 0.03), rect(0.3, 0.0, 0.06, 0.02), rect(0.6, 0.0, jaws * 1.6, jaws * 1.6)];
        let ok = DetectedObject::STATUS_OK;
        let r = ranked_last(&outlines, &[DetectedObject::STATUS_TOUCHING, ok, ok], &[false, true, false]);
        assert_eq!(r.iter().map(|x| x.id).collect::<Vec<_>>(), vec![1, 2, 3], "{}", summary(&r));
        assert!(r[1].why.contains("picked last") && r[1].graspable(), "{}", summary(&r));
    }

    #[test]
    fn nearest_skips_objects_that_do_not_project() {
        assert_eq!(nearest(&[Some([0.0, 0.0]), None, Some([0.1, 0.0])], [0.09, 0.0]), Some(2));
        assert_eq!(nearest(&[None], [0.0, 0.0]), None);
    }
}
