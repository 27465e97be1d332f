//! Principal axes of a point set (Jacobi eigen-decomposition of the covariance), used to
//! rotate features before building the k-d tree.
//!
//! A rotation keeps Euclidean distances, so search stays exact; but kiddo's tree splits its
//! dimensions in turn and, at ~2k leaves, only ever splits the first ~11. Ordering the axes by
//! variance makes those the most informative ones.

/// Eigenvectors of the covariance of `points` (rows of the result), by decreasing eigenvalue.
pub fn principal_axes<const K: usize>(points: &[[f32; K]]) -> [[f64; K]; K] {
    let n = points.len().max(1) as f64;
    let mut mean = [0f64; K];
    for p in points {
        for d in 0..K {
            mean[d] += p[d] as f64 / n;
        }
    }
    let mut a = [[0f64; K]; K];
    for p in points {
        for i in 0..K {
            let ei = p[i] as f64 - mean[i];
            for j in i..K {
                a[i][j] += ei * (p[j] as f64 - mean[j]) / n;
            }
        }
    }
    for i in 0..K {
        for j in 0..i {
            a[i][j] = a[j][i];
        }
    }
    let (values, vectors) = jacobi_eigen(a);
    let mut order: Vec<usize> = (0..K).collect();
    order.sort_by(|&x, &y| values[y].total_cmp(&values[x]));
    std::array::from_fn(|r| std::array::from_fn(|c| vectors[c][order[r]]))
}

/// Eigenvalues and eigenvectors (columns of the matrix) of a symmetric matrix, by cyclic
/// Jacobi rotations.
fn jacobi_eigen<const K: usize>(mut a: [[f64; K]; K]) -> ([f64; K], [[f64; K]; K]) {
    let mut v = [[0f64; K]; K];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..K)
            .flat_map(|i| (0..K).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        let total: f64 = (0..K).map(|i| a[i][i] * a[i][i]).sum::<f64>() + off;
        if off <= 1e-24 * total.max(1e-300) {
            break;
        }
        for p in 0..K {
            for q in p + 1..K {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..K {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..K {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let (vkp, vkq) = (row[p], row[q]);
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    (std::array::from_fn(|i| a[i][i]), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_long_axis_of_a_stretched_cloud() {
        // Points along (1, 1, 0) with a little spread in z.
        let points: Vec<[f32; 3]> = (0..200)
            .map(|i| {
                let t = i as f32 / 20.0 - 5.0;
                [t, t, 0.1 * ((i * 7919) % 13) as f32 / 13.0]
            })
            .collect();
        let axes = principal_axes(&points);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!((axes[0][0].abs() - s).abs() < 1e-6 && (axes[0][1].abs() - s).abs() < 1e-6);
        // Orthonormal rows.
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| axes[i][k] * axes[j][k]).sum();
                assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-9);
            }
        }
    }
}
