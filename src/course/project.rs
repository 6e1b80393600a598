//! A local transverse Mercator projection on the WGS84 ellipsoid.
//!
//! The course is projected about its own centre (central meridian through it, scale 1
//! on that meridian, origin at the centre), with Krüger's series to fourth order in the
//! third flattening `n` (Karney 2011, "Transverse Mercator with an accuracy of a few
//! nanometers"). Within a few kilometres of the centre the scale differs from 1 by less
//! than `x²/2R² ≈ 3e-7`, so projected lengths are geodesic lengths to far better than
//! the 0.01 % a course needs.

const A_WGS84: f64 = 6_378_137.0;
const F_WGS84: f64 = 1.0 / 298.257_223_563;

/// Transverse Mercator about `(lon0, lat0)`; `x` east and `y` north, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    origin_deg: (f64, f64),
    lon0_rad: f64,
    y0: f64,
    a_rect: f64,
    e: f64,
    alpha: [f64; 4],
    beta: [f64; 4],
    delta: [f64; 4],
}

impl Projection {
    /// The `(lon, lat)` the projection is centred at, degrees.
    pub fn origin_deg(&self) -> (f64, f64) {
        self.origin_deg
    }

    /// The projection centred at `lon0_deg`, `lat0_deg`.
    pub fn centred_at(lon0_deg: f64, lat0_deg: f64) -> Self {
        let f = F_WGS84;
        let n = f / (2.0 - f);
        let (n2, n3, n4) = (n * n, n * n * n, n * n * n * n);
        let a_rect = A_WGS84 / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0);
        let alpha = [
            n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0,
            13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0,
            61.0 * n3 / 240.0 - 103.0 * n4 / 140.0,
            49561.0 * n4 / 161280.0,
        ];
        let beta = [
            n / 2.0 - 2.0 * n2 / 3.0 + 37.0 * n3 / 96.0 - n4 / 360.0,
            n2 / 48.0 + n3 / 15.0 - 437.0 * n4 / 1440.0,
            17.0 * n3 / 480.0 - 37.0 * n4 / 840.0,
            4397.0 * n4 / 161280.0,
        ];
        let delta = [
            2.0 * n - 2.0 * n2 / 3.0 - 2.0 * n3 + 116.0 * n4 / 45.0,
            7.0 * n2 / 3.0 - 8.0 * n3 / 5.0 - 227.0 * n4 / 45.0,
            56.0 * n3 / 15.0 - 136.0 * n4 / 35.0,
            4279.0 * n4 / 630.0,
        ];
        let mut p = Self {
            origin_deg: (lon0_deg, lat0_deg),
            lon0_rad: lon0_deg.to_radians(),
            y0: 0.0,
            a_rect,
            e: (f * (2.0 - f)).sqrt(),
            alpha,
            beta,
            delta,
        };
        p.y0 = p.forward(lon0_deg, lat0_deg)[1];
        p
    }

    /// The centre's longitude, degrees.
    pub fn lon0_deg(&self) -> f64 {
        self.lon0_rad.to_degrees()
    }

    /// `(lon, lat)` in degrees → `[x, y]` in metres.
    pub fn forward(&self, lon_deg: f64, lat_deg: f64) -> [f64; 2] {
        let phi = lat_deg.to_radians();
        let lam = wrap_pi(lon_deg.to_radians() - self.lon0_rad);
        let s = phi.sin();
        let t = (s.atanh() - self.e * (self.e * s).atanh()).sinh();
        let xi_p = t.atan2(lam.cos());
        let eta_p = (lam.sin() / (1.0 + t * t).sqrt()).atanh();
        let (mut xi, mut eta) = (xi_p, eta_p);
        for (j, a) in self.alpha.iter().enumerate() {
            let k = 2.0 * (j + 1) as f64;
            xi += a * (k * xi_p).sin() * (k * eta_p).cosh();
            eta += a * (k * xi_p).cos() * (k * eta_p).sinh();
        }
        [self.a_rect * eta, self.a_rect * xi - self.y0]
    }

    /// `[x, y]` in metres → `(lon, lat)` in degrees.
    pub fn inverse(&self, x: f64, y: f64) -> (f64, f64) {
        let xi = (y + self.y0) / self.a_rect;
        let eta = x / self.a_rect;
        let (mut xi_p, mut eta_p) = (xi, eta);
        for (j, b) in self.beta.iter().enumerate() {
            let k = 2.0 * (j + 1) as f64;
            xi_p -= b * (k * xi).sin() * (k * eta).cosh();
            eta_p -= b * (k * xi).cos() * (k * eta).sinh();
        }
        let chi = (xi_p.sin() / eta_p.cosh()).asin();
        let mut phi = chi;
        for (j, d) in self.delta.iter().enumerate() {
            phi += d * (2.0 * (j + 1) as f64 * chi).sin();
        }
        let lam = eta_p.sinh().atan2(xi_p.cos());
        (wrap_pi(lam + self.lon0_rad).to_degrees(), phi.to_degrees())
    }
}

fn wrap_pi(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let y = (x + PI).rem_euclid(TAU) - PI;
    if y == -PI {
        PI
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use geographiclib_rs::{Geodesic, InverseGeodesic};

    #[test]
    fn round_trip_anywhere() {
        for (lon, lat) in [
            (18.1, 50.5),
            (-95.36, 29.75),
            (144.97, -37.85),
            (179.99, 0.0),
            (-179.99, 65.0),
        ] {
            let p = Projection::centred_at(lon, lat);
            for (dl, dp) in [(0.0, 0.0), (0.03, -0.02), (-0.05, 0.04)] {
                let xy = p.forward(lon + dl, lat + dp);
                let (lo, la) = p.inverse(xy[0], xy[1]);
                let dlon = wrap_pi((lo - lon - dl).to_radians()).to_degrees();
                assert!(
                    dlon.abs() < 1e-9 && (la - lat - dp).abs() < 1e-9,
                    "{lon} {lat}"
                );
            }
        }
    }

    #[test]
    fn distances_are_geodesic_within_a_millionth() {
        let g = Geodesic::wgs84();
        for (lon, lat) in [(18.1, 50.5), (-95.36, 29.75), (10.0, -65.0), (0.0, 0.0)] {
            let p = Projection::centred_at(lon, lat);
            // A 4 km chord in each direction from 2 km off the centre.
            for (a, b) in [((-0.02, -0.02), (0.03, 0.0)), ((0.0, -0.018), (0.0, 0.018))] {
                let (l1, p1) = (lon + a.0, lat + a.1);
                let (l2, p2) = (lon + b.0, lat + b.1);
                let s: f64 = g.inverse(p1, l1, p2, l2);
                let (x1, x2) = (p.forward(l1, p1), p.forward(l2, p2));
                let d = ((x1[0] - x2[0]).powi(2) + (x1[1] - x2[1]).powi(2)).sqrt();
                assert!(((d - s) / s).abs() < 1e-6, "{d} vs {s}");
            }
        }
    }
}
