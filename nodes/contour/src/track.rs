//! Ids for the objects on the board that stay the same from frame to frame while an object stays put.
//!
//! Each frame's blobs are matched to the tracks of the frames before. First the scene's common motion in the
//! image (the camera moving) is estimated: of the shifts that carry one earlier centroid onto one blob, at most
//! `max_shift_px` long, the one that brings the most earlier objects within `gate_px` of a blob (then the
//! smallest residual); every track's last centroid is moved by it before matching. Then a blob that holds the last
//! centroids of two or more tracks seen in the frame before is objects that touch (they were seen apart and
//! have merged, or one was pushed against another); it keeps the largest of their ids, and the others stay
//! alive inside it, so each gets its own id back when they part. (A track not seen in the frame before, e.g.
//! of an object taken away, takes no part: it would make a new object in its place look like a merge.) Then the remaining blobs and tracks are paired nearest first, within
//! `gate_px` and with areas within a factor of two. A blob left over starts a new id; a track left unseen for
//! more than `max_missed` frames is dropped. Ids are never reused.
use crate::Blob;

/// What the tracker says of one blob of a frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tracked {
    pub id: u32,
    /// the ids of every tracked object inside this blob when it holds more than one (touching), else empty
    pub touching_ids: Vec<u32>,
}

#[derive(Debug, Clone)]
struct Track {
    id: u32,
    centroid: (f64, f64),
    area: f64,
    missed: u32,
}

#[derive(Debug, Clone)]
pub struct Tracker {
    pub gate_px: f64,
    pub max_missed: u32,
    pub max_shift_px: f64,
    tracks: Vec<Track>,
    next_id: u32,
}

/// Even-odd test of a point against a closed polygon (its contour points in order).
fn inside(poly: &[(i32, i32)], p: (f64, f64)) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + n - 1) % n]);
        let (ax, ay, bx, by) = (a.0 as f64, a.1 as f64, b.0 as f64, b.1 as f64);
        if (ay > p.1) != (by > p.1) && p.0 < (bx - ax) * (p.1 - ay) / (by - ay) + ax {
            c = !c;
        }
    }
    c
}

impl Tracker {
    pub fn new(gate_px: f64, max_missed: u32, max_shift_px: f64) -> Tracker {
        Tracker { gate_px, max_missed, max_shift_px, tracks: vec![], next_id: 1 }
    }

    /// Whether `id` is a live track (seen within the last `max_missed` frames).
    pub fn alive(&self, id: u32) -> bool {
        self.tracks.iter().any(|t| t.id == id)
    }

    fn same_size(blob: &Blob, tr: &Track) -> bool {
        (0.5..=2.0).contains(&(blob.area / tr.area.max(1.0)))
    }

    /// The common image motion from the tracks seen in the frame before to `blobs` (see the module notes).
    /// Shifts are drawn from the `SHIFT_FROM` largest blobs and tracks only, and none is sought when nothing
    /// moved (every recent track within the gate of a blob): a view full of small blobs (a marker's cells)
    /// costs little.
    fn common_shift(&self, blobs: &[Blob]) -> (f64, f64) {
        const SHIFT_FROM: usize = 8;
        let mut recent: Vec<&Track> = self.tracks.iter().filter(|t| t.missed == 0).collect();
        recent.sort_by(|a, b| b.area.total_cmp(&a.area));
        let mut shifts = vec![(0.0, 0.0)];
        for b in blobs.iter().take(SHIFT_FROM) {
            for t in recent.iter().take(SHIFT_FROM) {
                let s = (b.centroid.0 - t.centroid.0, b.centroid.1 - t.centroid.1);
                if Self::same_size(b, t) && s.0.hypot(s.1) <= self.max_shift_px {
                    shifts.push(s);
                }
            }
        }
        let score = |s: &(f64, f64)| {
            let (mut n, mut residual) = (0usize, 0.0);
            for t in &recent {
                let best = blobs
                    .iter()
                    .filter(|b| Self::same_size(b, t))
                    .map(|b| (b.centroid.0 - t.centroid.0 - s.0).hypot(b.centroid.1 - t.centroid.1 - s.1))
                    .fold(f64::INFINITY, f64::min);
                if best <= self.gate_px {
                    n += 1;
                    residual += best;
                }
            }
            (n, residual)
        };
        let mut best = ((0.0, 0.0), score(&(0.0, 0.0)));
        if best.1 .0 == recent.len() {
            return (0.0, 0.0);
        }
        for s in &shifts[1..] {
            let sc = score(s);
            if sc.0 > best.1 .0 || (sc.0 == best.1 .0 && sc.1 < best.1 .1 - 1e-9) {
                best = (*s, sc);
            }
        }
        best.0
    }

    /// Forget every track (ids go on from where they were).
    pub fn clear(&mut self) {
        self.tracks.clear();
    }

    /// The ids of one frame's blobs, in the blobs' order.
    pub fn update(&mut self, blobs: &[Blob]) -> Vec<Tracked> {
        let mut out: Vec<Option<Tracked>> = vec![None; blobs.len()];
        let mut used = vec![false; self.tracks.len()];
        let shift = self.common_shift(blobs);
        for t in &mut self.tracks {
            t.centroid = (t.centroid.0 + shift.0, t.centroid.1 + shift.1);
        }
        // 1. merged blobs: two or more earlier objects' centroids inside one blob
        for (b, blob) in blobs.iter().enumerate() {
            let within: Vec<usize> = (0..self.tracks.len())
                .filter(|&t| !used[t] && self.tracks[t].missed == 0 && inside(&blob.contour, self.tracks[t].centroid))
                .collect();
            if within.len() < 2 {
                continue;
            }
            let keep = *within.iter().max_by(|&&x, &&y| self.tracks[x].area.total_cmp(&self.tracks[y].area)).unwrap();
            let mut ids: Vec<u32> = within.iter().map(|&t| self.tracks[t].id).collect();
            ids.sort_unstable();
            for &t in &within {
                used[t] = true;
                self.tracks[t].missed = 0;
            }
            out[b] = Some(Tracked { id: self.tracks[keep].id, touching_ids: ids });
        }
        // 2. one blob per track, nearest pairs first
        let mut pairs: Vec<(f64, usize, usize)> = vec![];
        for (b, blob) in blobs.iter().enumerate() {
            if out[b].is_some() {
                continue;
            }
            for (t, tr) in self.tracks.iter().enumerate() {
                let d = (blob.centroid.0 - tr.centroid.0).hypot(blob.centroid.1 - tr.centroid.1);
                if !used[t] && d <= self.gate_px && Self::same_size(blob, tr) {
                    pairs.push((d, b, t));
                }
            }
        }
        pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
        for (_, b, t) in pairs {
            if out[b].is_some() || used[t] {
                continue;
            }
            used[t] = true;
            let tr = &mut self.tracks[t];
            tr.centroid = blobs[b].centroid;
            tr.area = blobs[b].area;
            tr.missed = 0;
            out[b] = Some(Tracked { id: tr.id, touching_ids: vec![] });
        }
        // 3. tracks not seen age; blobs not matched start new ids
        for (t, tr) in self.tracks.iter_mut().enumerate() {
            if !used[t] {
                tr.missed += 1;
            }
        }
        let max_missed = self.max_missed;
        self.tracks.retain(|t| t.missed <= max_missed);
        out.into_iter()
            .enumerate()
            .map(|(b, o)| {
                o.unwrap_or_else(|| {
                    let id = self.next_id;
                    self.next_id = self.next_id.wrapping_add(1).max(1);
                    self.tracks.push(Track { id, centroid: blobs[b].centroid, area: blobs[b].area, missed: 0 });
                    Tracked { id, touching_ids: vec![] }
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(cx: i32, cy: i32, r: i32) -> Blob {
        Blob {
            area: (4 * r * r) as f64,
            centroid: (cx as f64, cy as f64),
            contour: vec![(cx - r, cy - r), (cx + r, cy - r), (cx + r, cy + r), (cx - r, cy + r)],
            ..Default::default()
        }
    }

    #[test]
    fn ids_stay_while_objects_stay_and_new_objects_get_new_ids() {
        let mut t = Tracker::new(20.0, 3, 0.0);
        let a = t.update(&[square(100, 100, 10), square(300, 100, 12)]);
        assert_eq!(a.iter().map(|x| x.id).collect::<Vec<_>>(), vec![1, 2]);
        // order of blobs changes (area ranking), small jitter: same ids
        let b = t.update(&[square(301, 101, 12), square(99, 100, 10)]);
        assert_eq!(b.iter().map(|x| x.id).collect::<Vec<_>>(), vec![2, 1]);
        // an object moved farther than the gate is a new one; the old id ages out
        let c = t.update(&[square(99, 100, 10), square(360, 100, 12)]);
        assert_eq!(c.iter().map(|x| x.id).collect::<Vec<_>>(), vec![1, 3]);
        for _ in 0..4 {
            t.update(&[square(99, 100, 10), square(360, 100, 12)]);
        }
        // id 2 is gone for good: a blob back at its place gets a fresh id
        let d = t.update(&[square(99, 100, 10), square(360, 100, 12), square(301, 101, 12)]);
        assert_eq!(d.iter().map(|x| x.id).collect::<Vec<_>>(), vec![1, 3, 4]);
    }

    #[test]
    fn objects_that_merge_are_reported_touching_and_part_with_their_ids() {
        let mut t = Tracker::new(20.0, 3, 0.0);
        t.update(&[square(100, 100, 10), square(130, 100, 10)]);
        let merged = t.update(&[Blob {
            area: 800.0,
            centroid: (115.0, 100.0),
            contour: vec![(88, 88), (142, 88), (142, 112), (88, 112)],
            ..Default::default()
        }]);
        assert_eq!(merged.len(), 1);
        assert_eq!(merged[0].touching_ids, vec![1, 2]);
        let apart = t.update(&[square(100, 100, 10), square(131, 100, 10)]);
        assert_eq!(apart, vec![Tracked { id: 1, touching_ids: vec![] }, Tracked { id: 2, touching_ids: vec![] }]);
    }

    #[test]
    fn an_object_gone_from_view_does_not_make_a_new_one_in_its_place_look_touching() {
        let mut t = Tracker::new(20.0, 10, 0.0);
        t.update(&[square(100, 100, 10)]);
        t.update(&[]);
        // a larger object now covers where the old one was, and is seen for a few frames: never "touching"
        for _ in 0..3 {
            let got = t.update(&[square(110, 100, 30)]);
            assert!(got[0].touching_ids.is_empty(), "{got:?}");
        }
    }

    #[test]
    fn ids_follow_objects_when_the_whole_view_shifts_farther_than_the_gate() {
        let mut t = Tracker::new(20.0, 3, 80.0);
        let scene = |dx: i32, dy: i32| [square(100 + dx, 100 + dy, 10), square(160 + dx, 110 + dy, 12), square(130 + dx, 200 + dy, 8)];
        let first: Vec<u32> = t.update(&scene(0, 0)).iter().map(|x| x.id).collect();
        // the camera moves: 35 px, then 70 px more, in two steps of the scene (objects 60-100 px apart)
        for (dx, dy) in [(35, 0), (70, 30), (40, -20)] {
            let got: Vec<u32> = t.update(&scene(dx, dy)).iter().map(|x| x.id).collect();
            assert_eq!(got, first, "shift ({dx}, {dy})");
        }
        // one object moves on its own while the view stays: its id goes, the others keep theirs
        let got: Vec<u32> = t.update(&[square(140, 80, 10), square(200, 90, 12), square(130, 260, 8)]).iter().map(|x| x.id).collect();
        assert_eq!(&got[..2], &first[..2]);
        assert_ne!(got[2], first[2]);
        // no shift beyond max_shift_px is believed
        let mut t = Tracker::new(20.0, 3, 30.0);
        let a = t.update(&scene(0, 0))[0].id;
        assert_ne!(t.update(&scene(50, 0))[0].id, a);
    }

    #[test]
    fn a_blob_of_very_different_size_is_not_the_same_object() {
        let mut t = Tracker::new(20.0, 3, 0.0);
        t.update(&[square(100, 100, 10)]);
        let got = t.update(&[square(100, 100, 30)]);
        assert_eq!(got[0].id, 2);
    }
}
