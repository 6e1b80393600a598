//! A branch-free `atan2` for the surface's hot loop.
//!
//! The library `atan2` is a function call with branches, which keeps the compiler from
//! evaluating several poses at once. This one is straight-line code that inlines and
//! vectorises: reduce to `|u| ≤ tan(π/8)` (swapping the arguments and using
//! `atan t = π/4 + atan((t − 1)/(t + 1))` — one division either way), then Cephes'
//! rational approximation `atan u = u + u·z·P(z)/Q(z)`, `z = u²`, accurate to about one
//! unit in the last place on that interval. Tests compare it with `f64::atan2`.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

const P: [f64; 5] = [
    -8.750_608_600_031_904e-1,
    -1.615_753_718_733_365e1,
    -7.500_855_792_314_705e1,
    -1.228_866_684_490_136e2,
    -6.485_021_904_942_025e1,
];
const Q: [f64; 5] = [
    2.485_846_490_142_306e1,
    1.650_270_098_316_988e2,
    4.328_810_604_912_903e2,
    4.853_903_996_359_137e2,
    1.945_506_571_482_614e2,
];
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;

/// `atan2(y, x)` in `(−π, π]`, without branches.
#[inline(always)]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let num = if swap { ax } else { ay };
    let den = if swap { ay } else { ax };
    // t = num/den in [0, 1]; fold t > tan(π/8) with the π/4 identity.
    let big = num > TAN_PI_8 * den;
    let u = if big {
        (num - den) / (num + den)
    } else {
        num / den
    };
    // atan2(0, 0) is 0: 0/0 above is NaN, replaced here.
    let u = if den > 0.0 { u } else { 0.0 };
    let z = u * u;
    let p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    let q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    let mut r = u + u * z * (p / q);
    r += if big { FRAC_PI_4 } else { 0.0 };
    r = if swap { FRAC_PI_2 - r } else { r };
    r = if x < 0.0 { PI - r } else { r };
    if y < 0.0 {
        -r
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn special_points() {
        for (y, x) in [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-1.0, -1.0),
            (0.0, 0.0),
        ] {
            assert!((atan2(y, x) - f64::atan2(y, x)).abs() < 1e-15, "{y} {x}");
        }
    }

    proptest! {
        #[test]
        fn matches_the_library(y in -1e3f64..1e3, x in -1e3f64..1e3, scale in -20i32..20) {
            let s = 10f64.powi(scale);
            let (a, b) = (atan2(y * s, x), f64::atan2(y * s, x));
            // Within 2 ulp of the angle, and relatively exact for tiny angles.
            prop_assert!((a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1e-300), "{a} vs {b}");
        }
    }
}
