//! Small statistics shared by the nodes and their tools.

/// Median of a non-empty slice (NaN-free); the mean of the two middle values for an even length.
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}
