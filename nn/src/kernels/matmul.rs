//! Matrix products on host slices through the `gemm` crate (the same kernels candle uses), for
//! the hand-written backward pass of the feed-forward trunks. Operands are row-major matrices
//! or transposed views of them, so no transpose is ever copied.

use std::cell::Cell;

use gemm::Parallelism;

/// A row-major `[rows × cols]` matrix, or (when `transposed`) the transpose of a row-major
/// `[cols × rows]` one; `rows × cols` is always the logical shape.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    /// The stored values, row-major in storage order.
    pub data: &'a [f32],
    /// Logical rows.
    pub rows: usize,
    /// Logical columns.
    pub cols: usize,
    /// Whether `data` holds the transpose (`[cols × rows]` row-major).
    pub transposed: bool,
}

impl<'a> MatRef<'a> {
    /// A plain row-major `[rows × cols]` matrix.
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self {
            data,
            rows,
            cols,
            transposed: false,
        }
    }

    /// The logical transpose (no copy).
    pub fn t(self) -> Self {
        Self {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            transposed: !self.transposed,
        }
    }

    /// (row stride, column stride) in elements.
    fn strides(&self) -> (isize, isize) {
        if self.transposed {
            (1, self.rows as isize)
        } else {
            (self.cols as isize, 1)
        }
    }
}

/// `dst = a · b` (or `dst += a · b` when `accumulate`), `dst` row-major `[a.rows × b.cols]`.
///
/// Each output element is reduced over `k` in the same order whatever the thread count (the
/// `gemm` crate splits the output, not the reduction), so results are reproducible.
///
/// # Panics
/// If the shapes or slice lengths do not match (a programming error, never user input).
pub fn matmul(dst: &mut [f32], a: MatRef, b: MatRef, accumulate: bool) {
    assert_eq!(a.cols, b.rows, "matmul: inner dimensions differ");
    assert_eq!(a.data.len(), a.rows * a.cols, "matmul: lhs length");
    assert_eq!(b.data.len(), b.rows * b.cols, "matmul: rhs length");
    assert_eq!(dst.len(), a.rows * b.cols, "matmul: dst length");
    let (m, k, n) = (a.rows, a.cols, b.cols);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst.fill(0.0);
        }
        return;
    }
    let (a_rs, a_cs) = a.strides();
    let (b_rs, b_cs) = b.strides();
    // SAFETY: the asserts above bound every index gemm computes from (m, n, k) and the strides
    // to the three slices; `dst` is borrowed mutably and cannot alias `a` or `b`.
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
            a_cs,
            a_rs,
            b.data.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism(),
        );
    }
}

thread_local! {
    static SERIAL_PRODUCTS: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` with every [`matmul`] it makes on the calling thread alone. For work that already
/// keeps the other cores busy: the actor's and critic's passes run side by side in
/// `rayon::join`, and splitting each of their products across the pool too only adds
/// hand-offs between two equally sized halves (measured: the recurrent PPO update 239–267 →
/// 148–199 ms on 2 cores). Results are the same either way (the split is over outputs).
pub fn serial_products<T>(f: impl FnOnce() -> T) -> T {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            SERIAL_PRODUCTS.with(|s| s.set(self.0));
        }
    }
    let _restore = Restore(SERIAL_PRODUCTS.with(|s| s.replace(true)));
    f()
}

fn parallelism() -> Parallelism {
    if SERIAL_PRODUCTS.with(Cell::get) {
        Parallelism::None
    } else {
        Parallelism::Rayon(rayon::current_num_threads())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: MatRef, b: MatRef) -> Vec<f32> {
        let at = |m: &MatRef, r: usize, c: usize| {
            if m.transposed {
                m.data[c * m.rows + r]
            } else {
                m.data[r * m.cols + c]
            }
        };
        let mut out = vec![0.0; a.rows * b.cols];
        for r in 0..a.rows {
            for c in 0..b.cols {
                out[r * b.cols + c] = (0..a.cols).map(|k| at(&a, r, k) * at(&b, k, c)).sum();
            }
        }
        out
    }

    #[test]
    fn all_transpose_combinations_match_the_naive_product() {
        let x: Vec<f32> = (0..35).map(|i| ((i * 7) % 13) as f32 - 6.0).collect();
        let y: Vec<f32> = (0..35).map(|i| ((i * 5) % 11) as f32 - 5.0).collect();
        // x: 5×7, y: 7×5 (or their transposes).
        for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
            let a = if ta {
                MatRef::new(&x, 7, 5).t()
            } else {
                MatRef::new(&x, 5, 7)
            };
            let b = if tb {
                MatRef::new(&y, 5, 7).t()
            } else {
                MatRef::new(&y, 7, 5)
            };
            let mut dst = vec![1.0; 25];
            matmul(&mut dst, a, b, false);
            assert_eq!(dst, naive(a, b), "ta={ta} tb={tb}");
            matmul(&mut dst, a, b, true);
            let twice: Vec<f32> = naive(a, b).iter().map(|v| 2.0 * v).collect();
            assert_eq!(dst, twice);
        }
    }
}
