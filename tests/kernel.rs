//! The cubic spline kernel: normalisation and gradient.

use rankine::primitives::kernel::CubicSpline;
use rankine::{Real, Vec3};

/// The integral of W over its support is 1. Midpoint rule on a grid of spacing h/60: the rule's
/// error is O((spacing/h)^2) ~ 3e-4 for this piecewise-cubic kernel, so a 1e-3 bound can only
/// fail if the normalisation constant or the polynomial is wrong.
#[test]
fn kernel_integrates_to_one() {
    let h = 0.04;
    let k = CubicSpline::new(h as Real);
    let n = 60i32;
    let d = h / n as f64;
    let mut sum = 0.0f64;
    for i in -n..n {
        for j in -n..n {
            for l in -n..n {
                let p = [
                    (i as f64 + 0.5) * d,
                    (j as f64 + 0.5) * d,
                    (l as f64 + 0.5) * d,
                ];
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                sum += k.w(r as Real) as f64 * d * d * d;
            }
        }
    }
    assert!((sum - 1.0).abs() < 1e-3, "integral of W = {sum}");
}

/// W is zero at and beyond the support and positive inside; W(0) is the documented 8/(pi h^3).
#[test]
fn kernel_support_and_peak() {
    let h = 0.04;
    let k = CubicSpline::new(h);
    assert_eq!(k.w(h), 0.0);
    assert_eq!(k.w(1.5 * h), 0.0);
    assert!(k.w(0.99 * h) > 0.0);
    let w0 = 8.0 / (std::f64::consts::PI * (h as f64).powi(3));
    assert!(((k.w_zero() as f64) - w0).abs() / w0 < 1e-6);
    assert!((k.w(0.0) - k.w_zero()).abs() <= 1e-6 * k.w_zero());
}

/// grad W matches a central finite difference of W along each axis. The step is h/1000 in single
/// precision: truncation error O(step^2 W''') is ~1e-6 of |grad W|, rounding error ~ eps W / step
/// ~ 1e-4 of the gradient scale W(0)/h; the bound 2e-3 of that scale allows both, not a wrong
/// sign or factor.
#[test]
fn gradient_matches_finite_difference() {
    let h: Real = 0.04;
    let k = CubicSpline::new(h);
    let scale = k.w_zero() / h;
    let eps = h / 1000.0;
    let mut worst: Real = 0.0;
    for s in 0..500 {
        // Deterministic pseudo-random directions and radii covering both kernel pieces.
        let a = (s as Real) * 2.399_963;
        let z = 1.0 - 2.0 * ((s as Real) + 0.5) / 500.0;
        let rho = (1.0 - z * z).sqrt();
        let dir = Vec3::new(rho * a.cos(), rho * a.sin(), z);
        let x = dir * (h * (0.02 + 0.96 * ((s * 37 % 500) as Real) / 500.0));
        let g = k.grad_w(x, x.length());
        for axis in 0..3 {
            let mut e = Vec3::ZERO;
            e[axis] = eps;
            let fd = (k.w((x + e).length()) - k.w((x - e).length())) / (2.0 * eps);
            worst = worst.max((fd - g[axis]).abs() / scale);
        }
        let (w, g2) = k.w_and_grad(x, x.length());
        assert_eq!(w, k.w(x.length()));
        assert!(
            (g2 - g).length() <= 1e-5 * scale,
            "w_and_grad disagrees with grad_w"
        );
    }
    assert!(
        worst < 2e-3,
        "largest finite-difference mismatch {worst} of W(0)/h"
    );
}

/// The gradient points from x_i towards x_j (dW/dr < 0) and vanishes at r = 0 and r >= h.
#[test]
fn gradient_direction_and_limits() {
    let k = CubicSpline::new(0.04);
    let x = Vec3::new(0.01, 0.0, 0.0); // x_i - x_j along +x: j lies at -x from i.
    assert!(k.grad_w(x, 0.01).x < 0.0);
    assert_eq!(k.grad_w(Vec3::ZERO, 0.0), Vec3::ZERO);
    assert_eq!(k.grad_w(Vec3::new(0.05, 0.0, 0.0), 0.05), Vec3::ZERO);
}
