//! L2-penalised logistic regression by Newton's method: minimises
//! `alpha/2 |w|^2 + sum_i [log(1 + exp(z_i)) - t_i z_i]` with `z_i = b + w . x_i` and the intercept `b`
//! unpenalised, which is scikit-learn's LogisticRegression objective with C = 1/alpha. The objective is
//! strictly convex for alpha > 0, so each Newton step (the Hessian by Cholesky, halved until the objective
//! falls) converges in a handful of iterations to the one optimum.
use nalgebra::{DMatrix, DVector};

pub struct Fit {
    pub intercept: f64,
    pub weights: Vec<f64>,
    pub iterations: usize,
    /// the gradient's norm per row at the returned weights
    pub gradient_per_row: f64,
}

fn log1pexp(z: f64) -> f64 {
    if z > 0.0 {
        z + (-z).exp().ln_1p()
    } else {
        z.exp().ln_1p()
    }
}

fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// `x`: n rows of d features, row-major; `t`: the class of each row. Stops when the gradient's norm per row is
/// under `tolerance` or after `max_iterations` Newton steps.
pub fn fit(x: &[f64], n: usize, d: usize, t: &[bool], alpha: f64, max_iterations: usize, tolerance: f64) -> Result<Fit, String> {
    if x.len() != n * d || t.len() != n || n == 0 {
        return Err(format!("{} values and {} labels for {n} rows of {d} features", x.len(), t.len()));
    }
    if !(alpha > 0.0 && alpha.is_finite()) {
        return Err(format!("the L2 weight must be > 0, got {alpha}"));
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err("a feature is not finite".into());
    }
    // columns 0..d the features, column d the intercept's ones
    let xa = DMatrix::from_fn(n, d + 1, |i, j| if j < d { x[i * d + j] } else { 1.0 });
    let tv = DVector::from_iterator(n, t.iter().map(|&c| c as u8 as f64));
    let penalty = DVector::from_fn(d + 1, |j, _| if j < d { alpha } else { 0.0 });
    // the objective and the linear scores z = Xa theta it came from
    let objective = |theta: &DVector<f64>| -> (f64, DVector<f64>) {
        let z = &xa * theta;
        let loss: f64 = z.iter().zip(tv.iter()).map(|(&z, &t)| log1pexp(z) - t * z).sum();
        (loss + 0.5 * theta.iter().zip(penalty.iter()).map(|(w, a)| a * w * w).sum::<f64>(), z)
    };
    let mut theta = DVector::<f64>::zeros(d + 1);
    let (mut f, mut z) = objective(&theta);
    let mut b = xa.clone();
    let mut iterations = 0;
    loop {
        let p = z.map(sigmoid);
        let g = xa.tr_mul(&(&p - &tv)) + penalty.component_mul(&theta);
        let gnorm = g.norm() / n as f64;
        if gnorm < tolerance || iterations >= max_iterations {
            return Ok(Fit { intercept: theta[d], weights: theta.as_slice()[..d].to_vec(), iterations, gradient_per_row: gnorm });
        }
        // H = Xa^T diag(p (1 - p)) Xa + diag(penalty), a floor on the intercept's own curvature
        let sw = p.map(|p| (p * (1.0 - p)).sqrt());
        for (mut col, src) in b.column_iter_mut().zip(xa.column_iter()) {
            col.zip_apply(&src, |v, s| *v = s);
            col.component_mul_assign(&sw);
        }
        // transposed first, so the product runs on the blocked GEMM kernel
        let mut h = b.transpose() * &b;
        for j in 0..=d {
            h[(j, j)] += penalty[j].max(1e-9);
        }
        let step = h.cholesky().ok_or("the Hessian is not positive definite")?.solve(&g);
        let mut s = 1.0;
        loop {
            let next = &theta - &step * s;
            let (fn_, zn) = objective(&next);
            if fn_ <= f || s < 1e-10 {
                (theta, f, z) = (next, fn_, zn);
                break;
            }
            s *= 0.5;
        }
        iterations += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_feature_optimum_by_hand_and_bad_input() {
        // two rows at x = -1 (class 0) and x = 1 (class 1), alpha = 1: b = 0 by symmetry and w solves
        // w + 2 (sigmoid(w) - 1) = 0
        let r = fit(&[-1.0, 1.0], 2, 1, &[false, true], 1.0, 50, 1e-12).unwrap();
        assert!(r.intercept.abs() < 1e-9, "{}", r.intercept);
        let w = r.weights[0];
        assert!((w + 2.0 * (sigmoid(w) - 1.0)).abs() < 1e-9, "w {w}");
        assert!(r.iterations < 10, "{} Newton steps", r.iterations);
        assert!(fit(&[1.0], 2, 1, &[true], 1.0, 5, 1e-6).is_err());
        assert!(fit(&[1.0, f64::NAN], 2, 1, &[true, false], 1.0, 5, 1e-6).is_err());
        assert!(fit(&[1.0, 2.0], 2, 1, &[true, false], 0.0, 5, 1e-6).is_err());
    }
}
