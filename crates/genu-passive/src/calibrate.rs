//! Slack-length calibration of ligament groups (docs/method.md section 10, last
//! item): at a fixed pose where bundle j of group i has length l_e,ij and
//! pull direction u_ij, find per group the x_i with |x_i| <= 10 and slack
//! lengths l0_ij = l_e,ij (100 - x_i)% minimising
//! sum_i (|sum_j F_ij u_ij| - F_i^target)^4.
//!
//! The groups do not interact at a fixed pose, so the sum splits into one
//! problem per group in one variable. Each term is minimal (zero) where the
//! resultant equals its target: the root is bracketed on a grid of x over
//! [-10, 10] and refined by bisection. Where no x reaches the target the
//! grid point nearest to it is refined by golden-section search on the
//! quartic (then the bound or a tangency is the minimiser). Solving for the
//! root rather than minimising the quartic directly matters: the quartic is
//! flat to fourth order at its minimum, so a minimiser stops far from it.

use crate::{KneeWorkspace, PassiveError, PassiveKnee};
use genu_tissue::{BundleLaw, LigamentLaw};
use nalgebra::Vector3;

/// One bundle at the calibration pose.
#[derive(Debug, Clone)]
pub struct BundleAtPose {
    /// The bundle's force law.
    pub law: BundleLaw,
    /// Length at the pose (m): l_e.
    pub length: f64,
    /// Unit direction of the bundle's pull.
    pub direction: Vector3<f64>,
}

/// Result for one group.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupCalibration {
    /// x in percent: l0 = l_e (100 - x)%.
    pub x_percent: f64,
    /// Resultant at the calibrated slack lengths, and the target (N).
    pub force: f64,
    /// The target resultant (N).
    pub target: f64,
}

/// Largest |x| (percent) docs/method.md allows.
pub const X_LIMIT: f64 = 10.0;

/// |sum_j F_j u_j| with l0_j = l_e,j (100 - x)%.
pub fn resultant(bundles: &[BundleAtPose], x_percent: f64) -> f64 {
    bundles
        .iter()
        .map(|b| {
            let law = b
                .law
                .with_slack_length(b.length * (1.0 - x_percent / 100.0));
            law.evaluate(b.length, 0.0).force * b.direction
        })
        .sum::<Vector3<f64>>()
        .norm()
}

/// Calibrates one group to `target` (N).
pub fn calibrate_group(bundles: &[BundleAtPose], target: f64) -> GroupCalibration {
    let g = |x: f64| resultant(bundles, x) - target;
    let n = 200;
    let xs: Vec<f64> = (0..=n)
        .map(|i| -X_LIMIT + 2.0 * X_LIMIT * i as f64 / n as f64)
        .collect();
    let vs: Vec<f64> = xs.iter().map(|&x| g(x)).collect();
    // A sign change: bisection to machine precision.
    let bracket = (0..n).find(|&i| vs[i] == 0.0 || (vs[i] < 0.0) != (vs[i + 1] < 0.0));
    let x = if let Some(i) = bracket {
        let (mut a, mut b, mut ga) = (xs[i], xs[i + 1], vs[i]);
        if ga == 0.0 {
            b = a;
        }
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m == a || m == b {
                break;
            }
            let gm = g(m);
            if (gm < 0.0) == (ga < 0.0) {
                a = m;
                ga = gm;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    } else {
        // No root: golden section on the quartic around the best grid point.
        let best = (0..=n)
            .min_by(|&i, &j| vs[i].abs().total_cmp(&vs[j].abs()))
            .unwrap_or(0);
        let (mut a, mut b) = (xs[best.saturating_sub(1)], xs[(best + 1).min(n)]);
        let phi = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..200 {
            let c = b - phi * (b - a);
            let d = a + phi * (b - a);
            if g(c).powi(4) < g(d).powi(4) {
                b = d;
            } else {
                a = c;
            }
        }
        0.5 * (a + b)
    };
    GroupCalibration {
        x_percent: x,
        force: resultant(bundles, x),
        target,
    }
}

impl PassiveKnee {
    /// Calibrates the slack lengths of the named ligament groups at the
    /// pose (flexion, free coordinates z) to the target resultants (N), and
    /// sets the bundles' slack lengths accordingly (a builder step: the
    /// knee's workspaces are made after it). Groups not named keep theirs.
    pub fn calibrate_slack_lengths(
        &mut self,
        flexion: f64,
        z: &[f64],
        targets: &[(&str, f64)],
    ) -> Result<Vec<GroupCalibration>, PassiveError> {
        if z.len() != self.free_count() {
            return Err(PassiveError::Model(format!(
                "{} free coordinates given, {} expected",
                z.len(),
                self.free_count()
            )));
        }
        let mut ws = self.workspace();
        let lengths = self.bundle_lengths(&mut ws, flexion, z);
        let directions = self.bundle_directions(&mut ws, flexion, z);
        let mut out = Vec::with_capacity(targets.len());
        for &(group, target) in targets {
            let members: Vec<usize> = (0..self.bundles.len())
                .filter(|&k| self.bundles[k].group == group)
                .collect();
            if members.is_empty() {
                return Err(PassiveError::Model(format!("no ligament group '{group}'")));
            }
            if !(target >= 0.0) {
                return Err(PassiveError::Model(format!(
                    "target force of '{group}' must be non-negative, got {target}"
                )));
            }
            let at: Vec<BundleAtPose> = members
                .iter()
                .map(|&k| BundleAtPose {
                    law: self.bundles[k].law,
                    length: lengths[k],
                    direction: directions[k],
                })
                .collect();
            let c = calibrate_group(&at, target);
            for &k in &members {
                self.bundles[k].law = self.bundles[k]
                    .law
                    .with_slack_length(lengths[k] * (1.0 - c.x_percent / 100.0));
            }
            out.push(c);
        }
        Ok(out)
    }

    /// Resultant force of each named group at the pose with the current
    /// slack lengths (N).
    pub fn group_resultants(
        &self,
        ws: &mut KneeWorkspace,
        flexion: f64,
        z: &[f64],
        groups: &[&str],
    ) -> Vec<f64> {
        let lengths = self.bundle_lengths(ws, flexion, z);
        let directions = self.bundle_directions(ws, flexion, z);
        groups
            .iter()
            .map(|g| {
                self.bundles
                    .iter()
                    .enumerate()
                    .filter(|(_, b)| b.group == *g)
                    .map(|(k, b)| b.law.evaluate(lengths[k], 0.0).force * directions[k])
                    .sum::<Vector3<f64>>()
                    .norm()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three bundles pulling in different directions: the calibrated x
    /// reproduces the target, and a target beyond reach stops at the bound.
    #[test]
    fn one_group_root_and_bound() {
        let law = BundleLaw::Blankevoort1991(genu_tissue::Blankevoort1991 {
            stiffness: 800.0,
            transition_strain: 0.06,
            slack_length: 0.03,
            damping: 0.0,
        });
        let bundles: Vec<BundleAtPose> = [
            (0.030, Vector3::x()),
            (0.032, Vector3::new(0.6, 0.8, 0.0)),
            (0.028, Vector3::y()),
        ]
        .iter()
        .map(|&(length, direction)| BundleAtPose {
            law,
            length,
            direction,
        })
        .collect();
        let target = resultant(&bundles, 4.2);
        let c = calibrate_group(&bundles, target);
        assert!((c.x_percent - 4.2).abs() < 1e-9, "{}", c.x_percent);
        let far = resultant(&bundles, X_LIMIT) * 2.0;
        let c = calibrate_group(&bundles, far);
        assert!((c.x_percent - X_LIMIT).abs() < 1e-6, "{}", c.x_percent);
    }
}
