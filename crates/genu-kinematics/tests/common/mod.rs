//! Shared by the OpenSim fixture tests: paths and the fixture tables.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use genu_model::Model;

pub fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

pub fn model() -> Model {
    genu_model::format::load(&project("models/lenhart2015")).unwrap()
}

/// A kinematics fixture table as (header, rows of strings).
pub fn csv(name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let text =
        std::fs::read_to_string(project("tests/fixtures/opensim/kinematics").join(name)).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    (
        header,
        lines
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect(),
    )
}

/// The fixture's coordinate vectors, one per pose, in model order.
pub fn poses_q(model: &Model) -> Vec<Vec<f64>> {
    let (header, rows) = csv("poses.csv");
    rows.iter()
        .map(|r| {
            let mut q = model.default_coordinates();
            for (h, v) in header.iter().zip(r).skip(1) {
                q[model
                    .coordinate(h)
                    .unwrap_or_else(|| panic!("fixture coordinate {h} not in model"))] =
                    v.parse().unwrap();
            }
            q
        })
        .collect()
}
