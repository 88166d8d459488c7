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

    /// W(r) and grad_i W(x_i - x_j) together, for `x = x_i - x_j` with length `r < h`, sharing
    /// one division (1/m^3, 1/m^4).
    #[inline(always)]
    pub fn w_and_grad(&self, x: Vec3, r: Real) -> (Real, Vec3) {
        let q = r * self.inv_h;
        let t = 1.0 - q;
        let (w, dw) = if q <= 0.5 {
            let q2 = q * q;
            (
                self.k * (6.0 * q2 * q - 6.0 * q2 + 1.0),
                self.l * q * (3.0 * q - 2.0),
            )
        } else {
            (self.k * 2.0 * t * t * t, -self.l * t * t)
        };
        if r > 1.0e-9 {
            (w, x * (dw * self.inv_h / r))
        } else {
            (w, Vec3::ZERO)
        }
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
