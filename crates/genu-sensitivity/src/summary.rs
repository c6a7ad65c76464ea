//! Summaries of an output over a plan's draws: mean and the 5-95 % band.

/// Mean and 5 % and 95 % quantiles of one output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Band {
    /// Mean.
    pub mean: f64,
    /// 5 % quantile.
    pub p05: f64,
    /// 95 % quantile.
    pub p95: f64,
}

/// The band of `values` (finite; quantiles interpolated linearly between
/// order statistics, Hyndman and Fan's definition 7), or None when empty.
pub fn band(values: &[f64]) -> Option<Band> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let h = p * (v.len() - 1) as f64;
        let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
        v[lo] + (h - lo as f64) * (v[hi] - v[lo])
    };
    Some(Band {
        mean: v.iter().sum::<f64>() / v.len() as f64,
        p05: q(0.05),
        p95: q(0.95),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_of_0_to_100() {
        let v: Vec<f64> = (0..=100).rev().map(f64::from).collect();
        let b = band(&v).unwrap();
        assert_eq!((b.mean, b.p05, b.p95), (50.0, 5.0, 95.0));
        assert_eq!(band(&[]), None);
    }
}
