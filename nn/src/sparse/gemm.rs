//! Single-threaded strided GEMM on host slices (the `gemm` crate, as in
//! `kernels::matmul`) for the per-tile products; the parallelism is over tiles.

/// A logical `[rows × cols]` matrix in `data` with row stride `rs` and column stride `cs`.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub rs: usize,
    pub cs: usize,
}

impl<'a> View<'a> {
    /// Row-major `[rows × cols]`.
    pub fn rows(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self {
            data,
            rows,
            cols,
            rs: cols,
            cs: 1,
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> Self {
        Self {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
        }
    }

    fn fits(&self) -> bool {
        self.rows == 0
            || self.cols == 0
            || (self.rows - 1) * self.rs + (self.cols - 1) * self.cs < self.data.len()
    }
}

/// `dst = a·b` (`dst += a·b` when `accumulate`), `dst` row-major `[a.rows × b.cols]`, on the
/// calling thread.
///
/// # Panics
/// If shapes or lengths disagree (internal invariant; callers check user input first).
pub(crate) fn gemm(dst: &mut [f32], a: View, b: View, accumulate: bool) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert!(a.cols == b.rows && a.fits() && b.fits() && dst.len() >= m * n);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    // SAFETY: the assert bounds every element gemm reads from a and b (fits) and writes to
    // dst (m·n row-major); dst is a unique borrow, so it cannot alias a or b.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.data.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.data.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// Copies rows `idx` of the row-major `[· × c]` matrix `src` into `buf` (`[idx.len() × c]`).
pub(crate) fn gather(buf: &mut Vec<f32>, src: &[f32], idx: &[u32], c: usize) {
    buf.clear();
    buf.reserve(idx.len() * c);
    for &i in idx {
        let i = i as usize;
        buf.extend_from_slice(&src[i * c..(i + 1) * c]);
    }
}

/// Whether `idx` is the consecutive run `idx[0], idx[0] + 1, …`.
pub(crate) fn is_run(idx: &[u32]) -> bool {
    idx.windows(2).all(|w| w[1] == w[0] + 1)
}
