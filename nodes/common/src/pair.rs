//! Messages of two streams matched by their header stamp (a camera frame and the observation made of it).
use std::collections::BTreeMap;

/// Each stamp's A and B come out together once both have arrived. At most `keep` unmatched stamps wait on
/// each side (the oldest are dropped), and a match drops everything older than it (those frames are stale).
pub struct StampPairs<A, B> {
    a: BTreeMap<i64, A>,
    b: BTreeMap<i64, B>,
    keep: usize,
}

impl<A, B> StampPairs<A, B> {
    pub fn new(keep: usize) -> Self {
        StampPairs { a: BTreeMap::new(), b: BTreeMap::new(), keep: keep.max(1) }
    }

    pub fn push_a(&mut self, stamp: i64, a: A) -> Option<(A, B)> {
        self.a.insert(stamp, a);
        self.take(stamp)
    }

    pub fn push_b(&mut self, stamp: i64, b: B) -> Option<(A, B)> {
        self.b.insert(stamp, b);
        self.take(stamp)
    }

    /// Drops every waiting message (the clock ran back: their stamps would outrank every new one).
    pub fn clear(&mut self) {
        self.a.clear();
        self.b.clear();
    }

    pub fn waiting(&self) -> usize {
        self.a.len() + self.b.len()
    }

    fn take(&mut self, t: i64) -> Option<(A, B)> {
        while self.a.len() > self.keep {
            self.a.pop_first();
        }
        while self.b.len() > self.keep {
            self.b.pop_first();
        }
        if !(self.a.contains_key(&t) && self.b.contains_key(&t)) {
            return None;
        }
        let pair = (self.a.remove(&t).unwrap(), self.b.remove(&t).unwrap());
        self.a.retain(|&k, _| k > t);
        self.b.retain(|&k, _| k > t);
        Some(pair)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_by_stamp_in_any_order_and_drops_stale_ones() {
        let mut p = StampPairs::<&str, u32>::new(3);
        assert_eq!(p.push_a(10, "img10"), None);
        assert_eq!(p.push_a(20, "img20"), None);
        assert_eq!(p.push_b(20, 20), Some(("img20", 20)));
        // frame 10 is older than the match: gone
        assert_eq!(p.push_b(10, 10), None);
        assert_eq!(p.waiting(), 1);
        // the bound: only the 3 newest unmatched stamps wait
        for t in 30..40 {
            p.push_a(t, "x");
        }
        assert_eq!(p.waiting(), 3 + 1);
        assert_eq!(p.push_b(39, 39), Some(("x", 39)));
        assert_eq!(p.waiting(), 0);
    }
}
