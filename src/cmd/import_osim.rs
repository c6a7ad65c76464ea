//! `genu import-osim`: converts an OpenSim 4 model to the project's format.

use std::path::PathBuf;

use anyhow::{Context, Result};

#[derive(clap::Args)]
pub struct Args {
    /// The OpenSim model (.osim); meshes are looked up in its Geometry/ folder.
    pub osim: PathBuf,
    /// Output folder (model.toml and meshes/).
    #[arg(long)]
    pub out: PathBuf,
    /// Bone surface under a contact mesh, as MESH=FILE (for cartilage
    /// thickness), where the .osim names none or a missing one.
    #[arg(long = "back-mesh", value_name = "MESH=FILE")]
    pub back_mesh: Vec<String>,
}

pub fn run(args: Args) -> Result<()> {
    let mut imported = genu_model::osim::import(&args.osim)?;
    for spec in &args.back_mesh {
        let (mesh, file) = spec
            .split_once('=')
            .with_context(|| format!("--back-mesh '{spec}': expected MESH=FILE"))?;
        imported
            .set_back_mesh(mesh, std::path::Path::new(file))
            .map_err(|e| anyhow::anyhow!("--back-mesh {spec}: {e}"))?;
    }
    for w in &imported.warnings {
        eprintln!("warning: {w}");
    }
    genu_model::format::write_imported(&imported, &args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    // The knee definition needs the written meshes: derive it, then write the model again.
    let mut model = genu_model::format::load(&args.out)?;
    if model.index.joints.contains_key("knee_r") && model.index.joints.contains_key("pf_r") {
        let spec = genu_kinematics::anatomy::KneeSpec::right(&model);
        let knee = genu_kinematics::anatomy::derive_knee(&model, &args.out, &spec)
            .context("deriving the knee's anatomical frames")?;
        genu_pipeline::say!(
            "right knee: anatomical frames of {}, {}, {}; rigid patellar tendon from {} bundles, {:.2} mm",
            knee.femur.body,
            knee.tibia.body,
            knee.patella.body,
            knee.patellar_tendon.bundles.len(),
            knee.patellar_tendon.length * 1e3
        );
        if let Some(pair) =
            genu_kinematics::anatomy::split_tibiofemoral_compartments(&mut model, &knee)
        {
            println!("contact pair {pair}: medial and lateral compartments split by the tibia's ML plane");
        }
        model.knee = Some(knee);
        genu_model::format::save(&model, &args.out)?;
    } else {
        eprintln!("warning: no joints knee_r and pf_r: no knee definition derived");
    }
    let m = &model;
    genu_pipeline::say!(
        "imported {}: {} bodies, {} coordinates, {} muscles, {} ligaments, {} contact meshes, {} markers -> {}",
        args.osim.display(),
        m.bodies.len(),
        m.coordinates.len(),
        m.muscles.len(),
        m.ligaments.len(),
        m.contact_meshes.len(),
        m.markers.len(),
        args.out.display()
    );
    Ok(())
}
