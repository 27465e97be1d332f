//! Seeded orthogonal initialization (Saxe et al. 2013), as CleanRL's `layer_init`.
//!
//! burn has an orthogonal initializer, but it draws from the device's global RNG; this one
//! takes our own seeded RNG so a run's initial weights depend only on its seed.

use rand::Rng;
use rand_distr::StandardNormal;

/// A `rows x cols` row-major matrix whose rows (if `rows <= cols`) or columns (otherwise) are
/// orthonormal, times `gain`: modified Gram-Schmidt on a Gaussian matrix, in f64.
///
/// Gram-Schmidt of a Gaussian matrix gives the Q of its QR decomposition with a positive
/// diagonal R, i.e. a Haar-distributed orthogonal matrix, as `torch.nn.init.orthogonal_`.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut impl Rng) -> Vec<f32> {
    // Work on k = min(rows, cols) vectors of length n = max(rows, cols).
    let (k, n) = (rows.min(cols), rows.max(cols));
    let mut vecs: Vec<Vec<f64>> = Vec::with_capacity(k);
    while vecs.len() < k {
        let mut v: Vec<f64> = (0..n).map(|_| rng.sample(StandardNormal)).collect();
        for u in &vecs {
            let dot: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(u).for_each(|(a, b)| *a -= dot * b);
        }
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if norm > 1e-6 {
            v.iter_mut().for_each(|a| *a /= norm);
            vecs.push(v);
        } // else: (practically never) a degenerate draw; draw again.
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            // Vectors are the rows when rows <= cols, the columns otherwise.
            let x = if rows <= cols { vecs[r][c] } else { vecs[c][r] };
            out[r * cols + c] = (gain * x) as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn rows_or_columns_are_orthonormal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for (rows, cols) in [(17, 32), (32, 32), (32, 12), (32, 1)] {
            let m = orthogonal(rows, cols, 2.0, &mut rng);
            let (k, n) = (rows.min(cols), rows.max(cols));
            let at = |i: usize, j: usize| {
                if rows <= cols {
                    m[i * cols + j]
                } else {
                    m[j * cols + i]
                }
            };
            for i in 0..k {
                for j in 0..k {
                    let dot: f32 = (0..n).map(|t| at(i, t) * at(j, t)).sum();
                    let want = if i == j { 4.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-4, "{rows}x{cols} ({i},{j}): {dot}");
                }
            }
        }
    }
}
