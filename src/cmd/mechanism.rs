//! `genu mechanism <four-bar|spatial|six-dof>`: the classic knee mechanisms
//! of docs/method.md section 10. Each prints its tables and writes them as CSV to
//! `--out` (default `results/mechanisms`).

use anyhow::{Context, Result};
use genu_mechanisms::{data, four_bar, six_dof, spatial, Table};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub which: Which,
}

#[derive(clap::Subcommand)]
pub enum Which {
    /// Sagittal cross four-bar: Freudenstein positions 0-140 deg, Davies statics
    /// under anterior tibial loads 22-110 N at 0-90 deg, elastic correction.
    FourBar(Out),
    /// Spatial one-DOF mechanism from the feature points: sphere fits, PoE
    /// kinematics with an isometric ACL, ligament lengths, statics, ACL variants.
    Spatial(SpatialArgs),
    /// Ligament lengths, strains and moment arms along a six-DOF tibial path,
    /// 0-150 deg, and the ranking of restraints per 30 deg.
    SixDof(SixDofArgs),
}

#[derive(clap::Args)]
pub struct Out {
    /// Directory for the CSV tables.
    #[arg(long, default_value = "results/mechanisms")]
    pub out: PathBuf,
}

#[derive(clap::Args)]
pub struct SpatialArgs {
    #[command(flatten)]
    pub out: Out,
    /// Feature points (point,description,x_mm,y_mm,z_mm); default: the embedded
    /// trials/reference/spatial_mechanism_points.csv.
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// ACL attachment variants (group,C_x_mm..D_z_mm); default: the embedded
    /// trials/reference/spatial_mechanism_acl_variants.csv.
    #[arg(long)]
    pub acl_variants: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct SixDofArgs {
    #[command(flatten)]
    pub out: Out,
    /// Tibial path CSV: flexion_deg,valgus_deg,internal_deg,tx_mm,ty_mm,tz_mm
    /// (see genu_mechanisms::six_dof). Default: the Lenhart knee's passive
    /// flexion 0-130 deg with its knee_r frame and ligament attachments.
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// Use the spatial mechanism's path (extended to 150 deg), frame and
    /// feature-point attachments instead of the Lenhart knee.
    #[arg(long, conflicts_with = "path")]
    pub spatial: bool,
    /// Feature points for the attachments and the default frame; default:
    /// the embedded table.
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// Frame of the path (rows rot1..3, trans1..3, origin_mm; see
    /// genu_mechanisms::six_dof::Frame); default: the spatial mechanism's frame.
    #[arg(long)]
    pub frame: Option<PathBuf>,
    /// Ligament attachments (ligament,femur_x_mm..tibia_z_mm for ACL, PCL, MCL,
    /// LCL) in the frame's coordinates; default: the feature points.
    #[arg(long)]
    pub attachments: Option<PathBuf>,
}

fn read(p: &Path) -> Result<String> {
    std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))
}

fn points(p: &Option<PathBuf>) -> Result<data::FeaturePoints> {
    Ok(match p {
        Some(p) => data::parse_points(&p.display().to_string(), &read(p)?)?,
        None => data::points()?,
    })
}

fn emit(tables: &[Table], out: &Path) -> Result<()> {
    for t in tables {
        print!("{}", t.render());
        let p = t.write_csv(out)?;
        genu_pipeline::say!("-> {}\n", p.display());
    }
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    match args.which {
        Which::FourBar(o) => {
            let fb = four_bar::FourBar::default();
            genu_pipeline::say!(
                "four-bar: ACL {} mm, PCL {} mm, femoral {} mm, tibial {} mm; tibia = frame, femur = coupler;\n\
                 flexion = angle(b->c) from a->d minus 130 deg; load parallel to a->d at its midpoint;\n\
                 elastic: K_ACL {} N/mm, K_PCL {} N/mm, positions converged to 1e-6 mm\n",
                fb.acl * 1e3,
                fb.pcl * 1e3,
                fb.femoral * 1e3,
                fb.tibial * 1e3,
                four_bar::K_ACL * 1e-3,
                four_bar::K_PCL * 1e-3
            );
            emit(&four_bar::tables(&fb)?, &o.out)
        }
        Which::Spatial(a) => {
            let pts = points(&a.points)?;
            let variants = match &a.acl_variants {
                Some(p) => data::parse_acl_variants(&p.display().to_string(), &read(p)?)?,
                None => data::acl_variants()?,
            };
            let (tables, note) = spatial::tables(pts, &variants)?;
            emit(&tables, &a.out.out)?;
            print!("{note}");
            let p = a.out.out.join("spatial_closing_note.txt");
            std::fs::write(&p, &note).with_context(|| format!("writing {}", p.display()))?;
            genu_pipeline::say!("-> {}", p.display());
            Ok(())
        }
        Which::SixDof(a) => {
            let pts = points(&a.points)?;
            let lenhart = a.path.is_none() && !a.spatial;
            let (path, mut frame) = match &a.path {
                Some(p) => (
                    six_dof::Path::parse(&p.display().to_string(), &read(p)?)?,
                    six_dof::default_frame(pts)?,
                ),
                None if lenhart => (
                    six_dof::Path::parse(
                        "models/lenhart2015/six_dof/path.csv",
                        data::LENHART_PATH_CSV,
                    )?,
                    six_dof::Frame::parse(
                        "models/lenhart2015/six_dof/frame.csv",
                        data::LENHART_FRAME_CSV,
                    )?,
                ),
                None => six_dof::default_path(pts, 150.0)?,
            };
            if let Some(f) = &a.frame {
                frame = six_dof::Frame::parse(&f.display().to_string(), &read(f)?)?;
            }
            let att = match &a.attachments {
                Some(f) => six_dof::parse_attachments(&f.display().to_string(), &read(f)?)?,
                None if lenhart => six_dof::parse_attachments(
                    "models/lenhart2015/six_dof/attachments.csv",
                    data::LENHART_ATTACHMENTS_CSV,
                )?,
                None => six_dof::attachments(&pts),
            };
            let (lo, hi) = path.range();
            genu_pipeline::say!(
                "six-dof path: {:.1}-{:.1} deg, {} rows ({})\n",
                lo.to_degrees(),
                hi.to_degrees(),
                path.rows.len(),
                match &a.path {
                    Some(p) => p.display().to_string(),
                    None if lenhart => "default: the Lenhart 2015 knee's passive flexion".into(),
                    None => "spatial mechanism".into(),
                }
            );
            emit(&six_dof::tables(&path, &frame, &att)?, &a.out.out)?;
            let p = a.out.out.join("six_dof_path.csv");
            std::fs::write(&p, path.to_csv())
                .with_context(|| format!("writing {}", p.display()))?;
            genu_pipeline::say!("path used -> {}", p.display());
            Ok(())
        }
    }
}
