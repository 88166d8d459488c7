//! The cubic spline smoothing kernel W(r, h) and its gradient (Monaghan 1992, in the normalisation
//! used by SPlisHSPlasH), with `h` the **support radius** (W = 0 for r >= h), in metres.
//!
//! With q = r/h and k = 8/(pi h^3):
//!   W(q) = k (6q^3 - 6q^2 + 1)   for 0 <= q <= 1/2
//!   W(q) = 2k (1 - q)^3          for 1/2 < q <= 1
//! so that the integral of W over R^3 is 1 (units: 1/m^3). grad W points from x_j to x_i times
//! dW/dr (negative), i.e. `grad_w(x_i - x_j)` points from i towards j.

use crate::{Real, Vec3};

/// Cubic spline kernel with precomputed constants.
#[derive(Clone, Copy, Debug)]
pub struct CubicSpline {
    /// Support radius h (m).
    h: Real,
    inv_h: Real,
    /// 8/(pi h^3), 1/m^3.
    k: Real,
    /// 48/(pi h^3), 1/m^3.
    l: Real,
    w0: Real,
}

impl CubicSpline {
    /// Kernel with support radius `h` (m).
    pub fn new(h: Real) -> Self {
        let pi = std::f64::consts::PI as Real;
        let h3 = h * h * h;
        let k = 8.0 / (pi * h3);
        Self {
            h,
            inv_h: 1.0 / h,
            k,
            l: 48.0 / (pi * h3),
            w0: k,
        }
    }

    /// Support radius h (m).
    pub fn support(&self) -> Real {
        self.h
    }

    /// W(0) (1/m^3): the self contribution to every SPH sum.
    pub fn w_zero(&self) -> Real {
        self.w0
    }

    /// W(r) for a distance r >= 0 (m), in 1/m^3.
    #[inline(always)]
    pub fn w(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        if q <= 0.5 {
            let q2 = q * q;
            self.k * (6.0 * q2 * q - 6.0 * q2 + 1.0)
        } else if q <= 1.0 {
            let t = 1.0 - q;
            self.k * 2.0 * t * t * t
        } else {
            0.0
        }
    }

    /// W (1/m^3) and dW/dq (1/m^3; times 1/h it is dW/dr) at q = r/h <= 1:
    /// both branches of the spline evaluated and one selected, so that a loop over pairs
    /// vectorises ([`CubicSpline::w_and_grad_factors`]).
    #[inline(always)]
    fn spline(&self, q: Real) -> (Real, Real) {
        let s = 1.0 - q;
        let q2 = q * q;
        let inner = q <= 0.5;
        let w_inner = self.k * (6.0 * q2 * q - 6.0 * q2 + 1.0);
        let w_outer = self.k * 2.0 * s * s * s;
        let dw_inner = self.l * q * (3.0 * q - 2.0);
        let dw_outer = -self.l * s * s;
        if inner {
            (w_inner, dw_inner)
        } else {
            (w_outer, dw_outer)
        }
    }

    /// W(r) and grad_i W(x_i - x_j) together, for `x = x_i - x_j` with length `r < h`, sharing
    /// one division (1/m^3, 1/m^4).
    #[inline(always)]
    pub fn w_and_grad(&self, x: Vec3, r: Real) -> (Real, Vec3) {
        let (w, dw) = self.spline(r * self.inv_h);
        (w, Self::gradient_from(x, r, dw * self.inv_h / r))
    }

    /// [`CubicSpline::w_and_grad`] for a batch of pairs, split so that the compiler vectorises
    /// the costly part: from the squared distances `r2` (m^2) it writes, per pair, the distance
    /// `r` (m), W(r) into `w` (1/m^3) and the factor `f` (1/m^5) with grad_i W = f x_ij for
    /// r > 1e-9 m (and zero gradient below, see [`CubicSpline::gradient_from`]). The values are
    /// those of [`CubicSpline::w_and_grad`], bit for bit (the same operations in the same order;
    /// IEEE-754 square root, product and quotient are correctly rounded in any vector width).
    #[inline(always)]
    pub fn w_and_grad_factors(&self, r2: &[Real], r: &mut [Real], w: &mut [Real], f: &mut [Real]) {
        let n = r2.len();
        let (r, w, f) = (&mut r[..n], &mut w[..n], &mut f[..n]);
        for t in 0..n {
            let rt = r2[t].sqrt();
            let (wt, dw) = self.spline(rt * self.inv_h);
            w[t] = wt;
            f[t] = dw * self.inv_h / rt;
            r[t] = rt;
        }
    }

    /// W(r) as [`CubicSpline::w`] gives it, from the value `w` that
    /// [`CubicSpline::w_and_grad_factors`] wrote for distance `r` (m): the same bits where
    /// r/h <= 1 (the same spline branch and operations), and zero beyond, where the batch's
    /// spline runs on past the support (a pair just inside h can round to r/h slightly above 1).
    #[inline(always)]
    pub fn w_from_factors(&self, r: Real, w: Real) -> Real {
        if r * self.inv_h <= 1.0 {
            w
        } else {
            0.0
        }
    }

    /// The gradient from one pair of [`CubicSpline::w_and_grad_factors`]: `f x` for `r > 1e-9`
    /// m, zero below (1/m^4), as [`CubicSpline::w_and_grad`] returns it.
    #[inline(always)]
    pub fn gradient_from(x: Vec3, r: Real, f: Real) -> Vec3 {
        if r > 1.0e-9 {
            x * f
        } else {
            Vec3::ZERO
        }
    }

    /// `volume` times Brookshaw's Laplacian weight c'_ij = -2 x_ij . gradW_ij / (r^2 + eta^2)
    /// (1/m^5) from |x_ij|^2 = `r2` (m^2) and the gradient's factor `f` from
    /// [`CubicSpline::w_and_grad_factors`] (gradW_ij = f x_ij, so x_ij . gradW_ij = f r^2), for
    /// `eta2` = eta^2 (m^2). Zero for r^2 <= 1e-18 m^2, where the gradient is zero
    /// ([`CubicSpline::gradient_from`]): f is not finite at r = 0, and two coincident particles
    /// must not turn the sums into NaN. The one definition of the weight: the neighbour build's
    /// vector loop calls it with unit volume, the potential induction's boundary pairs with
    /// theirs.
    #[inline(always)]
    pub fn laplacian_weight(volume: Real, r2: Real, f: Real, eta2: Real) -> Real {
        let weight = -2.0 * volume * f * r2 / (r2 + eta2);
        if r2 > 1.0e-18 {
            weight
        } else {
            0.0
        }
    }

    /// dW/dr (1/m^4) and d^2W/dr^2 (1/m^5) at a distance `r` (m), in double precision, for the
    /// linear analyses on the seeding lattice (zero beyond the support):
    ///   dW/dq = l q (3q - 2), d^2W/dq^2 = l (6q - 2)     for q <= 1/2
    ///   dW/dq = -l (1 - q)^2, d^2W/dq^2 = 2 l (1 - q)    for 1/2 < q <= 1,   l = 48/(pi h^3).
    pub fn radial_derivatives(&self, r: f64) -> (f64, f64) {
        let h = self.h as f64;
        let (q, l) = (r / h, 48.0 / (std::f64::consts::PI * h * h * h));
        let (d1, d2) = if q <= 0.5 {
            (l * q * (3.0 * q - 2.0), l * (6.0 * q - 2.0))
        } else if q <= 1.0 {
            (-l * (1.0 - q) * (1.0 - q), 2.0 * l * (1.0 - q))
        } else {
            (0.0, 0.0)
        };
        (d1 / h, d2 / (h * h))
    }

    /// grad_i W(x_i - x_j) given `x = x_i - x_j` and its length `r` (1/m^4).
    #[inline(always)]
    pub fn grad_w(&self, x: Vec3, r: Real) -> Vec3 {
        let q = r * self.inv_h;
        if r <= 1.0e-9 || q > 1.0 {
            return Vec3::ZERO;
        }
        let grad_q = x * (self.inv_h / r);
        let f = if q <= 0.5 {
            self.l * q * (3.0 * q - 2.0)
        } else {
            let t = 1.0 - q;
            -self.l * t * t
        };
        grad_q * f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The batched form must give the very bits of the per-pair form: the neighbour lists are
    /// built with it, and every shipped frame depends on them.
    #[test]
    fn batched_factors_are_bit_identical_to_w_and_grad() {
        let kernel = CubicSpline::new(0.04);
        let mut x = Vec::new();
        // Both spline branches, the branch point q = 1/2, the support edge and coincident points.
        for k in 0..4000 {
            let r = 0.04 * k as Real / 4000.0;
            let dir = Vec3::new(0.6, -0.48, 0.64) * (1.0 + 1.0e-3 * (k % 7) as Real);
            x.push(dir * (r / dir.length()));
        }
        x.push(Vec3::new(0.02, 0.0, 0.0));
        x.push(Vec3::new(-1.0e-10, 0.0, 0.0));
        // On the support radius and just past it, where only the per-pair W is cut to zero.
        x.push(Vec3::new(0.04, 0.0, 0.0));
        x.push(Vec3::new(0.0, 0.04 * (1.0 + 1.0e-6), 0.0));
        let r2: Vec<Real> = x.iter().map(|d| d.length_squared()).collect();
        let n = r2.len();
        let (mut r, mut w, mut f) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        kernel.w_and_grad_factors(&r2, &mut r, &mut w, &mut f);
        for t in 0..n {
            let (w_ref, g_ref) = kernel.w_and_grad(x[t], x[t].length_squared().sqrt());
            let g = CubicSpline::gradient_from(x[t], r[t], f[t]);
            assert_eq!(w[t].to_bits(), w_ref.to_bits(), "W at pair {t}");
            let w_alone = kernel.w(x[t].length());
            assert_eq!(
                kernel.w_from_factors(r[t], w[t]).to_bits(),
                w_alone.to_bits(),
                "W of the per-pair form at pair {t}"
            );
            for c in 0..3 {
                assert_eq!(g[c].to_bits(), g_ref[c].to_bits(), "gradient at pair {t}");
            }
        }
    }
}
