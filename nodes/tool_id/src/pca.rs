//! Exact PCA of images taken in their four flips, at a quarter of the cost of the plain Gram matrix.
//!
//! The training set is every image `x_i` in its four flips `f_k x_i` (k: none, rows reversed, columns reversed,
//! both). Flips are orthogonal involutions that commute, so with `K_k[i][j] = <x_i, f_k x_j>` (centred) the
//! Gram matrix of the 4n rows is `G[(i,a),(j,b)] = K_{a^b}[i][j]`. It splits by the four characters
//! `chi_c(k) = (-1)^popcount(c & k)` of the flip group: for each c, `M_c = sum_k chi_c(k) K_k` (n x n) has
//! eigenpairs (lambda, u) that are eigenpairs of G with eigenvector `w[(i,a)] = chi_c(a) u_i / 2`, and every
//! eigenpair of G is one of these. The pixel-space component is `v = sum_i u_i Y_c[i] / (2 sqrt(lambda))` with
//! `Y_c[i] = sum_k chi_c(k) f_k x_i`, and a training row's coordinate is `<f_a x_i, v> = chi_c(a) sqrt(lambda) u_i / 2`.
//! The mean of all flipped rows is flip-invariant, so centring commutes with the flips.
use nalgebra::{DMatrix, SymmetricEigen};
use pincer_common::linalg::{gemm, View};

/// Character of flip `k` (bit 0: rows reversed, bit 1: columns reversed) in representation `c`.
pub fn chi(c: usize, k: usize) -> f32 {
    if (c & k).count_ones().is_multiple_of(2) {
        1.0
    } else {
        -1.0
    }
}

/// `src` (h x w, row-major) flipped by `k` into `dst`.
pub fn flip_into(src: &[f32], h: usize, w: usize, k: usize, dst: &mut [f32]) {
    for y in 0..h {
        let sy = if k & 1 == 1 { h - 1 - y } else { y };
        let (s, d) = (&src[sy * w..(sy + 1) * w], &mut dst[y * w..(y + 1) * w]);
        if k & 2 == 2 {
            for (dv, sv) in d.iter_mut().zip(s.iter().rev()) {
                *dv = *sv;
            }
        } else {
            d.copy_from_slice(s);
        }
    }
}

pub struct FlipPca {
    /// the mean of every flipped image (h*w)
    pub mean: Vec<f32>,
    /// components, row after row (k x h*w), by decreasing variance; unit length
    pub vectors: Vec<f32>,
    /// each component's eigenvalue of the Gram matrix (variance times the number of rows)
    pub eigenvalues: Vec<f64>,
    /// coordinates of training row (i, a) = image i in flip a, at row 4 i + a (4n x k)
    pub coords: Vec<f32>,
}

/// The first `k` principal components of `n` images (h x w each, row after row in `images`) in their four flips.
pub fn fit(images: &[f32], n: usize, h: usize, w: usize, k: usize) -> FlipPca {
    let d = h * w;
    assert_eq!(images.len(), n * d, "images hold {} values, {n} of {h}x{w} need {}", images.len(), n * d);
    // mean over all 4n rows = the average of the plain mean's four flips
    let mut plain = vec![0f64; d];
    for im in images.chunks_exact(d) {
        for (m, v) in plain.iter_mut().zip(im) {
            *m += *v as f64;
        }
    }
    let plain: Vec<f32> = plain.iter().map(|v| (*v / n as f64) as f32).collect();
    let mut mean = vec![0f32; d];
    let mut tmp = vec![0f32; d];
    for f in 0..4 {
        flip_into(&plain, h, w, f, &mut tmp);
        for (m, v) in mean.iter_mut().zip(&tmp) {
            *m += v / 4.0;
        }
    }
    let centred: Vec<f32> = images.chunks_exact(d).flat_map(|im| im.iter().zip(&mean).map(|(v, m)| v - m)).collect();
    // Y_c = sum_f chi_c(f) F_f, each image's four flips made in one scratch buffer (not four flipped copies of
    // the whole set)
    let mut ys: Vec<Vec<f32>> = (0..4).map(|_| vec![0f32; n * d]).collect();
    let mut scratch = vec![0f32; 4 * d];
    for (i, src) in centred.chunks_exact(d).enumerate() {
        for (f, o) in scratch.chunks_exact_mut(d).enumerate() {
            flip_into(src, h, w, f, o);
        }
        for (c, y) in ys.iter_mut().enumerate() {
            let y = &mut y[i * d..(i + 1) * d];
            for (f, fl) in scratch.chunks_exact(d).enumerate() {
                let s = chi(c, f);
                for (yv, v) in y.iter_mut().zip(fl) {
                    *yv += s * v;
                }
            }
        }
    }
    let mut found: Vec<(f64, usize, Vec<f64>)> = vec![];
    for (c, y) in ys.iter().enumerate() {
        let mut m = vec![0f32; n * n];
        gemm(1.0, View::new(&centred, n, d), View::transposed(y, n, d), 0.0, &mut m);
        let sym = DMatrix::<f64>::from_fn(n, n, |i, j| 0.5 * (m[i * n + j] as f64 + m[j * n + i] as f64));
        let e = SymmetricEigen::new(sym);
        for (j, &lambda) in e.eigenvalues.iter().enumerate() {
            let mut u: Vec<f64> = e.eigenvectors.column(j).iter().copied().collect();
            // a fixed sign: the largest entry positive
            let big = u.iter().copied().fold(0f64, |b, v| if v.abs() > b.abs() { v } else { b });
            if big < 0.0 {
                u.iter_mut().for_each(|v| *v = -*v);
            }
            found.push((lambda, c, u));
        }
    }
    found.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let scale = found.first().map(|f| f.0).unwrap_or(0.0);
    found.retain(|f| f.0 > scale * 1e-9 && f.0 > 0.0);
    found.truncate(k);
    let k = found.len();
    let mut vectors = vec![0f32; k * d];
    let mut coords = vec![0f32; 4 * n * k];
    for (c, y) in ys.iter().enumerate() {
        let rows: Vec<usize> = (0..k).filter(|&r| found[r].1 == c).collect();
        if rows.is_empty() {
            continue;
        }
        // V_c = U_c^T Y_c with each u scaled by 1 / (2 sqrt(lambda))
        let mut ut = vec![0f32; rows.len() * n];
        for (r, &row) in rows.iter().enumerate() {
            let (lambda, _, u) = &found[row];
            for i in 0..n {
                ut[r * n + i] = (u[i] / (2.0 * lambda.sqrt())) as f32;
            }
        }
        let mut vc = vec![0f32; rows.len() * d];
        gemm(1.0, View::new(&ut, rows.len(), n), View::new(y, n, d), 0.0, &mut vc);
        for (r, &row) in rows.iter().enumerate() {
            vectors[row * d..(row + 1) * d].copy_from_slice(&vc[r * d..(r + 1) * d]);
            let (lambda, _, u) = &found[row];
            for i in 0..n {
                for a in 0..4 {
                    coords[(4 * i + a) * k + row] = (chi(c, a) as f64 * lambda.sqrt() * u[i] / 2.0) as f32;
                }
            }
        }
    }
    FlipPca { mean, vectors, eigenvalues: found.iter().map(|f| f.0).collect(), coords }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Against the definition: the eigen-decomposition of the covariance of all 4n flipped rows.
    #[test]
    fn matches_plain_pca_of_the_flipped_rows() {
        let (n, h, w) = (6, 3, 5);
        let d = h * w;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let images: Vec<f32> = (0..n * d).map(|_| rng.gen_range(0.0..1.0)).collect();
        let p = fit(&images, n, h, w, 10);
        let mut rows = vec![0f32; 4 * n * d];
        for i in 0..n {
            for a in 0..4 {
                flip_into(&images[i * d..(i + 1) * d], h, w, a, &mut rows[(4 * i + a) * d..(4 * i + a + 1) * d]);
            }
        }
        let mean: Vec<f64> = (0..d).map(|j| (0..4 * n).map(|r| rows[r * d + j] as f64).sum::<f64>() / (4 * n) as f64).collect();
        for j in 0..d {
            assert!((p.mean[j] as f64 - mean[j]).abs() < 1e-5);
        }
        let x = DMatrix::<f64>::from_fn(4 * n, d, |r, j| rows[r * d + j] as f64 - mean[j]);
        let e = SymmetricEigen::new(x.transpose() * &x);
        let mut want: Vec<(f64, usize)> = e.eigenvalues.iter().copied().enumerate().map(|(i, l)| (l, i)).collect();
        want.sort_by(|a, b| b.0.total_cmp(&a.0));
        assert_eq!(p.eigenvalues.len(), 10);
        for (m, &(lambda, col)) in want.iter().take(10).enumerate() {
            assert!((p.eigenvalues[m] - lambda).abs() < 1e-3 * lambda.max(1.0), "eigenvalue {m}: {} vs {lambda}", p.eigenvalues[m]);
            let v = &p.vectors[m * d..(m + 1) * d];
            let norm: f64 = v.iter().map(|x| (*x as f64).powi(2)).sum();
            assert!((norm - 1.0).abs() < 1e-4, "component {m} has length {norm}");
            let dot: f64 = v.iter().zip(e.eigenvectors.column(col).iter()).map(|(a, b)| *a as f64 * b).sum();
            assert!(dot.abs() > 0.999, "component {m} is off the reference by {dot}");
            // the coordinates are the projections of the centred rows
            for r in 0..4 * n {
                let proj: f64 = (0..d).map(|j| x[(r, j)] * v[j] as f64).sum();
                assert!((proj - p.coords[r * 10 + m] as f64).abs() < 1e-4, "row {r} component {m}");
            }
        }
    }

    #[test]
    fn flips_are_involutions_that_commute() {
        let (h, w) = (3, 4);
        let src: Vec<f32> = (0..12).map(|v| v as f32).collect();
        let (mut a, mut b) = (vec![0f32; 12], vec![0f32; 12]);
        for k in 0..4 {
            flip_into(&src, h, w, k, &mut a);
            flip_into(&a, h, w, k, &mut b);
            assert_eq!(b, src);
        }
        flip_into(&src, h, w, 1, &mut a);
        flip_into(&a, h, w, 2, &mut b);
        flip_into(&src, h, w, 3, &mut a);
        assert_eq!(a, b);
        assert_eq!(&a[..4], &[11.0, 10.0, 9.0, 8.0]);
    }
}
