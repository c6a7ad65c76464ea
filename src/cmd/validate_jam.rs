//! `genu validate jam`: arguments for genu_pipeline::jam.

use std::path::PathBuf;

use anyhow::Result;
use genu_pipeline::jam::{JamRequest, SpeedLimits, CASES, DEFAULT_DATA, DEFAULT_MODEL};

use crate::cmd_fdk::FdkArgs;

#[derive(clap::Args)]
pub struct JamArgs {
    /// Folder of the reference's case folders (<case>/inputs, <case>/results).
    #[arg(long, default_value = DEFAULT_DATA)]
    pub data: PathBuf,
    /// Model folder (default: OpenSim-JAM's release model, which ran the cases).
    #[arg(long, default_value = DEFAULT_MODEL)]
    pub model: PathBuf,
    /// Output folder, replaced when complete.
    #[arg(long, default_value = "results/jam")]
    pub out: PathBuf,
    /// Cases to run (default: all of passive_flexion, anterior_laxity, isometric_extension, walking_comak).
    #[arg(long = "case")]
    pub cases: Vec<String>,
    /// Every muscle's activation instead of the settings' constant_muscle_control (ablation).
    #[arg(long)]
    pub tone: Option<f64>,
    /// Gravity off (ablation).
    #[arg(long)]
    pub no_gravity: bool,
    /// The model's coordinate dampers (SpringGeneralizedForce) off: genu's quasi-static equilibrium (ablation).
    #[arg(long)]
    pub no_dampers: bool,
    /// The ForsimTool cases' muscles as activation x max isometric force, without force-length-velocity or passive fibre force (ablation).
    #[arg(long)]
    pub max_isometric: bool,
    /// OpenSim's own wrap construction for muscles and ligaments instead of genu's shortest paths (ablation).
    #[arg(long)]
    pub opensim_wrap: bool,
    /// The ForsimTool cases' muscles with the default curves of OpenSim's Millard2012EquilibriumMuscle (the model's muscles) instead of genu's own.
    #[arg(long)]
    pub millard: bool,
    /// Reference frames are compared where every secondary knee rotation is slower than this (deg/s).
    #[arg(long, default_value_t = SpeedLimits::default().rotation.to_degrees())]
    pub max_rotation_speed: f64,
    /// ... and every secondary knee translation slower than this (mm/s).
    #[arg(long, default_value_t = SpeedLimits::default().translation * 1e3)]
    pub max_translation_speed: f64,
    /// The walking case with genu's cubic volume-weighted criterion instead of COMAK's (ablation).
    #[arg(long)]
    pub volume_weighted: bool,
    /// The walking case without the reserve actuators (ablation).
    #[arg(long)]
    pub no_reserves: bool,
    /// The walking case with COMAK's muscle forces prescribed, nothing recruited (ablation).
    #[arg(long)]
    pub reference_muscle_forces: bool,
    #[command(flatten)]
    pub fdk: FdkArgs,
}

pub fn run(a: JamArgs) -> Result<()> {
    let cases = if a.cases.is_empty() {
        CASES.iter().map(|c| c.to_string()).collect()
    } else {
        a.cases
    };
    genu_pipeline::jam::validate(&JamRequest {
        data: a.data,
        model: a.model,
        out: a.out,
        cases,
        fdk: a.fdk.settings(),
        tone: a.tone,
        no_gravity: a.no_gravity,
        no_dampers: a.no_dampers,
        max_isometric: a.max_isometric,
        opensim_wrap: a.opensim_wrap,
        millard: a.millard,
        speeds: SpeedLimits {
            rotation: a.max_rotation_speed.to_radians(),
            translation: a.max_translation_speed * 1e-3,
        },
        criterion: a.volume_weighted.then(genu_recruitment::Criterion::default),
        no_reserves: a.no_reserves,
        reference_muscle_forces: a.reference_muscle_forces,
    })?;
    Ok(())
}
