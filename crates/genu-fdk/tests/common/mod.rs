//! Shared set-up of the FDK tests: the default model and the shipped
//! synthetic lunges through MKO.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use genu_fdk::trial::{trial_input, TrialInput};
use genu_fdk::{Fdk, FdkOptions};
use genu_model::Model;

pub fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

pub fn model() -> Model {
    genu_model::format::load(&project("models/lenhart2015")).expect("default model")
}

pub fn fdk(model: &Model, options: FdkOptions) -> Fdk {
    let dir = project("models/lenhart2015");
    Fdk::new(model, |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()), options).expect("FDK knee")
}

/// The synthetic lunges after calibration and MKO.
pub fn lunges(model: &Model) -> Vec<TrialInput> {
    let dir = project("trials/synthetic_lunges");
    let cfg = genu_mko::TrialConfig::read(&dir).expect("trial.toml");
    let processed = genu_mko::process_folder(model, &dir, &cfg).expect("MKO");
    processed
        .trials
        .iter()
        .map(|(data, fit, kin)| trial_input(model, data, fit, kin, cfg.mko.cutoff_hz).expect("trial input"))
        .collect()
}
