//! Importing the shipped OpenSim models, and damaged ones.

use std::path::{Path, PathBuf};

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

#[test]
fn lenhart_model_imports_with_all_components() {
    let imp =
        genu_model::osim::import(&project("models/lenhart2015/opensim/lenhart2015.osim")).unwrap();
    let m = &imp.model;
    assert_eq!(m.bodies.len(), 26, "25 bodies and ground");
    assert_eq!(
        m.muscles.iter().filter(|x| x.name.ends_with("_r")).count(),
        44
    );
    assert_eq!(m.ligaments.len(), 76);
    assert_eq!(m.contact_meshes.len(), 3);
    assert_eq!(m.markers.len(), 39);
    assert_eq!(
        m.wrap_objects
            .iter()
            .filter(|w| matches!(w.shape, genu_model::WrapShape::Cylinder { .. }))
            .count(),
        8
    );
    assert_eq!(
        m.wrap_objects
            .iter()
            .filter(|w| matches!(w.shape, genu_model::WrapShape::Ellipsoid { .. }))
            .count(),
        31
    );
    for w in &imp.warnings {
        eprintln!("{w}");
    }
}

#[test]
fn grand_challenge_model_imports() {
    let imp =
        genu_model::osim::import(&project("models/grand_challenge_dm/opensim/DM.osim")).unwrap();
    let m = &imp.model;
    assert_eq!(m.contact_meshes.len(), 3);
    assert_eq!(m.contact_pairs.len(), 2);
    // The implant meshes sit on offset frames of the bones.
    let femur = m
        .contact_meshes
        .iter()
        .find(|c| c.name == "femur_implant")
        .unwrap();
    assert_eq!(femur.frame.body, "femur_r");
    // The implant frames are kept by name, as the shipped model states them.
    let shipped = genu_model::format::load(&project("models/grand_challenge_dm")).unwrap();
    let names: Vec<&str> = m.frames.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["femur_implant", "patella_implant", "tibia_implant"]);
    for f in &m.frames {
        let s = shipped.frame(&f.name).unwrap();
        assert_eq!(
            (f.frame.body.as_str(), f.frame.body_id),
            (s.body.as_str(), s.body_id)
        );
        let d = f.frame.offset.isometry().inverse() * s.offset.isometry();
        assert!(
            d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9,
            "{}",
            f.name
        );
    }
    for w in &imp.warnings {
        eprintln!("{w}");
    }
}

fn lenhart_text() -> String {
    std::fs::read_to_string(project("models/lenhart2015/opensim/lenhart2015.osim")).unwrap()
}

fn import_text(text: &str) -> String {
    // The damaged copy claims to live beside the real one so that meshes resolve.
    let file = project("models/lenhart2015/opensim/damaged.osim");
    match genu_model::osim::import_str(text, &file) {
        Ok(_) => panic!("a damaged model was accepted"),
        Err(e) => e.to_string(),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn truncated_xml_names_the_open_element() {
    let text = lenhart_text();
    let cut = &text[..text.find("<CustomJoint name=\"knee_r\">").unwrap() + 200];
    let msg = import_text(cut);
    assert!(msg.contains("damaged.osim"), "{msg}");
    assert!(msg.contains("truncated"), "{msg}");
    assert!(
        msg.contains("<CustomJoint name=\"knee_r\">")
            || msg.contains("<TransformAxis")
            || msg.contains("<Coordinate"),
        "{msg}"
    );
}

#[test]
fn unknown_joint_type_names_element_and_line() {
    let text = lenhart_text().replacen(
        "<CustomJoint name=\"knee_r\">",
        "<HingeJoint name=\"knee_r\">",
        1,
    );
    let i = text.find("<HingeJoint").unwrap();
    let j = i + text[i..].find("</CustomJoint>").unwrap();
    let text = format!(
        "{}</HingeJoint>{}",
        &text[..j],
        &text[j + "</CustomJoint>".len()..]
    );
    let msg = import_text(&text);
    let line = line_of(&text, "<HingeJoint name=\"knee_r\">");
    assert!(msg.contains("HingeJoint name=\"knee_r\""), "{msg}");
    assert!(
        msg.contains(&format!(":{line}:")),
        "expected line {line}: {msg}"
    );
    assert!(msg.contains("unsupported joint type"), "{msg}");
}

#[test]
fn spline_with_mismatched_lengths_names_element_and_line() {
    let text = lenhart_text();
    let at = text.find("<SimmSpline").unwrap();
    let x_end = at + text[at..].find("</x>").unwrap();
    // Drop the last x value of the first spline.
    let x_start = at + text[at..].find("<x>").unwrap();
    let xs = &text[x_start + 3..x_end];
    let shorter = xs.trim_end().rsplit_once(' ').unwrap().0.to_string();
    let damaged = format!("{}{}{}", &text[..x_start + 3], shorter, &text[x_end..]);
    let msg = import_text(&damaged);
    let line = line_of(&damaged, "<SimmSpline");
    assert!(msg.contains("SimmSpline"), "{msg}");
    assert!(
        msg.contains(&format!(":{line}:")),
        "expected line {line}: {msg}"
    );
    assert!(msg.contains("x has 13 values but y has 14"), "{msg}");
}

#[test]
fn missing_contact_mesh_is_an_error_naming_the_file() {
    let text = lenhart_text().replace("lenhart2015-R-tibia-cartilage.stl", "no-such-tibia.stl");
    let msg = import_text(&text);
    assert!(
        msg.contains("no-such-tibia.stl") && msg.contains("tibia_cartilage"),
        "{msg}"
    );
}

#[test]
fn unknown_force_components_are_listed_in_a_warning() {
    let text = lenhart_text().replacen(
        "<SpringGeneralizedForce name=\"knee_flex_r\">",
        "<CoordinateLimitForce name=\"knee_limit\"><coordinate>knee_flex_r</coordinate></CoordinateLimitForce>\n<SpringGeneralizedForce name=\"knee_flex_r\">",
        1,
    );
    let imp =
        genu_model::osim::import_str(&text, &project("models/lenhart2015/opensim/x.osim")).unwrap();
    assert!(
        imp.warnings
            .iter()
            .any(|w| w.contains("CoordinateLimitForce 'knee_limit'")),
        "{:?}",
        imp.warnings
    );
}

#[test]
fn converted_model_round_trips_through_toml() {
    let imp =
        genu_model::osim::import(&project("models/lenhart2015/opensim/lenhart2015.osim")).unwrap();
    let text = genu_model::format::to_toml_string(&imp.model).unwrap();
    let back = genu_model::format::from_toml_str(&text, Path::new("memory")).unwrap();
    assert_eq!(back, imp.model);
}

#[test]
fn converted_model_folders_load() {
    for (dir, ligaments) in [
        ("models/lenhart2015", 76),
        ("models/lenhart2015_jam", 76),
        ("models/grand_challenge_dm", 149),
    ] {
        let m = genu_model::format::load(&project(dir)).unwrap_or_else(|e| panic!("{dir}: {e}"));
        assert_eq!(m.ligaments.len(), ligaments, "{dir}");
        assert!(m.knee.is_some(), "{dir} has its knee definition");
        for c in &m.contact_meshes {
            let mesh = genu_model::format::load_mesh(&project(dir), &c.mesh_file).unwrap();
            assert!(!mesh.triangles.is_empty(), "{dir}: {}", c.mesh_file);
        }
    }
}

#[test]
fn knee_anatomical_frames_from_named_model_frames() {
    let dir = project("models/grand_challenge_dm");
    let text = std::fs::read_to_string(dir.join("model.toml")).unwrap();
    let shipped = genu_model::format::from_toml_str(&text, &dir).unwrap();
    // The shipped knee keeps its derived frames.
    let k = shipped.knee.as_ref().unwrap();
    assert!(k.anatomical_frames.is_empty());
    assert_ne!(
        k.femur.offset,
        shipped.frame("femur_implant").unwrap().offset
    );
    // Named in [knee], the implant frames replace the derived ones.
    let named = text.replacen(
        "patellofemoral_joint = \"pf_r\"\n",
        "patellofemoral_joint = \"pf_r\"\nanatomical_frames = { femur = \"femur_implant\", tibia = \"tibia_implant\" }\n",
        1,
    );
    let m = genu_model::format::from_toml_str(&named, &dir).unwrap();
    let k = m.knee.as_ref().unwrap();
    assert_eq!(&k.femur, m.frame("femur_implant").unwrap());
    assert_eq!(&k.tibia, m.frame("tibia_implant").unwrap());
    assert_eq!(k.patella, shipped.knee.as_ref().unwrap().patella);
    // An unknown frame or role is an error naming it.
    for (bad, word) in [
        ("femur = \"no_such\"", "no_such"),
        ("fibula = \"femur_implant\"", "fibula"),
    ] {
        let t = text.replacen(
            "patellofemoral_joint = \"pf_r\"\n",
            &format!("patellofemoral_joint = \"pf_r\"\nanatomical_frames = {{ {bad} }}\n"),
            1,
        );
        let e = genu_model::format::from_toml_str(&t, &dir)
            .unwrap_err()
            .to_string();
        assert!(e.contains(word), "{e}");
    }
}

/// The contact law each pair states: the Lenhart file's pairs are
/// nonlinear and per mesh; without use_lumped_contact_model a pair is
/// lumped (OpenSim-JAM's default), and the flag reads as written.
#[test]
fn contact_pairs_keep_formulation_and_layers() {
    let text = lenhart_text();
    let file = project("models/lenhart2015/opensim/lenhart2015.osim");
    let pairs = |text: &str| {
        genu_model::osim::import_str(text, &file)
            .unwrap()
            .model
            .contact_pairs
            .iter()
            .map(|p| (p.name.clone(), p.formulation, p.layers))
            .collect::<Vec<_>>()
    };
    use genu_model::ContactFormulation::*;
    use genu_model::ContactLayers::*;
    assert_eq!(
        pairs(&text),
        [
            ("tf_contact".to_string(), Nonlinear, PerMesh),
            ("pf_contact".to_string(), Nonlinear, PerMesh)
        ]
    );
    let flag = "<use_lumped_contact_model>false</use_lumped_contact_model>";
    let without = text.replacen(flag, "", 1);
    let lumped = text.replacen(
        flag,
        "<use_lumped_contact_model>true</use_lumped_contact_model>",
        2,
    );
    let linear = text.replacen(
        "<elastic_foundation_formulation>nonlinear",
        "<elastic_foundation_formulation>linear",
        1,
    );
    assert_eq!(pairs(&without)[0].2, Lumped);
    assert_eq!(pairs(&without)[1].2, PerMesh);
    assert!(pairs(&lumped).iter().all(|p| p.2 == Lumped));
    assert_eq!(pairs(&linear)[0].1, Linear);
    // OpenSim-JAM's release model: linear and lumped, 10 MPa, 3 mm, as its
    // file states.
    let jam = genu_model::format::load(&project("models/lenhart2015_jam")).unwrap();
    assert!(jam
        .contact_pairs
        .iter()
        .all(|p| p.formulation == Linear && p.layers == Lumped));
    assert!(jam
        .contact_meshes
        .iter()
        .all(|m| m.elastic_modulus == 10e6 && !m.use_variable_thickness && m.thickness == 3e-3));
}

/// A model file's contact law keys: `layers` and `missed_thickness` read
/// as written, default to OpenSim-JAM's (lumped, min_thickness), survive a
/// round trip, and an unknown value is an error naming it.
#[test]
fn contact_law_keys_read_default_and_refuse_unknown_values() {
    use genu_model::{ContactLayers, MissedThickness};
    let dir = project("models/lenhart2015");
    let text = std::fs::read_to_string(dir.join("model.toml")).unwrap();
    let file = dir.join("model.toml");
    let parse = |t: &str| genu_model::format::from_toml_str(t, &file);
    let m = parse(&text).unwrap();
    assert!(m
        .contact_pairs
        .iter()
        .all(|p| p.layers == ContactLayers::Casting));
    let tibia = |m: &genu_model::Model| {
        m.contact_meshes
            .iter()
            .find(|c| c.name == "tibia_cartilage")
            .unwrap()
            .missed_thickness
    };
    assert_eq!(tibia(&m), MissedThickness::Median);
    let defaults = parse(
        &text
            .replace("layers = \"casting\"\n", "")
            .replace("missed_thickness = \"median\"\n", ""),
    )
    .unwrap();
    assert!(defaults
        .contact_pairs
        .iter()
        .all(|p| p.layers == ContactLayers::Lumped));
    assert_eq!(tibia(&defaults), MissedThickness::MinThickness);
    let per_mesh =
        parse(&text.replacen("layers = \"casting\"", "layers = \"per_mesh\"", 1)).unwrap();
    assert_eq!(per_mesh.contact_pairs[0].layers, ContactLayers::PerMesh);
    let again = parse(&genu_model::format::to_toml_string(&per_mesh).unwrap()).unwrap();
    assert_eq!(again.contact_pairs, per_mesh.contact_pairs);
    assert_eq!(again.contact_meshes, per_mesh.contact_meshes);
    let e = parse(&text.replacen("layers = \"casting\"", "layers = \"both\"", 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("both") && e.contains("per_mesh"), "{e}");
}
