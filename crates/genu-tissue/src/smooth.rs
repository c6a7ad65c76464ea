//! A smooth signed distance to a triangle mesh: the implicit moving least
//! squares (IMLS) surface of its faces,
//!
//!   f(x) = sum_j w_j(x) m_j . (x - c_j) / sum_j w_j(x),
//!   w_j(x) = A_j psi(|x - c_j| / h),  psi(t) = (1 - t)^4 (4 t + 1) on [0, 1),
//!
//! over the faces j (centroid c_j, outward unit normal m_j, area A_j) within
//! the support radius h. psi is Wendland's C2 kernel, so f is twice
//! continuously differentiable wherever some face is within h: unlike the
//! faceted surface, whose gradient jumps by the dihedral angle at every
//! edge, it has no kinks for an equilibrium solver to stall on. On a plane f
//! is the exact signed distance; on a surface of curvature radius R it
//! differs from it by O(h^2 / R). Faces are found through a uniform grid of
//! cell h over their centroids.

use nalgebra::{Matrix3, Vector3};

/// Cells of the patch grid per support radius (one measured fastest: with
/// two or three the finer cells cost more than the patches they skip).
const GRID_PER_RADIUS: f64 = 1.0;

/// The IMLS surface of one mesh (body frame).
#[derive(Debug, Clone)]
pub struct SmoothSurface {
    h: f64,
    centroids: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
    areas: Vec<f64>,
    /// -20 A_j / h^2 per patch: the weight gradient's factor.
    grad_factor: Vec<f64>,
    /// A scalar per patch (area-weighted mean of its faces' values) for
    /// [`SmoothSurface::field`]; zero unless given.
    values: Vec<f64>,
    origin: Vector3<f64>,
    dims: [usize; 3],
    /// Patches of cell k: start[k]..start[k + 1] (stored in cell order).
    start: Vec<u32>,
    /// A lower bound of f per cell of a finer grid ([`Bound`]).
    bound: Bound,
}

/// Per cell of side `cell` over the patches' box grown by h: a lower bound
/// of f anywhere in the cell, min over the patches that can be within h of
/// it of m_j . (centre - c_j) - |m_j|_1 cell / 2 (f is a weighted mean of
/// m_j . (x - c_j)). Where it is positive the point is surely outside, and
/// the sum over the support is skipped: exact, and most casting triangles
/// near the target are outside it.
#[derive(Debug, Clone)]
struct Bound {
    /// 1 / cell: a point's cell by a product (one rounding from the
    /// quotient's, far below the bound's 1 nm slack).
    per_cell: f64,
    origin: Vector3<f64>,
    dims: [usize; 3],
    lower: Vec<f32>,
}

impl Bound {
    fn new(
        centroids: &[Vector3<f64>],
        normals: &[Vector3<f64>],
        lo: &Vector3<f64>,
        hi: &Vector3<f64>,
        h: f64,
    ) -> Bound {
        let cell = h / 4.0;
        let origin = lo - Vector3::repeat(h);
        let dims = [0, 1, 2].map(|i| ((hi[i] - lo[i] + 2.0 * h) / cell).ceil() as usize + 1);
        let mut lower = vec![f32::INFINITY; dims[0] * dims[1] * dims[2]];
        let reach = h + cell * 3f64.sqrt() / 2.0;
        for (c, m) in centroids.iter().zip(normals) {
            let slack = (m.x.abs() + m.y.abs() + m.z.abs()) * cell / 2.0;
            let k0 = [0, 1, 2].map(|i| {
                (((c[i] - reach - origin[i]) / cell).floor().max(0.0) as usize).min(dims[i] - 1)
            });
            let k1 = [0, 1, 2].map(|i| {
                (((c[i] + reach - origin[i]) / cell).floor().max(0.0) as usize).min(dims[i] - 1)
            });
            for kz in k0[2]..=k1[2] {
                for ky in k0[1]..=k1[1] {
                    for kx in k0[0]..=k1[0] {
                        let centre = origin
                            + Vector3::new(kx as f64 + 0.5, ky as f64 + 0.5, kz as f64 + 0.5)
                                * cell;
                        let u = centre - c;
                        if u.norm_squared() <= reach * reach {
                            let slot = &mut lower[(kz * dims[1] + ky) * dims[0] + kx];
                            // Lowered by 1 nm, more than f32 rounds values
                            // of a few mm (|b| < h + reach), so it stays a
                            // lower bound.
                            *slot = slot.min((m.dot(&u) - slack - 1e-9) as f32);
                        }
                    }
                }
            }
        }
        Bound {
            per_cell: 1.0 / cell,
            origin,
            dims,
            lower,
        }
    }

    /// Whether f at x can be negative (false: surely positive or no patch
    /// within h).
    fn may_be_inside(&self, x: &Vector3<f64>) -> bool {
        let rel = (x - self.origin) * self.per_cell;
        let mut k = [0usize; 3];
        for i in 0..3 {
            if !(rel[i] >= 0.0) || rel[i] >= self.dims[i] as f64 {
                return false;
            }
            k[i] = rel[i] as usize;
        }
        self.lower[(k[2] * self.dims[1] + k[1]) * self.dims[0] + k[0]] <= 0.0
    }
}

/// f, its gradient and (when asked) its Hessian at a point.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// f at the point (about the signed distance, m).
    pub value: f64,
    /// Its gradient.
    pub gradient: Vector3<f64>,
    /// Its Hessian (zero when not asked for).
    pub hessian: Matrix3<f64>,
}

/// How far (a fraction of h) a point may move from where its
/// [`NearPatches`] were found before they are searched again: the cached
/// list holds the patches within (1 + NEAR_MARGIN) h, about 40 % more than
/// within h on a surface, and a casting triangle moves by much less than
/// 0.5 mm within a frame's solve and between frames of a trial.
pub const NEAR_MARGIN: f64 = 1.0 / 6.0;

/// The patches near one point, kept between evaluations
/// ([`SmoothSurface::sample_near`]): a cache of a search, so results never
/// depend on it.
#[derive(Debug, Clone, Default)]
pub struct NearPatches {
    at: Vector3<f64>,
    filled: bool,
    patches: Vec<u32>,
}

/// The sums of [`SmoothSurface::value`].
#[derive(Default)]
struct ValueSum {
    w: f64,
    n: f64,
}

impl ValueSum {
    #[inline(always)]
    fn add(&mut self, s: &SmoothSurface, j: usize, u: &Vector3<f64>, r2: f64) {
        self.add_at(s, j, u, r2.sqrt() / s.h);
    }

    /// With t = |u| / h.
    #[inline(always)]
    fn add_at(&mut self, s: &SmoothSurface, j: usize, u: &Vector3<f64>, t: f64) {
        let s1 = 1.0 - t;
        let wj = s.areas[j] * (s1 * s1) * (s1 * s1) * (4.0 * t + 1.0);
        self.w += wj;
        self.n += wj * s.normals[j].dot(u);
    }

    fn value(&self) -> Option<f64> {
        (self.w > 0.0).then(|| self.n / self.w)
    }
}

/// The sums of [`SmoothSurface::sample`]. The Hessians of W = sum w_j and
/// N = sum w_j sigma_j, with H w_j = c_j ((1 - t)^3 I - k_j u u^T),
/// c_j = -20 A_j / h^2, k_j = 3 (1 - t)^2 / (r h): sum H w_j = a_w I - B_w,
/// sum sigma_j H w_j = a_n I - B_n, and the cross terms
/// sum grad w_j m_j^T = C (H N = a_n I - B_n + C + C^T).
struct SampleSum {
    with_hessian: bool,
    w: f64,
    n: f64,
    dw: Vector3<f64>,
    dn: Vector3<f64>,
    a_w: f64,
    a_n: f64,
    /// B_w and B_n, symmetric: entries 00, 01, 02, 11, 12, 22.
    b_w: [f64; 6],
    b_n: [f64; 6],
    cross: Matrix3<f64>,
}

/// The symmetric matrix of entries 00, 01, 02, 11, 12, 22.
fn symmetric(b: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(b[0], b[1], b[2], b[1], b[3], b[4], b[2], b[4], b[5])
}

impl SampleSum {
    fn new(with_hessian: bool) -> Self {
        SampleSum {
            with_hessian,
            w: 0.0,
            n: 0.0,
            dw: Vector3::zeros(),
            dn: Vector3::zeros(),
            a_w: 0.0,
            a_n: 0.0,
            b_w: [0.0; 6],
            b_n: [0.0; 6],
            cross: Matrix3::zeros(),
        }
    }

    #[inline(always)]
    fn add(&mut self, s: &SmoothSurface, j: usize, u: &Vector3<f64>, r2: f64) {
        let r = r2.sqrt();
        self.add_at(s, j, u, r, r / s.h);
    }

    /// With r = |u| and t = r / h.
    #[inline(always)]
    fn add_at(&mut self, s: &SmoothSurface, j: usize, u: &Vector3<f64>, r: f64, t: f64) {
        let h = s.h;
        let s1 = 1.0 - t;
        let s3 = s1 * s1 * s1;
        let a = s.areas[j];
        let m = &s.normals[j];
        let sigma = m.dot(u);
        // w = A psi, grad w = -20 A (1 - t)^3 u / h^2.
        let wj = a * s3 * s1 * (4.0 * t + 1.0);
        let c = s.grad_factor[j];
        let gj = u * (c * s3);
        self.w += wj;
        self.n += wj * sigma;
        self.dw += gj;
        self.dn += gj * sigma + m * wj;
        if self.with_hessian {
            self.a_w += c * s3;
            self.a_n += c * s3 * sigma;
            if r > 0.0 {
                let ck = c * 3.0 * s1 * s1 / (r * h);
                let cs = ck * sigma;
                let uu = [
                    u.x * u.x,
                    u.x * u.y,
                    u.x * u.z,
                    u.y * u.y,
                    u.y * u.z,
                    u.z * u.z,
                ];
                for k in 0..6 {
                    self.b_w[k] += uu[k] * ck;
                    self.b_n[k] += uu[k] * cs;
                }
            }
            self.cross += gj * m.transpose();
        }
    }

    fn sample(&self) -> Option<Sample> {
        let w = self.w;
        if !(w > 0.0) {
            return None;
        }
        let f = self.n / w;
        let g = (self.dn - self.dw * f) / w;
        let hessian = if self.with_hessian {
            // (H N - f H W - g dW^T - dW g^T) / W.
            let (b_w, b_n) = (symmetric(&self.b_w), symmetric(&self.b_n));
            let hnw = Matrix3::identity() * (self.a_n - f * self.a_w) - (b_n - b_w * f)
                + self.cross
                + self.cross.transpose();
            (hnw - g * self.dw.transpose() - self.dw * g.transpose()) / w
        } else {
            Matrix3::zeros()
        };
        Some(Sample {
            value: f,
            gradient: g,
            hessian,
        })
    }
}

impl SmoothSurface {
    /// The surface of the faces (centroid, outward unit normal, area) with
    /// support radius `h` (m, positive). Faces are first merged into patches
    /// of about h / 3 (area-weighted centroid and normal, summed area): some
    /// 30 patches per support instead of every face (the surface stays C2;
    /// a plane stays exact).
    pub fn new(
        centroids: &[Vector3<f64>],
        normals: &[Vector3<f64>],
        areas: &[f64],
        h: f64,
    ) -> SmoothSurface {
        Self::with_values(centroids, normals, areas, &vec![0.0; areas.len()], h)
    }

    /// As [`SmoothSurface::new`], with a scalar per face (e.g. the
    /// cartilage thickness under it) that [`SmoothSurface::field`]
    /// interpolates with the surface's own weights.
    pub fn with_values(
        centroids: &[Vector3<f64>],
        normals: &[Vector3<f64>],
        areas: &[f64],
        values: &[f64],
        h: f64,
    ) -> SmoothSurface {
        let (centroids, normals, areas, values) =
            patches(centroids, normals, areas, values, h / 3.0);
        let (centroids, normals, areas) = (&centroids[..], &normals[..], &areas[..]);
        let lo = centroids
            .iter()
            .fold(Vector3::repeat(f64::INFINITY), |a, c| a.inf(c));
        let hi = centroids
            .iter()
            .fold(Vector3::repeat(f64::NEG_INFINITY), |a, c| a.sup(c));
        let grid = h / GRID_PER_RADIUS;
        let dims = [0, 1, 2].map(|i| (((hi[i] - lo[i]) / grid).floor() as usize + 1).max(1));
        let cell_of = |c: &Vector3<f64>| {
            let k = [0, 1, 2].map(|i| (((c[i] - lo[i]) / grid).floor() as usize).min(dims[i] - 1));
            (k[2] * dims[1] + k[1]) * dims[0] + k[0]
        };
        let ncell = dims[0] * dims[1] * dims[2];
        let mut count = vec![0u32; ncell + 1];
        for c in centroids {
            count[cell_of(c) + 1] += 1;
        }
        for k in 0..ncell {
            count[k + 1] += count[k];
        }
        let mut fill = count.clone();
        let mut order = vec![0u32; centroids.len()];
        for (j, c) in centroids.iter().enumerate() {
            let k = cell_of(c);
            order[fill[k] as usize] = j as u32;
            fill[k] += 1;
        }
        let bound = Bound::new(centroids, normals, &lo, &hi, h);
        // Stored in cell order, so that a cell's patches are contiguous.
        let pick = |v: &[Vector3<f64>]| order.iter().map(|&j| v[j as usize]).collect::<Vec<_>>();
        let pick_f = |v: &[f64]| order.iter().map(|&j| v[j as usize]).collect::<Vec<_>>();
        let (centroids, normals, areas, values) = (
            pick(centroids),
            pick(normals),
            pick_f(areas),
            pick_f(&values),
        );
        SmoothSurface {
            h,
            centroids,
            normals,
            grad_factor: areas.iter().map(|a| -20.0 * a / (h * h)).collect(),
            areas,
            values,
            origin: lo,
            dims,
            start: count,
            bound,
        }
    }

    /// The support radius h (m).
    pub fn radius(&self) -> f64 {
        self.h
    }

    /// Calls `visit(j, x - c_j, |x - c_j|^2)` for every patch j within h
    /// of x; false when x is outside the grid (no patch can be within h).
    fn for_each_near(&self, x: &Vector3<f64>, visit: impl FnMut(usize, Vector3<f64>, f64)) -> bool {
        self.for_each_within(x, self.h, visit)
    }

    /// As [`SmoothSurface::for_each_near`] within `radius` (at least h) of
    /// x. Patches are visited in increasing index (they are stored in cell
    /// order), whatever the radius.
    fn for_each_within(
        &self,
        x: &Vector3<f64>,
        radius: f64,
        mut visit: impl FnMut(usize, Vector3<f64>, f64),
    ) -> bool {
        let h = radius;
        let grid = self.h / GRID_PER_RADIUS;
        let rel = (x - self.origin) / grid;
        let reach = radius / grid;
        let mut range = [(0usize, 0usize); 3];
        for i in 0..3 {
            let (a, b) = ((rel[i] - reach).floor(), (rel[i] + reach).floor());
            if b < 0.0 || a > (self.dims[i] - 1) as f64 {
                return false;
            }
            range[i] = (a.max(0.0) as usize, (b as usize).min(self.dims[i] - 1));
        }
        // Squared distance from x to the slab of cells k along axis i.
        let gap = |i: usize, k: usize| {
            let (lo, hi) = (k as f64, k as f64 + 1.0);
            let d = if rel[i] < lo {
                lo - rel[i]
            } else if rel[i] > hi {
                rel[i] - hi
            } else {
                0.0
            };
            d * d * grid * grid
        };
        let h2 = h * h;
        for kz in range[2].0..=range[2].1 {
            let gz = gap(2, kz);
            if gz >= h2 {
                continue;
            }
            for ky in range[1].0..=range[1].1 {
                if gz + gap(1, ky) >= h2 {
                    continue;
                }
                let row = (kz * self.dims[1] + ky) * self.dims[0];
                let (s, e) = (
                    self.start[row + range[0].0] as usize,
                    self.start[row + range[0].1 + 1] as usize,
                );
                for j in s..e {
                    let u = x - self.centroids[j];
                    let r2 = u.norm_squared();
                    if r2 < h2 {
                        visit(j, u, r2);
                    }
                }
            }
        }
        true
    }

    /// Whether f at x can be negative (x inside the surface); false when
    /// it surely is not (a cheap test before [`SmoothSurface::value`]).
    pub fn may_be_inside(&self, x: &Vector3<f64>) -> bool {
        self.bound.may_be_inside(x)
    }

    /// f at x alone (cheaper than [`SmoothSurface::sample`]); None where no
    /// patch is within h.
    pub fn value(&self, x: &Vector3<f64>) -> Option<f64> {
        let mut sum = ValueSum::default();
        self.for_each_near(x, |j, u, r2| sum.add(self, j, &u, r2));
        sum.value()
    }

    /// f at x with its gradient (and Hessian when `with_hessian`, else
    /// zero); None where no patch is within h (far from the surface).
    pub fn sample(&self, x: &Vector3<f64>, with_hessian: bool) -> Option<Sample> {
        let mut sum = SampleSum::new(with_hessian);
        self.for_each_near(x, |j, u, r2| sum.add(self, j, &u, r2));
        sum.sample()
    }

    /// [`SmoothSurface::value`] at x and, where `keep` accepts it,
    /// [`SmoothSurface::sample`] (bit for bit the same results), from one
    /// search of the patches within h: `near` holds the patches within
    /// (1 + NEAR_MARGIN) h of a point it was filled at, and serves every
    /// x within NEAR_MARGIN h of that point (a triangle that moves little
    /// between the evaluations of a solve searches the grid once);
    /// `found` is a buffer. None where `value` is None, `keep` refuses it
    /// or `sample` is None.
    pub fn sample_near(
        &self,
        x: &Vector3<f64>,
        with_hessian: bool,
        near: &mut NearPatches,
        found: &mut Vec<(u32, Vector3<f64>, f64, f64)>,
        keep: impl Fn(f64) -> bool,
    ) -> Option<Sample> {
        let h = self.h;
        // Any patch within h of x is within (1 + margin) h of `near.at`
        // when x is within margin h of it; the check's slack covers rounding.
        let valid =
            near.filled && (x - near.at).norm_squared() <= (NEAR_MARGIN * h * (1.0 - 1e-6)).powi(2);
        if !valid {
            near.patches.clear();
            let list = &mut near.patches;
            self.for_each_within(x, (1.0 + NEAR_MARGIN) * h, |j, _, _| list.push(j as u32));
            near.at = *x;
            near.filled = true;
        }
        // The patches within h, in increasing index as for_each_near visits
        // them, with |u| and |u| / h.
        let h2 = h * h;
        found.clear();
        for &j in &near.patches {
            let u = x - self.centroids[j as usize];
            let r2 = u.norm_squared();
            if r2 < h2 {
                let r = r2.sqrt();
                found.push((j, u, r, r / h));
            }
        }
        let mut value = ValueSum::default();
        for (j, u, _, t) in found.iter() {
            value.add_at(self, *j as usize, u, *t);
        }
        if !value.value().is_some_and(keep) {
            return None;
        }
        let mut sum = SampleSum::new(with_hessian);
        for (j, u, r, t) in found.iter() {
            sum.add_at(self, *j as usize, u, *r, *t);
        }
        sum.sample()
    }

    /// The faces' values of [`SmoothSurface::with_values`] at x,
    /// v(x) = sum_j w_j(x) v_j / sum_j w_j(x) with the surface's weights,
    /// and its gradient; None where no patch is within h. Smooth (C2) as
    /// f is; constant where every nearby face has the same value.
    pub fn field(&self, x: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let h = self.h;
        let c = -20.0 / (h * h);
        let (mut w, mut n) = (0.0, 0.0);
        let (mut dw, mut dn) = (Vector3::zeros(), Vector3::zeros());
        self.for_each_near(x, |j, u, r2| {
            let t = r2.sqrt() / h;
            let s1 = 1.0 - t;
            let s3 = s1 * s1 * s1;
            let a = self.areas[j];
            let wj = a * s3 * s1 * (4.0 * t + 1.0);
            let gj = u * (c * a * s3);
            w += wj;
            n += wj * self.values[j];
            dw += gj;
            dn += gj * self.values[j];
        });
        if !(w > 0.0) {
            return None;
        }
        let v = n / w;
        Some((v, (dn - dw * v) / w))
    }
}

/// Faces merged by the cell of side `cell` their centroid falls in, and
/// by orientation (faces whose normals differ by more than 60 deg, e.g. the
/// two sides of a thin part, stay apart).
/// A patch's value is the area-weighted mean of its faces' values.
type Patches = (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Vec<f64>, Vec<f64>);

fn patches(
    centroids: &[Vector3<f64>],
    normals: &[Vector3<f64>],
    areas: &[f64],
    values: &[f64],
    cell: f64,
) -> Patches {
    let mut keyed: Vec<((i64, i64, i64), usize)> = centroids
        .iter()
        .enumerate()
        .map(|(j, c)| {
            (
                (
                    (c.x / cell).floor() as i64,
                    (c.y / cell).floor() as i64,
                    (c.z / cell).floor() as i64,
                ),
                j,
            )
        })
        .collect();
    keyed.sort_unstable();
    let (mut cs, mut ns, mut as_, mut vs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut start = 0;
    while start < keyed.len() {
        let mut end = start;
        while end < keyed.len() && keyed[end].0 == keyed[start].0 {
            end += 1;
        }
        // Within a cell, group around the first remaining face's normal.
        let mut left: Vec<usize> = keyed[start..end].iter().map(|k| k.1).collect();
        while let Some(&first) = left.first() {
            let (group, rest): (Vec<usize>, Vec<usize>) = left
                .iter()
                .partition(|&&j| normals[j].dot(&normals[first]) > 0.5);
            let area: f64 = group.iter().map(|&j| areas[j]).sum();
            let c = group
                .iter()
                .map(|&j| centroids[j] * areas[j])
                .sum::<Vector3<f64>>()
                / area;
            let n = group
                .iter()
                .map(|&j| normals[j] * areas[j])
                .sum::<Vector3<f64>>()
                .normalize();
            let v = group.iter().map(|&j| values[j] * areas[j]).sum::<f64>() / area;
            cs.push(c);
            ns.push(n);
            as_.push(area);
            vs.push(v);
            left = rest;
        }
        start = end;
    }
    (cs, ns, as_, vs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::testing;
    use crate::contact::ContactMesh;

    fn surface(mesh: &crate::mesh::Mesh, h: f64) -> SmoothSurface {
        let m = ContactMesh::new("m", mesh).expect("mesh");
        SmoothSurface::new(m.centroids(), m.normals(), m.areas(), h)
    }

    #[test]
    fn a_plane_gives_its_exact_signed_distance() {
        let s = surface(&testing::flat(0.04, 20), 3e-3);
        for x in [
            Vector3::new(0.001, -0.002, 0.0007),
            Vector3::new(-0.005, 0.003, -0.0012),
        ] {
            let p = s.sample(&x, true).expect("near");
            assert!((p.value - x.z).abs() < 1e-15, "{} vs {}", p.value, x.z);
            assert!((p.gradient - Vector3::z()).norm() < 1e-12);
            assert!(p.hessian.norm() < 1e-9, "{}", p.hessian);
        }
        assert!(s.sample(&Vector3::new(0.0, 0.0, 0.01), false).is_none());
    }

    /// The cell bound never rules out a point that is inside: over a
    /// lattice of points around a sphere cap, every point with f < 0 passes
    /// the test, and most points outside by more than 1 mm do not.
    #[test]
    fn the_bound_keeps_every_inside_point() {
        let r = 0.02;
        let s = surface(&testing::sphere_cap(r, 0.8, 40, 120), 3e-3);
        let (mut inside, mut far, mut far_skipped) = (0, 0, 0);
        for i in 0..40 {
            for j in 0..40 {
                for k in 0..24 {
                    let x = Vector3::new(
                        -0.012 + 6e-4 * i as f64,
                        -0.012 + 6e-4 * j as f64,
                        -0.0215 + 2.5e-4 * k as f64,
                    );
                    let v = s.value(&x);
                    if v.is_some_and(|f| f < 0.0) {
                        inside += 1;
                        assert!(
                            s.may_be_inside(&x),
                            "inside point {x:?} (f {v:?}) ruled out"
                        );
                    }
                    if v.is_some_and(|f| f > 1e-3) {
                        far += 1;
                        far_skipped += usize::from(!s.may_be_inside(&x));
                    }
                }
            }
        }
        eprintln!("{inside} inside points kept; {far_skipped} of {far} points outside by more than 1 mm skipped");
        assert!(
            inside > 1000 && far_skipped * 2 > far,
            "{inside} {far_skipped} {far}"
        );
    }

    /// A point walking over a sphere cap in steps of 0.03 mm (so that its
    /// cached patches are reused and, every few steps, searched again):
    /// sample_near gives value and sample bit for bit, with one search per
    /// margin's travel.
    #[test]
    fn the_cached_search_gives_the_same_bits() {
        let r = 0.02;
        let s = surface(&testing::sphere_cap(r, 0.8, 40, 120), 3e-3);
        let (mut near, mut found) = (NearPatches::default(), Vec::new());
        let (mut searches, mut last) = (0, Vector3::repeat(f64::NAN));
        let (mut inside, mut outside) = (0, 0);
        for k in 0..200 {
            let a = 0.3 * (k as f64 / 200.0 - 0.5);
            let x = Vector3::new(a.sin(), 0.1 * a.cos(), -1.0).normalize()
                * (r + 4e-4 * (0.05 * k as f64).sin());
            let value = s.value(&x);
            let got = s.sample_near(&x, true, &mut near, &mut found, |f| f < 0.0);
            if near.at != last {
                searches += 1;
                last = near.at;
            }
            match value {
                Some(f) if f < 0.0 => {
                    inside += 1;
                    let (a, b) = (got.expect("inside"), s.sample(&x, true).expect("near"));
                    assert_eq!(a.value.to_bits(), b.value.to_bits());
                    assert!(a.gradient.iter().zip(&b.gradient).all(|(p, q)| p == q));
                    assert!(a.hessian.iter().zip(&b.hessian).all(|(p, q)| p == q));
                }
                _ => {
                    outside += 1;
                    assert!(got.is_none(), "{x:?}: {value:?}");
                }
            }
        }
        eprintln!("{inside} inside, {outside} outside, {searches} searches");
        assert!(inside > 50 && outside > 50, "{inside} {outside}");
        assert!(searches > 5 && searches < 100, "{searches} searches");
    }

    /// On a sphere cap: close to the signed distance, and gradient and
    /// Hessian are the derivatives of the value (central differences).
    #[test]
    fn sphere_distance_and_derivatives() {
        let r = 0.02;
        let s = surface(&testing::sphere_cap(r, 0.8, 40, 120), 2.5e-3);
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        for (i, dir) in [
            Vector3::new(0.1, 0.2, -1.0),
            Vector3::new(-0.3, 0.1, -1.0),
            Vector3::new(0.2, -0.35, -1.0),
        ]
        .iter()
        .enumerate()
        {
            let x = dir.normalize() * (r - 0.0006 + 0.0004 * i as f64);
            let p = s.sample(&x, true).expect("near");
            worst.0 = worst.0.max((p.value - (x.norm() - r)).abs());
            let e = 1e-7;
            for k in 0..3 {
                let mut a = x;
                let mut b = x;
                a[k] += e;
                b[k] -= e;
                let (pa, pb) = (
                    s.sample(&a, true).expect("a"),
                    s.sample(&b, true).expect("b"),
                );
                worst.1 = worst
                    .1
                    .max(((pa.value - pb.value) / (2.0 * e) - p.gradient[k]).abs());
                let col = (pa.gradient - pb.gradient) / (2.0 * e);
                worst.2 = worst
                    .2
                    .max((col - p.hessian.column(k)).norm() / p.hessian.norm().max(1.0));
            }
        }
        eprintln!(
            "sphere R 20 mm, h 2.5 mm: distance off by {:.2e} m, gradient {:.2e}, Hessian {:.2e}",
            worst.0, worst.1, worst.2
        );
        assert!(worst.0 < 5e-5, "distance off by {} m", worst.0);
        assert!(worst.1 < 1e-7, "gradient off by {}", worst.1);
        assert!(worst.2 < 1e-5, "Hessian off by {}", worst.2);
    }
}
