//! `genu info`: what a model holds.

use std::path::PathBuf;

use anyhow::Result;
use genu_model::{JointKind, MotionType};

#[derive(clap::Args)]
pub struct Args {
    /// Model folder (with model.toml); the embedded default when omitted.
    pub model: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let model = genu_pipeline::models::load(args.model.as_deref())?;
    let m = &model.model;
    println!(
        "model {} ({}), total mass {:.2} kg",
        m.name,
        model.source,
        m.total_mass()
    );
    println!("\nbodies ({}):", m.bodies.len());
    for b in &m.bodies {
        println!("  {:<18} {:>8.4} kg", b.name, b.mass);
    }
    println!("\njoints ({}):", m.joints.len());
    for j in &m.joints {
        let kind = match j.kind {
            JointKind::Custom { .. } => "custom",
            JointKind::Weld => "weld",
        };
        println!(
            "  {:<24} {:<6} {} -> {}",
            j.name, kind, j.parent_frame.body, j.child_frame.body
        );
    }
    println!("\ncoordinates ({}):", m.coordinates.len());
    for c in &m.coordinates {
        let (unit, s) = match c.motion {
            MotionType::Rotational => ("deg", 180.0 / std::f64::consts::PI),
            MotionType::Translational => ("m", 1.0),
        };
        println!(
            "  {:<16} {:<22} default {:>9.4} {unit}, range [{:.4}, {:.4}] {unit}{}",
            c.name,
            c.joint,
            c.default_value * s,
            c.range[0] * s,
            c.range[1] * s,
            if c.locked { ", locked" } else { "" }
        );
    }
    let right: Vec<&str> = m
        .muscles
        .iter()
        .map(|x| x.name.as_str())
        .filter(|n| n.ends_with("_r"))
        .collect();
    println!(
        "\nmuscles ({}, {} right-leg):",
        m.muscles.len(),
        right.len()
    );
    println!(
        "  {}",
        m.muscles
            .iter()
            .map(|x| x.name.as_str())
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("\nligament bundles ({}):", m.ligaments.len());
    println!(
        "  {}",
        m.ligaments
            .iter()
            .map(|x| x.name.as_str())
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("\ncontact meshes ({}):", m.contact_meshes.len());
    for c in &m.contact_meshes {
        println!(
            "  {:<20} on {:<18} {} (E {:.3} MPa, nu {}, thickness {} mm)",
            c.name,
            c.frame.body,
            c.mesh_file,
            c.elastic_modulus / 1e6,
            c.poissons_ratio,
            c.thickness * 1e3
        );
    }
    println!("\ncontact pairs ({}):", m.contact_pairs.len());
    for p in &m.contact_pairs {
        println!(
            "  {:<20} casting {} on target {}",
            p.name, p.casting, p.target
        );
    }
    println!("\nwrap objects: {}", m.wrap_objects.len());
    println!("\nmarkers ({}):", m.markers.len());
    println!(
        "  {}",
        m.markers
            .iter()
            .map(|x| x.name.as_str())
            .collect::<Vec<_>>()
            .join(" ")
    );
    Ok(())
}
