//! Contact meshes on a scaled body move and scale with it.

use std::path::Path;

use genu_scale::{scale_mesh, scale_model, Settings};

#[test]
fn contact_meshes_scale_with_their_body() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let model = genu_model::format::load(&dir).unwrap();
    let tibia = model.body("tibia_proximal_r").unwrap();
    let s = [1.1, 0.9, 1.05];
    let mut factors = vec![[1.0; 3]; model.bodies.len()];
    factors[tibia] = s;
    let scaled = scale_model(&model, &factors, &Settings::default().options(62.0)).unwrap();
    let on_tibia: Vec<_> = model
        .contact_meshes
        .iter()
        .filter(|c| c.frame.body_id == tibia)
        .collect();
    assert!(!on_tibia.is_empty());
    for c in &on_tibia {
        for f in std::iter::once(&c.mesh_file).chain(c.back_mesh_file.iter()) {
            assert!(
                scaled.mesh_scales.contains(&(f.clone(), s)),
                "{f}: {:?}",
                scaled.mesh_scales
            );
        }
        let after = &scaled.model.contact_meshes[scaled
            .model
            .contact_meshes
            .iter()
            .position(|x| x.name == c.name)
            .unwrap()];
        let moved = [0, 1, 2].map(|k| c.frame.offset.translation[k] * s[k]);
        assert_eq!(after.frame.offset.translation, moved);
        let mesh = genu_model::format::load_mesh(&dir, &c.mesh_file).unwrap();
        let big = scale_mesh(&mesh, s);
        assert_eq!(big.triangles, mesh.triangles);
        for (a, b) in mesh.vertices.iter().zip(&big.vertices) {
            assert_eq!(
                b.coords,
                a.coords.component_mul(&nalgebra::Vector3::from(s))
            );
        }
    }
    // Meshes on unscaled bodies are left alone.
    assert_eq!(
        scaled.mesh_scales.len(),
        on_tibia
            .iter()
            .map(|c| 1 + c.back_mesh_file.is_some() as usize)
            .sum::<usize>()
    );
}
