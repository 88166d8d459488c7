//! Eigen-decomposition of symmetric 3x3 matrices by cyclic Jacobi rotations.
//!
//! Written here because glam has no eigen solver and nalgebra would be a large dependency for one
//! 3x3 routine; Jacobi is unconditionally stable for symmetric matrices and converges to machine
//! precision in a handful of sweeps.

use glam::{DMat3, DVec3};

/// Eigenvalues in descending order and the matching unit eigenvectors as the columns of a
/// rotation matrix, for a symmetric matrix `a` (the upper triangle is read).
pub fn symmetric_eigen(a: DMat3) -> (DVec3, DMat3) {
    let mut m = [
        [a.x_axis.x, a.y_axis.x, a.z_axis.x],
        [a.x_axis.y, a.y_axis.y, a.z_axis.y],
        [a.x_axis.z, a.y_axis.z, a.z_axis.z],
    ];
    // Symmetrise from the upper triangle.
    m[1][0] = m[0][1];
    m[2][0] = m[0][2];
    m[2][1] = m[1][2];
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..32 {
        let off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
        let diag = m[0][0] * m[0][0] + m[1][1] * m[1][1] + m[2][2] * m[2][2];
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in m.iter_mut() {
                let (mkp, mkq) = (row[p], row[q]);
                row[p] = c * mkp - s * mkq;
                row[q] = s * mkp + c * mkq;
            }
            let (rp, rq) = (m[p], m[q]);
            m[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
            m[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| {
        m[j][j]
            .partial_cmp(&m[i][i])
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let vals = DVec3::new(
        m[order[0]][order[0]],
        m[order[1]][order[1]],
        m[order[2]][order[2]],
    );
    let col = |k: usize| DVec3::new(v[0][k], v[1][k], v[2][k]);
    (
        vals,
        DMat3::from_cols(col(order[0]), col(order[1]), col(order[2])),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reconstructs_the_matrix() {
        let a = DMat3::from_cols(
            DVec3::new(4.0, 1.0, -2.0),
            DVec3::new(1.0, 3.0, 0.5),
            DVec3::new(-2.0, 0.5, 1.0),
        );
        let (l, r) = symmetric_eigen(a);
        assert!(l.x >= l.y && l.y >= l.z);
        let back = r * DMat3::from_diagonal(l) * r.transpose();
        for (x, y) in back.to_cols_array().iter().zip(a.to_cols_array()) {
            assert!((x - y).abs() < 1e-12, "{back:?} vs {a:?}");
        }
        assert!((r.transpose() * r - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .all(|e| e.abs() < 1e-12));
    }

    #[test]
    fn diagonal_and_degenerate_matrices() {
        let (l, _) = symmetric_eigen(DMat3::from_diagonal(DVec3::new(1.0, 5.0, 3.0)));
        assert_eq!(l, DVec3::new(5.0, 3.0, 1.0));
        let (l, r) = symmetric_eigen(DMat3::IDENTITY * 2.0);
        assert_eq!(l, DVec3::splat(2.0));
        assert!((r.determinant().abs() - 1.0).abs() < 1e-12);
    }
}
