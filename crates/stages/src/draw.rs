//! `exocal draw`: one digit's linkage and finger segments at a pose (paper Fig. 2), the
//! first debugging aid for a new device file or a suspicious calibration.
//!
//! The pose is given as joint angles (solved with the inverse model, so the drawing also
//! shows whether the linkage closes there) or as one row of sensor readings (solved with
//! the forward model). Points carry the labels of docs/model.md §2: the base joint B (MCP; thumb CMC),
//! O, P, J2, R2, A2 and for the thumb J3, R3, A3; the finger is drawn from the
//! fingertip model with the links file's segment lengths.

use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::links::LinksFile;
use crate::geometry::V2;
use crate::model::{DigitKind, DigitModel, Points, Sensors};
use crate::plot::{palette, save_scene, LegendEntry, LineStyle, Scene};
use std::path::{Path, PathBuf};

/// How the pose to draw is given.
#[derive(Clone, Debug)]
pub enum PoseInput {
    /// Joint angles \[deg\] in the device's joint order.
    JointsDeg(Vec<f64>),
    /// Sensor readings \[deg\] in the device's sensor order.
    SensorsDeg(Vec<f64>),
}

/// Everything needed to draw one digit.
pub struct Drawing {
    /// Joint angles \[rad\] (three slots).
    pub theta: [f64; 3],
    /// Linkage points.
    pub points: Points<f64>,
    /// Whether the linkage closed.
    pub closed: bool,
    /// Finger skeleton: base, J2, J3, tip.
    pub skeleton: [V2<f64>; 4],
}

/// A pose that cannot be drawn for a digit: the wrong number of angles, or one the
/// linkage cannot reach. `draw` reports it as a usage error (the pose is an argument).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DrawError {
    /// The digit of the device asked for does not exist.
    #[error(transparent)]
    Device(#[from] crate::device::DeviceError),
    /// Not one joint angle per joint of the digit.
    #[error("digit '{digit}' needs {} joint angles ({}), found {found}", joints.len(), joints.join(", "))]
    JointCount { digit: String, joints: Vec<String>, found: usize },
    /// Not one reading per sensor of the digit.
    #[error("digit '{digit}' needs {} sensor readings ({}), found {found}", sensors.len(), sensors.join(", "))]
    SensorCount { digit: String, sensors: Vec<String>, found: usize },
    /// The linkage cannot reach the joint angles.
    #[error("digit '{digit}' at {joints_deg:?}°: {source}")]
    Unreachable {
        digit: String,
        joints_deg: Vec<f64>,
        #[source]
        source: crate::model::InverseError,
    },
}

/// Solve the pose for drawing.
pub fn solve(
    model: &DigitModel,
    links: &[f64],
    segments: &[f64; 3],
    pose: &PoseInput,
) -> std::result::Result<Drawing, DrawError> {
    let (theta, points, closed) =
        match pose {
            PoseInput::JointsDeg(j) => {
                if j.len() != model.kind.n_joints() {
                    return Err(DrawError::JointCount {
                        digit: model.digit.to_string(),
                        joints: model.joints.clone(),
                        found: j.len(),
                    });
                }
                let th: Vec<f64> = j.iter().map(|d| d.to_radians()).collect();
                let (_, pts) = model.inverse_points(links, segments[1], &th).map_err(|source| {
                    DrawError::Unreachable { digit: model.digit.to_string(), joints_deg: j.clone(), source }
                })?;
                let mut t = [0.0; 3];
                t[..th.len()].copy_from_slice(&th);
                (t, pts, true)
            }
            PoseInput::SensorsDeg(s) => {
                if s.len() != model.kind.n_sensors() {
                    return Err(DrawError::SensorCount {
                        digit: model.digit.to_string(),
                        sensors: model.sensors.clone(),
                        found: s.len(),
                    });
                }
                let rad: Vec<f64> = s.iter().map(|d| d.to_radians()).collect();
                let f = model.forward(links, segments[1], &Sensors::from_slice(model.kind, &rad));
                (f.theta, f.points, f.closed)
            }
        };
    Ok(Drawing { theta, points, closed, skeleton: model.skeleton(&theta, segments) })
}

/// Build the scene of a solved drawing.
pub fn scene(model: &DigitModel, d: &Drawing, title: &str) -> Scene {
    let mut sc = Scene::new(title);
    let finger = palette(7);
    let exo = palette(0);
    let virt = palette(1);
    let pt = |v: V2<f64>| (v.x, v.y);
    let sk: Vec<(f64, f64)> = d.skeleton.iter().map(|v| pt(*v)).collect();
    sc.polyline(&sk, finger, 5, false);
    let p = &d.points;
    // Exo links (solid blue) and virtual links (dashed vermillion).
    sc.line(pt(p.o), pt(p.p), exo, 3, false);
    sc.line(pt(p.p), pt(p.r2), exo, 3, false);
    sc.line(pt(p.r2), pt(p.a2), exo, 3, false);
    sc.line((0.0, 0.0), pt(p.o), virt, 2, true);
    sc.line(pt(p.j2), pt(p.a2), virt, 2, true);
    if model.kind == DigitKind::Thumb {
        sc.line(pt(p.a2), pt(p.r3), exo, 3, false);
        sc.line(pt(p.r3), pt(p.a3), exo, 3, false);
        sc.line(pt(p.j3), pt(p.a3), virt, 2, true);
    }
    let base = if model.kind == DigitKind::Thumb { "B (CMC)" } else { "B (MCP)" };
    sc.point((0.0, 0.0), base, finger, 5);
    let mut named = vec![("O", p.o), ("P", p.p), ("J2", p.j2), ("R2", p.r2), ("A2", p.a2)];
    if model.kind == DigitKind::Thumb {
        named.extend([("J3", p.j3), ("R3", p.r3), ("A3", p.a3)]);
    }
    for (name, v) in named {
        sc.point(pt(v), name, if name.starts_with('J') { finger } else { exo }, 5);
    }
    sc.point(pt(d.skeleton[3]), "tip", finger, 4);
    sc.legend = vec![
        LegendEntry { label: "finger segments".into(), color: finger, style: LineStyle::Solid, width: 5 },
        LegendEntry { label: "exoskeleton links".into(), color: exo, style: LineStyle::Solid, width: 3 },
        LegendEntry { label: "virtual links".into(), color: virt, style: LineStyle::Dashed, width: 2 },
    ];
    sc.x_label = "x, distal (mm)".into();
    sc.y_label = "y, dorsal (mm)".into();
    sc
}

/// `exocal draw --device FILE [--links FILE] --digit NAME (--joints-deg …|--sensors-deg …) --out STEM`.
pub fn run(
    device_path: &Path,
    links_path: Option<&Path>,
    digit: &str,
    pose: &PoseInput,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    let device = Device::load(device_path)?;
    let model = device.digit_named(digit).map_err(|e| Error::invalid(device_path, e))?;
    let links = match links_path {
        Some(p) => LinksFile::load(p, &device)?,
        None => LinksFile::nominal(&device, None),
    };
    let dl = links
        .digits
        .get(&model.digit)
        .ok_or_else(|| Error::bad_input(links_path.unwrap_or(device_path), format!("no links for digit '{digit}'")))?;
    let d = solve(model, &dl.links_mm, &dl.segments_mm, pose).map_err(|e| Error::Usage(e.to_string()))?;
    let joints: Vec<String> =
        model.joints.iter().zip(d.theta).map(|(j, t)| format!("{} {:.1}°", j.to_uppercase(), t.to_degrees())).collect();
    let title = format!("{} linkage ({}){}", digit, joints.join(", "), if d.closed { "" } else { ", NOT CLOSED" });
    save_scene(&scene(model, &d, &title), out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Digit;

    #[test]
    fn joint_and_sensor_poses_draw_the_same_linkage() {
        let dev = exocal_testkit::twin_device();
        let m = dev.digit(Digit::Thumb).unwrap();
        let seg = m.nominal_segments;
        let a = solve(m, &m.nominal_links, &seg, &PoseInput::JointsDeg(vec![70.0, 30.0, 40.0])).unwrap();
        let s = m.inverse(&m.nominal_links, seg[1], &a.theta).unwrap();
        let deg: Vec<f64> = s.to_vec(m.kind).iter().map(|r| r.to_degrees()).collect();
        let b = solve(m, &m.nominal_links, &seg, &PoseInput::SensorsDeg(deg)).unwrap();
        assert!(b.closed);
        for (u, v) in [(a.points.r3, b.points.r3), (a.points.a2, b.points.a2), (a.skeleton[3], b.skeleton[3])] {
            assert!((u - v).norm() < 1e-9);
        }
        assert!(solve(m, &m.nominal_links, &seg, &PoseInput::JointsDeg(vec![1.0])).is_err());
    }

    #[test]
    fn drawing_has_every_label() {
        let dev = exocal_testkit::twin_device();
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("index");
        let files = run(
            &std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
                .join("pipelines/devices/maestro-twin.toml"),
            None,
            "index",
            &PoseInput::JointsDeg(vec![40.0, 50.0]),
            &stem,
        )
        .unwrap();
        assert_eq!(files.len(), 2);
        let svg = std::fs::read_to_string(&files[0]).unwrap();
        for label in ["O", "P", "J2", "R2", "A2", "tip", "B (MCP)", "exoskeleton links", "virtual links", "MCP 40.0°"]
        {
            assert!(svg.contains(label), "missing {label}");
        }
        assert!(dev.digits.contains_key(&Digit::Index));
    }
}
