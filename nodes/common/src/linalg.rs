//! Dense f32 matrices in row-major slices and the one product the learners need, on `matrixmultiply`'s
//! SIMD kernels (threaded over the machine's physical cores for large products; `MATMUL_NUM_THREADS` caps it).

/// A row-major view: `rows` x `cols`, element (i, j) at `data[i * row_stride + j * col_stride]`.
#[derive(Clone, Copy)]
pub struct View<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub row_stride: usize,
    pub col_stride: usize,
}

impl<'a> View<'a> {
    /// The matrix stored row after row.
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> View<'a> {
        View { data, rows, cols, row_stride: cols, col_stride: 1 }
    }

    /// The transpose of the matrix stored row after row (`rows` x `cols` of the original): no copy.
    pub fn transposed(data: &'a [f32], rows: usize, cols: usize) -> View<'a> {
        View { data, rows: cols, cols: rows, row_stride: 1, col_stride: cols }
    }

    fn check(&self) {
        if self.rows > 0 && self.cols > 0 {
            let last = (self.rows - 1) * self.row_stride + (self.cols - 1) * self.col_stride;
            assert!(last < self.data.len(), "view of {}x{} runs past its {} values", self.rows, self.cols, self.data.len());
        }
    }
}

/// `c = alpha * a * b + beta * c` with `c` row-major (`a.rows` x `b.cols`).
pub fn gemm(alpha: f32, a: View, b: View, beta: f32, c: &mut [f32]) {
    assert_eq!(a.cols, b.rows, "inner dimensions differ: {}x{} times {}x{}", a.rows, a.cols, b.rows, b.cols);
    assert_eq!(c.len(), a.rows * b.cols, "output holds {} values, the product {}x{}", c.len(), a.rows, b.cols);
    a.check();
    b.check();
    if a.rows == 0 || b.cols == 0 {
        return;
    }
    // SAFETY: the asserts above keep every index the kernel reads or writes inside the three slices.
    unsafe {
        matrixmultiply::sgemm(
            a.rows,
            a.cols,
            b.cols,
            alpha,
            a.data.as_ptr(),
            a.row_stride as isize,
            a.col_stride as isize,
            b.data.as_ptr(),
            b.row_stride as isize,
            b.col_stride as isize,
            beta,
            c.as_mut_ptr(),
            b.cols as isize,
            1,
        );
    }
}

/// `a * b` as a new row-major vector.
pub fn matmul(a: View, b: View) -> Vec<f32> {
    let mut c = vec![0.0; a.rows * b.cols];
    gemm(1.0, a, b, 0.0, &mut c);
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn product_matches_the_definition_for_every_layout() {
        let (m, k, n) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| ((i * 37 % 11) as f32) - 5.0).collect();
        let b: Vec<f32> = (0..k * n).map(|i| ((i * 13 % 7) as f32) * 0.5).collect();
        let want: Vec<f32> = (0..m * n).map(|ij| (0..k).map(|p| a[ij / n * k + p] * b[p * n + ij % n]).sum()).collect();
        assert_eq!(matmul(View::new(&a, m, k), View::new(&b, k, n)), want);
        // the same product from transposed storage: (a^T)^T (b^T)^T
        let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
        let bt: Vec<f32> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
        assert_eq!(matmul(View::transposed(&at, k, m), View::transposed(&bt, n, k)), want);
        let mut c = vec![1.0; m * n];
        gemm(2.0, View::new(&a, m, k), View::new(&b, k, n), -1.0, &mut c);
        assert!(c.iter().zip(&want).all(|(x, w)| *x == 2.0 * w - 1.0));
    }

    #[test]
    #[should_panic(expected = "inner dimensions differ")]
    fn mismatched_shapes_are_refused() {
        let a = [0.0f32; 6];
        matmul(View::new(&a, 2, 3), View::new(&a, 2, 3));
    }
}
