//! The one matrix product every layer uses: `C = α·op(A)·op(B) + β·C` on row-major `f32`
//! buffers, with transposes expressed as strides (no copies). It wraps `matrixmultiply::sgemm`
//! (threading feature; the thread count comes from `MATMUL_NUM_THREADS`, default the number of
//! physical cores). matrixmultiply splits work over output blocks only, so the result does not
//! depend on scheduling: it is deterministic for a given thread count.

/// Whether an operand is used as stored or transposed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trans {
    /// Use the matrix as stored (row-major).
    No,
    /// Use the transpose of the stored row-major matrix.
    Yes,
}

/// `C[m, n] = alpha · op(A)[m, k] · op(B)[k, n] + beta · C[m, n]`, all row-major.
///
/// `A` is stored `[m, k]` when `ta == No`, `[k, m]` when `ta == Yes`; likewise `B` is `[k, n]` or
/// `[n, k]`. With `beta == 0` the old contents of `C` are ignored (NaN-safe).
///
/// This is an internal building block: callers validate lengths first; the asserts here only
/// guard the `unsafe` call.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: &[f32],
    ta: Trans,
    b: &[f32],
    tb: Trans,
    beta: f32,
    c: &mut [f32],
) {
    assert!(a.len() >= m * k, "sgemm: A too short");
    assert!(b.len() >= k * n, "sgemm: B too short");
    assert!(c.len() >= m * n, "sgemm: C too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        // An empty sum: C = beta * C.
        for v in &mut c[..m * n] {
            *v = if beta == 0.0 { 0.0 } else { beta * *v };
        }
        return;
    }
    let (rsa, csa) = match ta {
        Trans::No => (k as isize, 1),
        Trans::Yes => (1, m as isize),
    };
    let (rsb, csb) = match tb {
        Trans::No => (n as isize, 1),
        Trans::Yes => (1, k as isize),
    };
    // SAFETY: the asserts above guarantee that every element addressed by the strides lies in
    // the slices; `c` is borrowed mutably, so it does not alias `a` or `b`.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            alpha,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, k: usize, n: usize, a: &[f32], ta: Trans, b: &[f32], tb: Trans) -> Vec<f32> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0;
                for p in 0..k {
                    let av = if ta == Trans::No {
                        a[i * k + p]
                    } else {
                        a[p * m + i]
                    };
                    let bv = if tb == Trans::No {
                        b[p * n + j]
                    } else {
                        b[j * k + p]
                    };
                    s += av * bv;
                }
                c[i * n + j] = s;
            }
        }
        c
    }

    #[test]
    fn all_transpose_combinations_match_naive_product() {
        let (m, k, n) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        for ta in [Trans::No, Trans::Yes] {
            for tb in [Trans::No, Trans::Yes] {
                let want = naive(m, k, n, &a, ta, &b, tb);
                let mut c = vec![1.0; m * n];
                sgemm(m, k, n, 1.0, &a, ta, &b, tb, 0.5, &mut c);
                for (x, w) in c.iter().zip(&want) {
                    assert!((x - (w + 0.5)).abs() < 1e-5, "{ta:?} {tb:?}: {x} vs {w}");
                }
            }
        }
    }
}
