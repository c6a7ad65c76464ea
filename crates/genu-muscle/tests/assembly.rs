//! The assembled problem: reserves priced exactly, free reactions, passive
//! and applied forces in r, checked on problems with closed-form answers.

use std::path::Path;

use genu_model::Model;
use genu_muscle::{assemble, recruit, Coupled, FrameInput, Layout, MuscleError, Reserve};
use genu_recruitment::{FastSolver, ReferenceSolver, Status};
use nalgebra::DMatrix;

fn model() -> Model {
    genu_model::format::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015"),
    )
    .expect("model")
}

/// One equation (knee flexion), one muscle with moment arm r and strength N,
/// one reserve of optimal force F: min (f/N)^3 + |g/F|^3, r f + g = tau.
/// For tau > 0 stationarity gives 3 f^2 / N^3 = lambda r and
/// 3 g^2 / F^3 = lambda, so g = f sqrt(F^3 / (r N^3)) and
/// f (r + sqrt(F^3 / (r N^3))) = tau.
#[test]
fn a_reserve_is_priced_like_an_unbounded_muscle() {
    let m = model();
    let (nc, nm) = (m.coordinates.len(), m.muscles.len());
    let knee = m.coordinate("knee_flex_r").expect("knee");
    let i = m.index.muscles["bflh_r"];
    let (r, n_i, f_opt) = (0.04, 800.0, 1.0);
    let mut ma = DMatrix::zeros(nc, nm);
    ma[(knee, i)] = r;
    let strength = vec![n_i; nm];
    let volume = vec![1.0; nm];
    let layout = Layout {
        equations: vec![knee],
        muscles: vec![i],
        free: vec![],
        reserves: vec![Reserve {
            coordinate: knee,
            optimal_force: f_opt,
            volume: 1.0,
        }],
        couplings: vec![],
    };
    layout.validate(&m).expect("layout");
    for tau in [5.0, 20.0, 31.0, -12.0] {
        let mut gf = vec![0.0; nc];
        gf[knee] = tau;
        let input = FrameInput {
            moment_arms: &ma,
            generalised_forces: &gf,
            applied: &[],
            strength: &strength,
            passive: &[],
            volume: &volume,
            coupling_slopes: &[],
        };
        let (f, g) = if tau > 0.0 {
            let k = (f_opt.powi(3) / (r * n_i.powi(3))).sqrt();
            let f = tau / (r + k);
            (f, f * k)
        } else {
            (0.0, tau)
        };
        for rec in [
            recruit(&m, &layout, &input, 3.0, &mut FastSolver::default()).expect("fast"),
            recruit(&m, &layout, &input, 3.0, &mut ReferenceSolver::default()).expect("clarabel"),
        ] {
            assert_eq!(rec.status, Status::Solved);
            assert!(
                (rec.forces[0] - f).abs() < 1e-6 * n_i,
                "tau {tau}: f {} vs {f}",
                rec.forces[0]
            );
            assert!(
                (rec.reserves[0] - g).abs() < 1e-6 * tau.abs().max(1.0),
                "tau {tau}: g {} vs {g}",
                rec.reserves[0]
            );
            let objective = (f / n_i).powi(3) + (g / f_opt).abs().powi(3);
            assert!(
                (rec.objective - objective).abs() < 1e-6 * objective.max(1e-12),
                "objective {} vs {objective}",
                rec.objective
            );
            assert!(rec.equation_residual < 1e-8);
        }
    }
}

/// Free reactions take what their rows need; passive and applied forces
/// move r; the muscle on two rows is balanced where it is not free.
#[test]
fn free_reactions_and_known_forces_enter_the_equations() {
    let m = model();
    let (nc, nm) = (m.coordinates.len(), m.muscles.len());
    let knee = m.coordinate("knee_flex_r").expect("knee");
    let add = m.coordinate("knee_add_r").expect("knee_add");
    let i = m.index.muscles["semimem_r"];
    let mut ma = DMatrix::zeros(nc, nm);
    ma[(knee, i)] = 0.05;
    ma[(add, i)] = 0.01;
    let strength = vec![1000.0; nm];
    let volume = vec![1.0; nm];
    let mut passive = vec![0.0; nm];
    passive[i] = 40.0;
    let mut applied = vec![0.0; nc];
    applied[knee] = 3.0;
    let mut gf = vec![0.0; nc];
    gf[knee] = 25.0;
    gf[add] = -4.0;
    let layout = Layout {
        equations: vec![knee, add],
        muscles: vec![i],
        free: vec![add],
        reserves: vec![],
        couplings: vec![],
    };
    let input = FrameInput {
        moment_arms: &ma,
        generalised_forces: &gf,
        applied: &applied,
        strength: &strength,
        passive: &passive,
        volume: &volume,
        coupling_slopes: &[],
    };
    let p = assemble(&m, &layout, &input, 3.0).expect("problem");
    assert_eq!((p.equations(), p.muscles(), p.free()), (2, 1, 1));
    // r = tau - Q - R f_passive.
    assert!((p.r[0] - (25.0 - 3.0 - 0.05 * 40.0)).abs() < 1e-12);
    assert!((p.r[1] - (-4.0 - 0.01 * 40.0)).abs() < 1e-12);
    let rec = recruit(&m, &layout, &input, 3.0, &mut FastSolver::default()).expect("solve");
    let f = 20.0 / 0.05;
    assert!((rec.forces[0] - f).abs() < 1e-6, "{}", rec.forces[0]);
    assert!(
        (rec.free[0] - (-4.4 - 0.01 * f)).abs() < 1e-6,
        "{}",
        rec.free[0]
    );
    // Malformed layouts are errors, not panics.
    let bad = Layout {
        equations: vec![knee],
        muscles: vec![i],
        free: vec![add],
        reserves: vec![],
        couplings: vec![],
    };
    assert!(matches!(bad.validate(&m), Err(MuscleError::Layout(_))));
    let short = FrameInput {
        generalised_forces: &gf[..3],
        ..input
    };
    assert!(matches!(
        assemble(&m, &layout, &short, 3.0),
        Err(MuscleError::Dimension { .. })
    ));
}

/// A muscle acting only on a coupled coordinate (a quadriceps on the patella
/// whose pf_flex_r follows knee flexion with slope s) gets the moment arm
/// s r about the driver, and the coupled coordinate's generalised force
/// joins the driver's: f = (tau_d + s tau_c) / (s r).
#[test]
fn a_coupled_coordinate_is_eliminated_by_the_chain_rule() {
    let m = model();
    let (nc, nm) = (m.coordinates.len(), m.muscles.len());
    let knee = m.coordinate("knee_flex_r").expect("knee");
    let pf = m.coordinate("pf_flex_r").expect("pf");
    let i = m.index.muscles["vasmed_r"];
    let (r_c, s) = (-0.04, -0.7);
    let mut ma = DMatrix::zeros(nc, nm);
    ma[(pf, i)] = r_c;
    let mut gf = vec![0.0; nc];
    gf[knee] = 20.0;
    gf[pf] = 3.0;
    let strength = vec![2000.0; nm];
    let volume = vec![1.0; nm];
    let layout = Layout {
        equations: vec![knee],
        muscles: vec![i],
        free: vec![],
        reserves: vec![],
        couplings: vec![Coupled {
            coordinate: pf,
            driver: knee,
        }],
    };
    layout.validate(&m).expect("layout");
    let slopes = [s];
    let input = FrameInput {
        moment_arms: &ma,
        generalised_forces: &gf,
        applied: &[],
        strength: &strength,
        passive: &[],
        volume: &volume,
        coupling_slopes: &slopes,
    };
    let rec = recruit(&m, &layout, &input, 3.0, &mut FastSolver::default()).expect("solve");
    let f = (20.0 + s * 3.0) / (s * r_c);
    assert!((rec.forces[0] - f).abs() < 1e-6, "{} vs {f}", rec.forces[0]);
    // A coupled coordinate cannot also have an equation.
    let both = Layout {
        equations: vec![knee, pf],
        ..layout.clone()
    };
    assert!(matches!(both.validate(&m), Err(MuscleError::Layout(_))));
    let wrong = FrameInput {
        coupling_slopes: &[],
        ..input
    };
    assert!(matches!(
        assemble(&m, &layout, &wrong, 3.0),
        Err(MuscleError::Dimension { .. })
    ));
}
