//! Random draws that belong to one row of a study: a function of the seed,
//! the row and a stream number alone, so that a row computed in any shard,
//! on any thread, draws the same numbers (e.g. measurement noise added to a
//! sample's marker trajectories).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ContinuousCDF, Normal};

/// Standard normal draws of row `row`, stream `stream` (e.g. the parameter's
/// index), under `seed`; an endless sequence.
pub fn standard_normal(seed: u32, row: usize, stream: usize) -> impl Iterator<Item = f64> {
    let mut key = [0u8; 32];
    key[..4].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&(row as u64).to_le_bytes());
    key[16..24].copy_from_slice(&(stream as u64).to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    let unit = Normal::standard();
    std::iter::repeat_with(move || {
        // 53 random bits, centred in their interval: strictly inside (0, 1).
        let u = ((rng.random::<u64>() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        unit.inverse_cdf(u)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_repeat_per_row_and_stream_and_are_standard() {
        let a: Vec<f64> = standard_normal(3, 17, 2).take(20_000).collect();
        let b: Vec<f64> = standard_normal(3, 17, 2).take(20_000).collect();
        assert_eq!(a, b);
        let c: Vec<f64> = standard_normal(3, 18, 2).take(5).collect();
        let d: Vec<f64> = standard_normal(3, 17, 3).take(5).collect();
        assert_ne!(a[..5], c[..]);
        assert_ne!(a[..5], d[..]);
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / a.len() as f64;
        // Standard errors at 20 000 draws: 0.007 (mean), 0.01 (variance).
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
