//! Orthogonal initialisation (PyTorch `nn.init.orthogonal_`), which rMAPPO uses for every
//! weight matrix (gain √2 for hidden layers with ReLU, 0.01 for the policy head, 1 for the value
//! head). A Gaussian matrix is orthonormalised by modified Gram–Schmidt, which equals the Q of
//! its QR decomposition with a positive diagonal of R: exactly PyTorch's sign-corrected Q.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::error::{NnError, Result};
use crate::params::{ParamId, ParamStore};

/// One standard normal draw (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Overwrites the 2-D parameter `id` (`[rows, cols]`) with a (semi-)orthogonal matrix scaled by
/// `gain`: orthonormal rows when rows ≤ cols, orthonormal columns otherwise.
pub fn orthogonal(ps: &mut ParamStore, id: ParamId, gain: f32, rng: &mut ChaCha8Rng) -> Result<()> {
    let shape = ps.shape(id).to_vec();
    if shape.len() != 2 || shape[0] == 0 || shape[1] == 0 {
        return Err(NnError::InvalidArgument(format!(
            "orthogonal init of `{}` needs a non-empty 2-D tensor, got shape {shape:?}",
            ps.name(id)
        )));
    }
    let (rows, cols) = (shape[0], shape[1]);
    // Orthonormalise k = min(rows, cols) vectors of length m = max(rows, cols).
    let (m, k) = (rows.max(cols), rows.min(cols));
    let mut v: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..m).map(|_| gaussian(rng)).collect())
        .collect();
    for i in 0..k {
        let (done, rest) = v.split_at_mut(i);
        let vi = &mut rest[0];
        for vj in done.iter() {
            let d: f64 = vi.iter().zip(vj).map(|(a, b)| a * b).sum();
            vi.iter_mut().zip(vj).for_each(|(a, b)| *a -= d * b);
        }
        let norm = v[i].iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-30);
        v[i].iter_mut().for_each(|a| *a /= norm);
    }
    let out = ps.value_mut(id);
    for r in 0..rows {
        for c in 0..cols {
            // rows ≤ cols: row r is vector r; otherwise column c is vector c.
            let x = if rows <= cols { v[r][c] } else { v[c][r] };
            out[r * cols + c] = (gain as f64 * x) as f32;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Init;
    use rand::SeedableRng;

    #[test]
    fn rows_or_columns_are_orthonormal_times_gain() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for (rows, cols) in [(3usize, 5usize), (6, 4), (4, 4)] {
            let mut ps = ParamStore::new();
            let id = ps.add("w", &[rows, cols], Init::Zeros, &mut rng).unwrap();
            orthogonal(&mut ps, id, 2.0, &mut rng).unwrap();
            let w = ps.value(id);
            let at = |r: usize, c: usize| w[r * cols + c] as f64;
            let k = rows.min(cols);
            for i in 0..k {
                for j in 0..k {
                    let d: f64 = if rows <= cols {
                        (0..cols).map(|c| at(i, c) * at(j, c)).sum()
                    } else {
                        (0..rows).map(|r| at(r, i) * at(r, j)).sum()
                    };
                    let want = if i == j { 4.0 } else { 0.0 };
                    assert!((d - want).abs() < 1e-5, "{rows}x{cols} ({i},{j}): {d}");
                }
            }
        }
        let mut ps = ParamStore::new();
        let id = ps.add("b", &[3], Init::Zeros, &mut rng).unwrap();
        assert!(orthogonal(&mut ps, id, 1.0, &mut rng).is_err());
    }
}
