//! Frames a node never saw: the camera publishes at `camera_hz` (config/scene.yaml) in sim time, so a gap
//! between the stamps of two frames a node received counts the frames in between as missed (the node was
//! too slow and its reader queue overwrote them, or the transport lost them). Each perception node reports
//! the counts on /diagnostics.

/// Counts received and missed frames from their stamps (nanoseconds of sim time).
#[derive(Debug, Clone)]
pub struct FrameGaps {
    period_ns: i64,
    last: Option<i64>,
    /// frames seen
    pub received: u64,
    /// frames between two seen ones that never arrived
    pub missed: u64,
    reported: u64,
}

impl FrameGaps {
    /// `camera_hz` is the camera's rate in sim time; a rate that is not positive and finite counts nothing missed.
    pub fn new(camera_hz: f64) -> FrameGaps {
        let period_ns = if camera_hz.is_finite() && camera_hz > 0.0 { (1e9 / camera_hz).round() as i64 } else { 0 };
        FrameGaps { period_ns, last: None, received: 0, missed: 0, reported: 0 }
    }

    /// Notes a received frame; returns how many frames before it were missed. A stamp that is not newer than
    /// the last (the simulator restarted, a bag looped) starts the count again from it.
    pub fn observe(&mut self, stamp_ns: i64) -> u64 {
        self.received += 1;
        let missed = match self.last {
            Some(prev) if self.period_ns > 0 && stamp_ns > prev => {
                // half a period of slack for stamps rounded to the physics step
                ((stamp_ns - prev + self.period_ns / 2) / self.period_ns - 1).max(0) as u64
            }
            _ => 0,
        };
        self.last = Some(stamp_ns);
        self.missed += missed;
        missed
    }

    /// Frames missed since the last call (for a diagnostics period's level).
    pub fn missed_since_last_report(&mut self) -> u64 {
        let n = self.missed - self.reported;
        self.reported = self.missed;
        n
    }

    /// For a diagnostics period: the warning when frames were missed since the last report, else None.
    pub fn warning(&mut self) -> Option<String> {
        match self.missed_since_last_report() {
            0 => None,
            n => Some(format!(
                "not keeping up with the camera: {n} frames missed since the last report ({} of {} in all)",
                self.missed,
                self.missed + self.received
            )),
        }
    }

    /// The diagnostics values: `frames_received`, `frames_missed`.
    pub fn values(&self) -> [(&'static str, String); 2] {
        [("frames_received", self.received.to_string()), ("frames_missed", self.missed.to_string())]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    const MS: i64 = 1_000_000;

    #[test]
    fn counts_the_frames_between_two_seen_ones() {
        let mut g = FrameGaps::new(10.0);
        assert_eq!(g.observe(100 * MS), 0);
        assert_eq!(g.observe(200 * MS), 0);
        assert_eq!(g.observe(500 * MS), 2);
        // a stamp a little off the grid (physics steps of 1/240 s) still counts whole frames
        assert_eq!(g.observe(604 * MS), 0);
        assert_eq!(g.observe(896 * MS), 2);
        assert_eq!((g.received, g.missed), (5, 4));
        assert_eq!(g.missed_since_last_report(), 4);
        assert_eq!(g.missed_since_last_report(), 0);
    }

    #[test]
    fn a_stamp_going_back_restarts_and_a_bad_rate_counts_nothing() {
        let mut g = FrameGaps::new(10.0);
        g.observe(5_000 * MS);
        assert_eq!(g.observe(100 * MS), 0);
        assert_eq!(g.observe(200 * MS), 0);
        for hz in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut g = FrameGaps::new(hz);
            g.observe(0);
            assert_eq!(g.observe(10_000 * MS), 0, "{hz}");
        }
    }
}
