//! Which /clock samples a node believes. The simulator's clock moves forward in steps of `1 / clock_hz` of sim
//! time (8.3 ms at 120 Hz); anything else on /clock is a damaged or forged message, or a new simulator starting again from
//! 0. A sample is taken when it is at most `MAX_CLOCK_STEP_NS` ahead of the last one taken and not behind it;
//! a sample off that line is held back, and taken only once `RESTART_AGREE` samples in a row agree with it
//! (each a small step ahead of the one before): a restarted simulator's clock, which carries on from there.
//! A forged time in the far future, or in the past, is refused, and counted.

/// Largest forward step of sim time between two /clock samples that is taken at once.
pub const MAX_CLOCK_STEP_NS: i64 = 1_000_000_000;
/// Samples in a row, each a small step after the one before, that make a clock off the current line believed
/// (0.17 s of sim time at 120 Hz: a new simulator).
pub const RESTART_AGREE: u32 = 20;

#[derive(Debug, Default, Clone)]
pub struct ClockFilter {
    last: Option<i64>,
    /// the line a run of off-line samples follows: its newest time and its length
    other: Option<(i64, u32)>,
    /// samples refused so far
    pub refused: u64,
    /// times the clock was taken from a new line (a simulator restarted)
    pub restarts: u64,
}

fn on_line(prev: i64, t: i64) -> bool {
    t >= prev && t - prev <= MAX_CLOCK_STEP_NS
}

impl ClockFilter {
    /// Whether to take the sample `t` (nanoseconds of sim time) as the clock's time.
    pub fn accept(&mut self, t: i64) -> bool {
        if t < 0 {
            self.refused += 1;
            return false;
        }
        match self.last {
            Some(l) if !on_line(l, t) => {
                let run = match self.other {
                    Some((o, n)) if on_line(o, t) => n + 1,
                    _ => 1,
                };
                if run >= RESTART_AGREE {
                    self.last = Some(t);
                    self.other = None;
                    self.restarts += 1;
                    true
                } else {
                    self.other = Some((t, run));
                    self.refused += 1;
                    false
                }
            }
            _ => {
                self.last = Some(t);
                self.other = None;
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    const MS: i64 = 1_000_000;

    fn feed(f: &mut ClockFilter, from_ms: i64, n: i64) -> Vec<bool> {
        (0..n).map(|i| f.accept((from_ms + 10 * i) * MS)).collect()
    }

    #[test]
    fn steps_forward_are_taken_and_forged_times_refused() {
        let mut f = ClockFilter::default();
        assert!(feed(&mut f, 5_000, 10).iter().all(|&a| a));
        assert!(!f.accept(4_000_000 * MS)); // far future
        assert!(!f.accept(1_000 * MS)); // the past
        assert!(!f.accept(-5));
        assert!(f.accept(5_100 * MS)); // the real clock goes on
        assert!(f.accept(5_100 * MS)); // a repeat is not a step back
        assert!(f.accept(5_900 * MS)); // a gap up to MAX_CLOCK_STEP_NS (a lost burst)
        assert_eq!((f.refused, f.restarts), (3, 0));
    }

    #[test]
    fn a_restarted_simulator_is_believed_after_it_agrees_with_itself() {
        let mut f = ClockFilter::default();
        feed(&mut f, 60_000, 5);
        let got = feed(&mut f, 0, RESTART_AGREE as i64 + 3);
        assert!(got[..RESTART_AGREE as usize - 1].iter().all(|&a| !a), "{got:?}");
        assert!(got[RESTART_AGREE as usize - 1..].iter().all(|&a| a), "{got:?}");
        assert_eq!(f.restarts, 1);
        // forged samples scattered between real ones never make a line of their own
        let mut f = ClockFilter::default();
        feed(&mut f, 1_000, 1);
        for i in 0..200i64 {
            assert!(!f.accept((1_000_000 + 7_919 * i * (i % 2 * 2 - 1)).abs() * MS));
            assert!(f.accept((1_000 + 10 * (i + 1)) * MS));
        }
        assert_eq!(f.restarts, 0);
    }
}
