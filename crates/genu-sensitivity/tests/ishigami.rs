//! The Ishigami function's Sobol indices are known in closed form (Ishigami
//! and Homma 1990; Saltelli et al. 2008, Global Sensitivity Analysis, 4.5):
//! the estimators must reproduce them, and PRCC must rank its monotone and
//! non-monotone inputs as the function does.

use genu_sensitivity::{prcc, sobol_indices, ParameterSpace, SamplePlan};
use std::f64::consts::PI;

const A: f64 = 7.0;
const B: f64 = 0.1;

fn ishigami(x: &[f64]) -> f64 {
    x[0].sin() + A * x[1].sin().powi(2) + B * x[2].powi(4) * x[0].sin()
}

fn space() -> ParameterSpace {
    let p = |n: &str| {
        format!("[[parameter]]\nname = \"{n}\"\ndistribution = \"uniform\"\nlow = -3.141592653589793\nhigh = 3.141592653589793\n")
    };
    ParameterSpace::from_toml(&(p("x1") + &p("x2") + &p("x3"))).unwrap()
}

/// Closed-form first-order and total indices.
fn exact() -> ([f64; 3], [f64; 3]) {
    let v1 = 0.5 * (1.0 + B * PI.powi(4) / 5.0).powi(2);
    let v2 = A * A / 8.0;
    let v13 = B * B * PI.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
    let v = v1 + v2 + v13;
    ([v1 / v, v2 / v, 0.0], [(v1 + v13) / v, v2 / v, v13 / v])
}

#[test]
fn saltelli_estimates_reproduce_the_ishigami_indices() {
    let s = space();
    let plan = SamplePlan::saltelli(4096, 3, 11).unwrap();
    let y: Vec<f64> = (0..plan.rows())
        .map(|r| ishigami(&s.values(&plan.point(r))))
        .collect();
    let est = sobol_indices(&plan, &y).unwrap();
    let (first, total) = exact();
    let mut worst: f64 = 0.0;
    for i in 0..3 {
        println!(
            "x{}: S = {:.4} (exact {:.4}), ST = {:.4} (exact {:.4})",
            i + 1,
            est.first[i],
            first[i],
            est.total[i],
            total[i]
        );
        worst = worst
            .max((est.first[i] - first[i]).abs())
            .max((est.total[i] - total[i]).abs());
    }
    println!("largest error: {worst:.4}");
    assert!(worst < 0.02, "largest index error {worst}");
}

#[test]
fn a_sharded_study_gives_the_same_outputs_as_a_whole_one() {
    let s = space();
    let plan = SamplePlan::saltelli(64, 3, 5).unwrap();
    let whole: Vec<f64> = (0..plan.rows())
        .map(|r| ishigami(&s.values(&plan.point(r))))
        .collect();
    let mut merged = Vec::new();
    for k in 1..=4 {
        // Each shard rebuilds the plan from its definition, as a separate
        // process would.
        let p = SamplePlan::saltelli(64, 3, 5).unwrap();
        merged.extend(
            p.shard(k, 4)
                .unwrap()
                .map(|r| ishigami(&s.values(&p.point(r)))),
        );
    }
    assert_eq!(
        whole.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        merged.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn prcc_finds_the_monotone_input_and_not_the_even_one() {
    // On (-pi, pi) the output rises with x1 (through sin x1) but not with x2
    // or x3, whose effects are even: PRCC sees monotone effects only.
    let s = space();
    let plan = SamplePlan::latin_hypercube(2000, 3, 1).unwrap();
    let y: Vec<f64> = (0..plan.rows())
        .map(|r| ishigami(&s.values(&plan.point(r))))
        .collect();
    let r = prcc(&plan, &y).unwrap();
    println!("PRCC: {r:?}");
    assert!(r[0].abs() > 0.3, "{r:?}");
    assert!(r[1].abs() < 0.1 && r[2].abs() < 0.1, "{r:?}");
}
