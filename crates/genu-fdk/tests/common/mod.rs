//! Shared set-up of the FDK tests: the default model and the shipped
//! synthetic lunges through MKO.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use genu_fdk::trial::{trial_input, TrialInput};
use genu_fdk::{Fdk, FdkOptions};
use genu_model::Model;

pub fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

pub fn model() -> Model {
    genu_model::format::load(&project("models/lenhart2015")).expect("default model")
}

pub fn fdk(model: &Model, options: FdkOptions) -> Fdk {
    let dir = project("models/lenhart2015");
    Fdk::new(
        model,
        |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()),
        options,
    )
    .expect("FDK knee")
}

/// The synthetic lunges after calibration and MKO.
pub fn lunges(model: &Model) -> Vec<TrialInput> {
    folder(model, "trials/synthetic_lunges")
}

/// A shipped trial folder after calibration and MKO.
pub fn folder(model: &Model, rel: &str) -> Vec<TrialInput> {
    let dir = project(rel);
    let cfg = genu_mko::TrialConfig::read(&dir).expect("trial.toml");
    let processed = genu_mko::process_folder(model, &dir, &cfg).expect("MKO");
    processed
        .trials
        .iter()
        .zip(&cfg.dynamic)
        .map(|((data, fit, kin), entry)| {
            trial_input(
                model,
                data,
                fit,
                kin,
                cfg.mko.cutoff_hz,
                entry
                    .external_loads
                    .as_ref()
                    .map(|x| dir.join(x))
                    .as_deref(),
            )
            .expect("trial input")
        })
        .collect()
}
