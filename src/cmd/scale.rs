//! `genu scale`: a model scaled to a subject from a standing trial, as
//! OpenSim's ScaleTool does (genu_scale; docs/scaling.md), written as a new
//! model folder.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use genu_mko::LabFrame;
use genu_scale::{
    compute_factors, place_markers, read_marker_set, scale_mesh, scale_model, with_markers,
    Settings,
};

#[derive(clap::Args)]
pub struct Args {
    /// The standing trial (.c3d or .trc).
    #[arg(long)]
    pub trial: PathBuf,
    /// The subject's mass (kg).
    #[arg(long)]
    pub mass: f64,
    /// Scale settings: TOML (crates/genu-scale/src/settings.rs) or OpenSim ScaleTool XML.
    #[arg(long)]
    pub settings: PathBuf,
    /// Output model folder (model.toml, meshes/, scale_factors.toml).
    #[arg(long)]
    pub out: PathBuf,
    /// Model folder to scale; the embedded default (Lenhart 2015) when omitted.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Axes of the trial's lab: y_up (OpenSim files) or z_up (most C3D labs).
    #[arg(long, default_value = "y_up", value_parser = ["y_up", "z_up"])]
    pub lab_frame: String,
    /// Scale only: leave the markers where scaling put them.
    #[arg(long)]
    pub no_placement: bool,
}

pub fn run(args: Args) -> Result<()> {
    let loaded = genu_pipeline::models::load(args.model.as_deref())?;
    let settings = Settings::load(&args.settings)?;
    let mut model = loaded.model.clone();
    if let Some(set) = &settings.marker_set {
        model = with_markers(&model, read_marker_set(set)?)
            .with_context(|| format!("markers of {}", set.display()))?;
    }
    let mut trial = genu_io::read_markers(&args.trial)?;
    if args.lab_frame == "z_up" {
        trial = trial.transformed(&LabFrame::ZUp.rotation(), &genu_io::Vec3::zeros());
    }
    let trial_name = args.trial.display().to_string();
    let factors = compute_factors(&model, &settings, &trial, &trial_name)?;
    let scaled = scale_model(&model, &factors.bodies, &settings.options(args.mass))?;
    let mut out = scaled.model.clone();
    out.name = format!("{}_scaled", model.name);
    let mut report = format!(
        "# genu scale: {} scaled to {} ({} kg) with {}\nmass = {}\nmass_before = {}\n",
        loaded.source,
        trial_name,
        args.mass,
        args.settings.display(),
        args.mass,
        scaled.mass_before
    );
    for m in &factors.measurements {
        println!("measurement {:<20} factor {:.6}", m.name, m.factor);
        for p in &m.pairs {
            println!(
                "  {} - {}: model {:.2} mm, trial {:.2} mm",
                p.markers[0],
                p.markers[1],
                p.model * 1e3,
                p.trial * 1e3
            );
        }
    }
    report.push_str("\n[factors]\n");
    for (b, f) in model.bodies.iter().zip(&factors.bodies).skip(1) {
        writeln!(
            report,
            "\"{}\" = [{:?}, {:?}, {:?}]",
            b.name, f[0], f[1], f[2]
        )?;
    }
    if settings.placement.apply && !args.no_placement {
        let p = place_markers(
            &out,
            &trial,
            &trial_name,
            &settings.placement,
            settings.placement.time_range.or(settings.time_range),
        )?;
        println!(
            "marker placement: static fit rms {:.2} mm, max {:.2} mm ({} markers); {} markers moved, at most {:.1} mm",
            p.fit.rms * 1e3,
            p.fit.max * 1e3,
            p.fit.used,
            p.moved.len(),
            p.moved.iter().map(|m| m.1).fold(0.0, f64::max) * 1e3
        );
        writeln!(
            report,
            "\n[placement]\nfit_rms = {}\nfit_max = {}\n",
            p.fit.rms, p.fit.max
        )?;
        out = p.model;
    }
    std::fs::create_dir_all(args.out.join("meshes"))
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut files: Vec<&String> = out
        .contact_meshes
        .iter()
        .flat_map(|c| std::iter::once(&c.mesh_file).chain(c.back_mesh_file.iter()))
        .collect();
    files.sort();
    files.dedup();
    for f in files {
        let mut mesh = loaded.mesh(f)?;
        if let Some((_, s)) = scaled.mesh_scales.iter().find(|(g, _)| g == f) {
            mesh = scale_mesh(&mesh, *s);
        }
        let path = args.out.join(f);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(&path, mesh.to_stl_bytes(&format!("genu mesh {f}")))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    genu_model::format::save(&out, &args.out)?;
    let file = args.out.join("scale_factors.toml");
    std::fs::write(&file, report).with_context(|| format!("writing {}", file.display()))?;
    println!(
        "scaled {} to {:.1} kg -> {} (model.toml, meshes, scale_factors.toml)",
        loaded.source,
        out.total_mass(),
        args.out.display()
    );
    Ok(())
}
