//! Least-squares sphere fitting: an algebraic (linear) fit for the start,
//! refined by Gauss-Newton on the geometric distances `|x - c| - r`, which is
//! the fit a condyle's surface points call for (the algebraic fit alone is
//! biased on a partial cap with noise).

use crate::{MechError, Result};
use nalgebra::{DMatrix, DVector, Matrix4, Vector3, Vector4};

/// A sphere fitted to surface points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre (m).
    pub centre: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
    /// Root-mean-square geometric residual of the points.
    pub rms: f64,
}

/// Fits a sphere to at least four non-coplanar points.
pub fn fit_sphere(points: &[Vector3<f64>]) -> Result<Sphere> {
    let n = points.len();
    let err = |why: String| MechError::Singular {
        what: format!("sphere fit of {n} points"),
        why,
    };
    if n < 4 {
        return Err(err("need at least 4 points".into()));
    }
    let mean = points.iter().fold(Vector3::zeros(), |s, p| s + p) / n as f64;
    let scale = points.iter().map(|p| (p - mean).norm()).fold(0.0, f64::max);
    if !(scale > 0.0) || !scale.is_finite() {
        return Err(err("points coincide or are not finite".into()));
    }
    // Algebraic: |y|^2 = 2 c.y + k with y = (x - mean)/scale.
    let mut a = DMatrix::zeros(n, 4);
    let mut b = DVector::zeros(n);
    for (i, p) in points.iter().enumerate() {
        let y = (p - mean) / scale;
        a[(i, 0)] = 2.0 * y.x;
        a[(i, 1)] = 2.0 * y.y;
        a[(i, 2)] = 2.0 * y.z;
        a[(i, 3)] = 1.0;
        b[i] = y.norm_squared();
    }
    let svd = a.svd(true, true);
    let s = &svd.singular_values;
    if s.min() < 1e-10 * s.max() {
        return Err(err("points are coplanar or collinear".into()));
    }
    let x = svd.solve(&b, 1e-14).map_err(|e| err(e.to_string()))?;
    let mut c = Vector3::new(x[0], x[1], x[2]);
    let r2 = x[3] + c.norm_squared();
    if !(r2 > 0.0) {
        return Err(err("algebraic fit gave no real radius".into()));
    }
    let mut r = r2.sqrt();
    // Geometric Gauss-Newton in the scaled frame.
    for _ in 0..100 {
        let mut jtj = Matrix4::zeros();
        let mut jtr = Vector4::zeros();
        for p in points {
            let y = (p - mean) / scale;
            let dv = y - c;
            let dist = dv.norm();
            if dist == 0.0 {
                continue;
            }
            let res = dist - r;
            let u = dv / dist;
            let j = Vector4::new(-u.x, -u.y, -u.z, -1.0);
            jtj += j * j.transpose();
            jtr += j * res;
        }
        let step = jtj
            .lu()
            .solve(&(-jtr))
            .ok_or_else(|| err("singular Gauss-Newton step".into()))?;
        c += Vector3::new(step[0], step[1], step[2]);
        r += step[3];
        if step.norm() < 1e-15 {
            break;
        }
    }
    let centre = mean + c * scale;
    let radius = r * scale;
    let rms = (points
        .iter()
        .map(|p| ((p - centre).norm() - radius).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    Ok(Sphere {
        centre,
        radius,
        rms,
    })
}

/// Deterministic points on a spherical cap of half-angle `half_angle` about
/// the direction `axis`: a Fibonacci spiral, the stand-in for a condyle's
/// articular surface when only its centre is known.
pub fn sample_cap(
    centre: Vector3<f64>,
    radius: f64,
    axis: Vector3<f64>,
    half_angle: f64,
    count: usize,
) -> Vec<Vector3<f64>> {
    let w = axis.normalize();
    let t = if w.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = w.cross(&t).normalize();
    let v = w.cross(&u);
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|i| {
            let z = 1.0 - (1.0 - half_angle.cos()) * (i as f64 + 0.5) / count as f64;
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            centre + (w * z + u * rho * phi.cos() + v * rho * phi.sin()) * radius
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SplitMix64 and Box-Muller: reproducible noise without a dependency.
    struct Noise(u64);
    impl Noise {
        fn uniform(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn gauss(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-300);
            let u2 = self.uniform();
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        }
    }

    #[test]
    fn recovers_known_spheres_without_noise() {
        for (c, r, ax, half) in [
            (
                Vector3::new(0.116, 0.089, -0.004),
                0.0215,
                Vector3::new(0.0, 1.0, -0.3),
                1.0,
            ),
            (
                Vector3::new(0.064, 0.098, -0.003),
                0.0235,
                Vector3::new(0.0, 0.7, -0.7),
                0.6,
            ),
            (Vector3::new(-1.0, 2.0, 3.0), 5.0, Vector3::x(), 3.0),
        ] {
            let pts = sample_cap(c, r, ax, half, 200);
            let s = fit_sphere(&pts).unwrap();
            assert!((s.centre - c).norm() < 1e-12 * (1.0 + c.norm()), "{:?}", s);
            assert!((s.radius - r).abs() < 1e-12 * (1.0 + r));
            assert!(s.rms < 1e-12 * r);
        }
    }

    #[test]
    fn noisy_cap_fit_is_within_the_noise() {
        let c = Vector3::new(0.116, 0.089, -0.004);
        let r = 0.0215;
        let sigma = 1e-4; // 0.1 mm
        let mut noise = Noise(42);
        let pts: Vec<_> = sample_cap(c, r, Vector3::new(0.0, 1.0, -0.5), 1.2, 2000)
            .into_iter()
            .map(|p| p + Vector3::new(noise.gauss(), noise.gauss(), noise.gauss()) * sigma)
            .collect();
        let s = fit_sphere(&pts).unwrap();
        // Residual rms equals the radial part of the noise (sigma).
        assert!((s.rms / sigma - 1.0).abs() < 0.1, "rms {}", s.rms);
        // Errors within 4 standard errors of the Gauss-Newton covariance
        // sigma^2 (J^T J)^-1 at the fit (a cap fixes its centre worse than
        // a whole sphere, by about 10x here).
        let mut jtj = Matrix4::zeros();
        for p in &pts {
            let u = (p - s.centre).normalize();
            let j = Vector4::new(-u.x, -u.y, -u.z, -1.0);
            jtj += j * j.transpose();
        }
        let cov = jtj.try_inverse().unwrap() * sigma * sigma;
        let se_c = (cov[(0, 0)] + cov[(1, 1)] + cov[(2, 2)]).sqrt();
        let se_r = cov[(3, 3)].sqrt();
        assert!(
            (s.centre - c).norm() < 4.0 * se_c,
            "centre off by {} (se {se_c})",
            (s.centre - c).norm()
        );
        assert!(
            (s.radius - r).abs() < 4.0 * se_r,
            "radius off by {} (se {se_r})",
            s.radius - r
        );
        // A partial cap fixes the centre worse than points all round would.
        assert!(se_c > 3.0 * sigma / (2000f64).sqrt());
    }

    #[test]
    fn coplanar_points_are_rejected() {
        let pts: Vec<_> = (0..10)
            .map(|i| Vector3::new(i as f64, (i * i) as f64, 0.0))
            .collect();
        assert!(fit_sphere(&pts).is_err());
    }
}
