//! Importing the shipped OpenSim models, and damaged ones.

use std::path::{Path, PathBuf};

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

#[test]
fn lenhart_model_imports_with_all_components() {
    let imp = genu_model::osim::import(&project("models/lenhart2015/opensim/lenhart2015.osim")).unwrap();
    let m = &imp.model;
    assert_eq!(m.bodies.len(), 26, "25 bodies and ground");
    assert_eq!(m.muscles.iter().filter(|x| x.name.ends_with("_r")).count(), 44);
    assert_eq!(m.ligaments.len(), 76);
    assert_eq!(m.contact_meshes.len(), 3);
    assert_eq!(m.markers.len(), 39);
    assert_eq!(m.wrap_objects.iter().filter(|w| matches!(w.shape, genu_model::WrapShape::Cylinder { .. })).count(), 8);
    assert_eq!(m.wrap_objects.iter().filter(|w| matches!(w.shape, genu_model::WrapShape::Ellipsoid { .. })).count(), 31);
    for w in &imp.warnings {
        eprintln!("{w}");
    }
}

#[test]
fn grand_challenge_model_imports() {
    let imp = genu_model::osim::import(&project("models/grand_challenge_dm/opensim/DM.osim")).unwrap();
    let m = &imp.model;
    assert_eq!(m.contact_meshes.len(), 3);
    assert_eq!(m.contact_pairs.len(), 2);
    // The implant meshes sit on offset frames of the bones.
    let femur = m.contact_meshes.iter().find(|c| c.name == "femur_implant").unwrap();
    assert_eq!(femur.frame.body, "femur_r");
    for w in &imp.warnings {
        eprintln!("{w}");
    }
}
