//! The feature points of the spatial mechanism, embedded so that the binary
//! works from anywhere (trials/reference/spatial_mechanism_*.csv), and a
//! reader for the same format from a file.
//!
//! Coordinates are in mm in the data's frame, read as the full-extension
//! pose of femur and tibia: x medial (the MCL points have the largest x, the
//! fibular LCL insertion the smallest), y posterior (the PCL tibial insertion
//! E is the most posterior, the ACL tibial insertion C the most anterior),
//! z proximal (the fibular point G is the lowest). This frame is right-handed
//! for a right knee.

use crate::{MechError, Result};
use nalgebra::Vector3;

/// The spatial mechanism's feature points (mm, data frame), as shipped.
pub const POINTS_CSV: &str = include_str!("../../../trials/reference/spatial_mechanism_points.csv");
/// The ACL attachment variants of the spatial mechanism (mm, data frame), as shipped.
pub const ACL_VARIANTS_CSV: &str =
    include_str!("../../../trials/reference/spatial_mechanism_acl_variants.csv");

/// The Lenhart 2015 knee's passive-flexion path (genu passive-flexion), its
/// knee_r joint frame and its mean ACL, PCL, MCL and LCL attachments: the
/// default inputs of the six-dof analysis (made by scripts/lenhart_six_dof.py).
pub const LENHART_PATH_CSV: &str = include_str!("../../../models/lenhart2015/six_dof/path.csv");
/// The Lenhart knee_r joint frame (rotation and translation axes, origin in mm).
pub const LENHART_FRAME_CSV: &str = include_str!("../../../models/lenhart2015/six_dof/frame.csv");
/// The Lenhart knee's mean ACL, PCL, MCL and LCL attachments.
pub const LENHART_ATTACHMENTS_CSV: &str =
    include_str!("../../../models/lenhart2015/six_dof/attachments.csv");

/// The feature points (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeaturePoints {
    /// ACL femoral origin D and tibial insertion C.
    pub d: Vector3<f64>,
    /// See `d`.
    pub c: Vector3<f64>,
    /// Contact point on the tibial medial condyle.
    pub a: Vector3<f64>,
    /// Centres of the medial (B) and lateral (B') femoral condyle spheres.
    pub b: Vector3<f64>,
    /// See `b`.
    pub b_lat: Vector3<f64>,
    /// PCL femoral F, tibial E.
    pub f: Vector3<f64>,
    /// See `f`.
    pub e: Vector3<f64>,
    /// MCL femoral M, tibial N.
    pub m: Vector3<f64>,
    /// See `m`.
    pub n: Vector3<f64>,
    /// LCL femoral H, fibular G.
    pub h: Vector3<f64>,
    /// See `h`.
    pub g: Vector3<f64>,
}

/// One ACL attachment variant (m): tibial C and femoral D.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AclVariant {
    /// Variant number, as the file gives it.
    pub group: u32,
    /// Tibial insertion C (m).
    pub c: Vector3<f64>,
    /// Femoral origin D (m).
    pub d: Vector3<f64>,
}

fn num(file: &str, line: usize, s: &str) -> Result<f64> {
    s.trim().parse::<f64>().map_err(|_| MechError::Data {
        file: file.into(),
        line,
        msg: format!("not a number: {s:?}"),
    })
}

/// Parses the points table `point,description,x_mm,y_mm,z_mm`.
pub fn parse_points(file: &str, text: &str) -> Result<FeaturePoints> {
    let mut found: Vec<(String, Vector3<f64>)> = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != 5 {
            return Err(MechError::Data {
                file: file.into(),
                line: i + 1,
                msg: format!("expected 5 columns, found {}", cells.len()),
            });
        }
        let p = Vector3::new(
            num(file, i + 1, cells[2])?,
            num(file, i + 1, cells[3])?,
            num(file, i + 1, cells[4])?,
        ) * 1e-3;
        found.push((cells[0].trim().to_string(), p));
    }
    let get = |name: &str| {
        found
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, p)| *p)
            .ok_or_else(|| MechError::Data {
                file: file.into(),
                line: 0,
                msg: format!("point {name} missing"),
            })
    };
    Ok(FeaturePoints {
        d: get("D")?,
        c: get("C")?,
        a: get("A")?,
        b: get("B")?,
        b_lat: get("B'")?,
        f: get("F")?,
        e: get("E")?,
        m: get("M")?,
        n: get("N")?,
        h: get("H")?,
        g: get("G")?,
    })
}

/// Parses the variants table `group,C_x_mm,C_y_mm,C_z_mm,D_x_mm,D_y_mm,D_z_mm`.
pub fn parse_acl_variants(file: &str, text: &str) -> Result<Vec<AclVariant>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let c: Vec<&str> = line.split(',').collect();
        if c.len() != 7 {
            return Err(MechError::Data {
                file: file.into(),
                line: i + 1,
                msg: format!("expected 7 columns, found {}", c.len()),
            });
        }
        let v: Vec<f64> = c[1..]
            .iter()
            .map(|s| num(file, i + 1, s))
            .collect::<Result<_>>()?;
        let group = c[0].trim().parse::<u32>().map_err(|_| MechError::Data {
            file: file.into(),
            line: i + 1,
            msg: format!("bad group {:?}", c[0]),
        })?;
        out.push(AclVariant {
            group,
            c: Vector3::new(v[0], v[1], v[2]) * 1e-3,
            d: Vector3::new(v[3], v[4], v[5]) * 1e-3,
        });
    }
    Ok(out)
}

/// The embedded points.
pub fn points() -> Result<FeaturePoints> {
    parse_points("spatial_mechanism_points.csv", POINTS_CSV)
}

/// The embedded ACL variants.
pub fn acl_variants() -> Result<Vec<AclVariant>> {
    parse_acl_variants("spatial_mechanism_acl_variants.csv", ACL_VARIANTS_CSV)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_tables_parse() {
        let p = points().unwrap();
        assert!((p.b.x - 0.11628).abs() < 1e-12);
        let v = acl_variants().unwrap();
        assert_eq!(v.len(), 5);
        // Variant 1 is the base attachment up to the table's rounding.
        assert!((v[0].c - p.c).norm() < 1e-9 && (v[0].d - p.d).norm() < 2e-5);
    }

    #[test]
    fn bad_number_names_file_and_line() {
        let e =
            parse_points("x.csv", "point,description,x_mm,y_mm,z_mm\nD,o,1,zz,3\n").unwrap_err();
        assert!(e.to_string().starts_with("x.csv:2:"), "{e}");
    }
}
