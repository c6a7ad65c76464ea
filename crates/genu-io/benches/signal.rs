//! Speed of the zero-lag 4th-order Butterworth low-pass on 10 s of a 2000 Hz analog channel.

use criterion::{criterion_group, criterion_main, Criterion};
use genu_io::signal::lowpass;

fn bench(c: &mut Criterion) {
    let x: Vec<f64> = (0..2000 * 10)
        .map(|i| (i as f64 * 0.01).sin() + 0.1 * (i as f64 * 0.7).sin())
        .collect();
    c.bench_function("lowpass 10 s at 2000 Hz", |b| {
        b.iter(|| lowpass(&x, 2000.0, 6.0))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
