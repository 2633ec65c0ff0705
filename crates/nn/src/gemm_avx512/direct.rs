//! The 12×32 microkernel over a row-major A read in place, in assembly.
//!
//! Written in Rust with intrinsics, the twelve row streams cost one address addition each per
//! depth step: LLVM keeps one moving pointer per row (or a chain of `lea`/`add` from one),
//! which adds about ten integer µops to the 24 FMAs and 14 loads of every step and competes
//! with the FMAs for their ports. Here the rows are three groups of four — row `4g + j` at
//! `group[g] + j·stride`, the `j·stride` being x86 addressing (`[g]`, `[g + s]`, `[g + 2s]`,
//! `[g + s3]`) — and the depth loop is unrolled four times with immediate displacements, so
//! four depth steps move only the three group pointers and the B pointer.
//!
//! Each accumulator gets the same FMAs in the same order as [`super::kernel_rows`] and the
//! intrinsics version before it (`acc ← a·b + acc`, one per k), so every output has the
//! same bits.

use std::arch::asm;
use std::arch::x86_64::*;

use super::{MR, NR};

/// One depth step: the two B vectors at byte offset `$b`, then the twelve rows' elements at
/// byte offset `$a`, each broadcast and multiplied into its two accumulators.
#[rustfmt::skip]
macro_rules! step {
    ($a:literal, $b:literal, $b1:literal) => {
        concat!(
            "vmovups zmm24, [{bp} + ", $b, "]\n",
            "vmovups zmm25, [{bp} + ", $b1, "]\n",
            "vbroadcastss zmm26, dword ptr [{g0} + ", $a, "]\n",
            "vfmadd231ps zmm0, zmm24, zmm26\n",
            "vfmadd231ps zmm1, zmm25, zmm26\n",
            "vbroadcastss zmm27, dword ptr [{g0} + {s} + ", $a, "]\n",
            "vfmadd231ps zmm2, zmm24, zmm27\n",
            "vfmadd231ps zmm3, zmm25, zmm27\n",
            "vbroadcastss zmm26, dword ptr [{g0} + {s}*2 + ", $a, "]\n",
            "vfmadd231ps zmm4, zmm24, zmm26\n",
            "vfmadd231ps zmm5, zmm25, zmm26\n",
            "vbroadcastss zmm27, dword ptr [{g0} + {s3} + ", $a, "]\n",
            "vfmadd231ps zmm6, zmm24, zmm27\n",
            "vfmadd231ps zmm7, zmm25, zmm27\n",
            "vbroadcastss zmm26, dword ptr [{g1} + ", $a, "]\n",
            "vfmadd231ps zmm8, zmm24, zmm26\n",
            "vfmadd231ps zmm9, zmm25, zmm26\n",
            "vbroadcastss zmm27, dword ptr [{g1} + {s} + ", $a, "]\n",
            "vfmadd231ps zmm10, zmm24, zmm27\n",
            "vfmadd231ps zmm11, zmm25, zmm27\n",
            "vbroadcastss zmm26, dword ptr [{g1} + {s}*2 + ", $a, "]\n",
            "vfmadd231ps zmm12, zmm24, zmm26\n",
            "vfmadd231ps zmm13, zmm25, zmm26\n",
            "vbroadcastss zmm27, dword ptr [{g1} + {s3} + ", $a, "]\n",
            "vfmadd231ps zmm14, zmm24, zmm27\n",
            "vfmadd231ps zmm15, zmm25, zmm27\n",
            "vbroadcastss zmm26, dword ptr [{g2} + ", $a, "]\n",
            "vfmadd231ps zmm16, zmm24, zmm26\n",
            "vfmadd231ps zmm17, zmm25, zmm26\n",
            "vbroadcastss zmm27, dword ptr [{g2} + {s} + ", $a, "]\n",
            "vfmadd231ps zmm18, zmm24, zmm27\n",
            "vfmadd231ps zmm19, zmm25, zmm27\n",
            "vbroadcastss zmm26, dword ptr [{g2} + {s}*2 + ", $a, "]\n",
            "vfmadd231ps zmm20, zmm24, zmm26\n",
            "vfmadd231ps zmm21, zmm25, zmm26\n",
            "vbroadcastss zmm27, dword ptr [{g2} + {s3} + ", $a, "]\n",
            "vfmadd231ps zmm22, zmm24, zmm27\n",
            "vfmadd231ps zmm23, zmm25, zmm27\n",
        )
    };
}

/// `acc[i][h] = Σ_p A[i, p] · B[p, 16h..16h + 16]` over `kc` depths, for the 12 rows of A at
/// `a` (row stride `rsa` floats, unit depth stride) and the packed `[kc, 32]` B panel at `b`.
///
/// # Safety
/// AVX-512F available; `a` addresses 12 rows of `kc` floats at stride `rsa`, `b` holds
/// `kc·32` floats.
#[target_feature(enable = "avx512f")]
pub unsafe fn accumulate(kc: usize, a: *const f32, rsa: usize, b: *const f32) -> [[__m512; 2]; MR] {
    const _: () = assert!(MR == 12 && NR == 32);
    let s = rsa * size_of::<f32>();
    let mut r = [_mm512_setzero_ps(); 2 * MR];
    asm!(
        "test {quads}, {quads}",
        "jz 3f",
        "2:",
        step!("0", "0", "64"),
        step!("4", "128", "192"),
        step!("8", "256", "320"),
        step!("12", "384", "448"),
        "add {g0}, 16",
        "add {g1}, 16",
        "add {g2}, 16",
        "add {bp}, 512",
        "dec {quads}",
        "jnz 2b",
        "3:",
        "test {singles}, {singles}",
        "jz 5f",
        "4:",
        step!("0", "0", "64"),
        "add {g0}, 4",
        "add {g1}, 4",
        "add {g2}, 4",
        "add {bp}, 128",
        "dec {singles}",
        "jnz 4b",
        "5:",
        g0 = inout(reg) a => _,
        g1 = inout(reg) a.add(4 * rsa) => _,
        g2 = inout(reg) a.add(8 * rsa) => _,
        bp = inout(reg) b => _,
        quads = inout(reg) kc / 4 => _,
        singles = inout(reg) kc % 4 => _,
        s = in(reg) s,
        s3 = in(reg) 3 * s,
        inout("zmm0") r[0], inout("zmm1") r[1], inout("zmm2") r[2], inout("zmm3") r[3],
        inout("zmm4") r[4], inout("zmm5") r[5], inout("zmm6") r[6], inout("zmm7") r[7],
        inout("zmm8") r[8], inout("zmm9") r[9], inout("zmm10") r[10], inout("zmm11") r[11],
        inout("zmm12") r[12], inout("zmm13") r[13], inout("zmm14") r[14], inout("zmm15") r[15],
        inout("zmm16") r[16], inout("zmm17") r[17], inout("zmm18") r[18], inout("zmm19") r[19],
        inout("zmm20") r[20], inout("zmm21") r[21], inout("zmm22") r[22], inout("zmm23") r[23],
        out("zmm24") _, out("zmm25") _, out("zmm26") _, out("zmm27") _,
        options(nostack, readonly),
    );
    std::array::from_fn(|i| [r[2 * i], r[2 * i + 1]])
}
