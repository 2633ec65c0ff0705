//! [`PackedB`]: a right-hand operand packed once for many products, and the products that
//! read it ([`sgemm_packed`], [`sgemm_abt_packed`]).

#[cfg(target_arch = "x86_64")]
use super::avx;
use super::{family, mm_sgemm, scale, sgemm, strides, Family, Trans};
use crate::params::{ParamId, ParamStore, ValuesStamp};

/// A right-hand operand `op(B) [k, n]` packed once for many products (for example `W_hhᵀ`
/// for every timestep of a sequence). Re-packing into the same value reuses its buffer.
#[derive(Clone, Debug, Default)]
pub struct PackedB {
    k: usize,
    n: usize,
    /// The kernel whose panels `data` holds; `Matrixmultiply` (the default): a row-major copy
    /// of op(B).
    family: Family,
    /// Panels of the kernel `family` from `data[start]` on (a 64-byte boundary where the
    /// allocation allows, see `avx::aligned`), or a row-major copy of op(B).
    data: Vec<f32>,
    /// Where the panels start in `data`.
    start: usize,
    /// The parameter these panels hold, when packed by [`PackedB::pack_param`].
    source: Option<PackSource>,
}

/// What [`PackedB::pack_param`] packed: the same key means the same panels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PackSource {
    stamp: ValuesStamp,
    id: ParamId,
    tb: Trans,
}

impl PackedB {
    /// Packs `op(B)` (`B` stored `[k, n]` for `No`, `[n, k]` for `Yes`).
    pub fn pack(&mut self, k: usize, n: usize, b: &[f32], tb: Trans) {
        self.source = None;
        self.pack_values(k, n, b, tb);
    }

    /// Packs `op(W)` of the parameter `id` of `ps` (`[k, n]`), unless these panels already
    /// hold exactly that: the same parameter of the same store, whose values have not been
    /// written since ([`ParamStore::stamp`]). The groups of one update, the target network's
    /// passes and the acting steps between two updates all read unchanged weights.
    pub fn pack_param(&mut self, ps: &ParamStore, id: ParamId, k: usize, n: usize, tb: Trans) {
        let source = PackSource {
            stamp: ps.stamp(),
            id,
            tb,
        };
        if self.source == Some(source) && (self.k, self.n) == (k, n) {
            return;
        }
        self.pack_values(k, n, ps.value(id), tb);
        self.source = Some(source);
    }

    /// Whether these panels are [`PackedB::pack_param`]'s of `id` in `ps` as it is now.
    pub(crate) fn holds(&self, ps: &ParamStore, id: ParamId, tb: Trans) -> bool {
        self.source
            == Some(PackSource {
                stamp: ps.stamp(),
                id,
                tb,
            })
    }

    fn pack_values(&mut self, k: usize, n: usize, b: &[f32], tb: Trans) {
        assert!(b.len() >= k * n, "PackedB::pack: B too short");
        self.k = k;
        self.n = n;
        let family = if n >= 16 {
            family()
        } else {
            Family::Matrixmultiply
        };
        self.pack_for(family, k, n, b, tb);
    }

    /// Packs `op(B)` as kernel `family` reads it (`family`'s instructions must be available).
    pub(super) fn pack_for(&mut self, family: Family, k: usize, n: usize, b: &[f32], tb: Trans) {
        self.k = k;
        self.n = n;
        self.family = family;
        #[cfg(target_arch = "x86_64")]
        {
            let (rs, cs) = strides(k, n, tb);
            let bm = avx::Mat {
                ptr: b.as_ptr(),
                rs,
                cs,
            };
            let len = match self.family {
                Family::Avx512 => avx::packed_b_len::<avx::Avx512>(k, n),
                Family::Avx2 => avx::packed_b_len::<avx::Avx2>(k, n),
                Family::Matrixmultiply => 0,
            };
            if len > 0 {
                let start = avx::aligned(&mut self.data, len).as_ptr() as usize;
                self.start = (start - self.data.as_ptr() as usize) / std::mem::size_of::<f32>();
                let panels = &mut self.data[self.start..self.start + len];
                // SAFETY: B covers k × n under these strides; `panels` holds the packed
                // length; the family's instructions were detected.
                match self.family {
                    Family::Avx512 => unsafe { avx::pack_all_b::<avx::Avx512>(bm, k, n, panels) },
                    _ => unsafe { avx::pack_all_b::<avx::Avx2>(bm, k, n, panels) },
                }
                return;
            }
        }
        self.start = 0;
        self.data.resize(k * n, 0.0);
        let (rs, cs) = strides(k, n, tb);
        for p in 0..k {
            for j in 0..n {
                self.data[p * n + j] = b[p * rs + j * cs];
            }
        }
    }

    /// Depth k of the packed operand.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Columns n of the packed operand.
    pub fn n(&self) -> usize {
        self.n
    }
}

/// `C[m, n] = alpha · op(A)[m, k] · B + beta · C` with a pre-packed `B` (single-threaded: it is
/// meant for the many small per-timestep products).
pub fn sgemm_packed(
    m: usize,
    alpha: f32,
    a: &[f32],
    ta: Trans,
    b: &PackedB,
    beta: f32,
    c: &mut [f32],
) {
    let (k, n) = (b.k, b.n);
    assert!(a.len() >= m * k, "sgemm_packed: A too short");
    assert!(c.len() >= m * n, "sgemm_packed: C too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        scale(&mut c[..m * n], beta);
        return;
    }
    #[cfg(target_arch = "x86_64")]
    match b.family {
        Family::Avx512 => {
            let right = avx::Right::Packed(&b.data[b.start..]);
            return avx::run_single::<avx::Avx512>(m, k, n, alpha, a, ta, right, beta, c);
        }
        Family::Avx2 => {
            let right = avx::Right::Packed(&b.data[b.start..]);
            return avx::run_single::<avx::Avx2>(m, k, n, alpha, a, ta, right, beta, c);
        }
        Family::Matrixmultiply => {}
    }
    mm_sgemm(m, k, n, alpha, a, ta, &b.data, Trans::No, beta, c);
}

/// `C[m, n] = alpha · A[m, k] · Wᵀ + beta · C` for a row-major weight `W [n, k]` that is also
/// given packed as `w_t` (`op(B) = Wᵀ`): the kernel [`sgemm`] would use for this product,
/// whatever `m`. For `n < 16` that is [`sgemm`]'s narrow-output path on `W` itself; otherwise
/// [`sgemm_packed`]. Recurrent layers project one step's rows at a time with it and get the
/// bits of one product over all steps.
pub fn sgemm_abt_packed(
    m: usize,
    alpha: f32,
    a: &[f32],
    w: &[f32],
    w_t: &PackedB,
    beta: f32,
    c: &mut [f32],
) {
    let (k, n) = (w_t.k, w_t.n);
    if n < 16 {
        sgemm(m, k, n, alpha, a, Trans::No, w, Trans::Yes, beta, c);
    } else {
        sgemm_packed(m, alpha, a, Trans::No, w_t, beta, c);
    }
}
