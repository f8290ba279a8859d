//! The output rows of `exocal track` (docs/formats.md §7): the header, and each digit's
//! numbers up to `<d>_closed` ([`DigitRow`], made once from the scalar model or a lane of
//! the four-lane kernel) as CSV bytes or as values for [`crate::track_table`].

use crate::adapt::Adapter;
use crate::formats::recording::{push_f64, row_sensors, Schema};
use crate::geometry::{wrap, V2};
use crate::model::fast::{self, Block, BlockPose, LANES};
use crate::model::{tip_from_directions, DigitKind, DigitModel, Forward, Sensors};
use crate::tracked::Tracked;

/// One digit's output column names up to `<d>_closed` (module docs).
pub fn digit_columns(model: &DigitModel) -> Vec<String> {
    let d = &model.digit;
    let mut c: Vec<String> = model.joints.iter().map(|j| format!("{d}_{j}_deg")).collect();
    c.extend([format!("{d}_tip_x_mm"), format!("{d}_tip_y_mm")]);
    c.extend(model.sensors[model.sensors.len() - 2..].iter().map(|s| format!("{d}_{s}_res_deg")));
    c.push(format!("{d}_closed"));
    c
}

/// The output header for the tracked digits.
pub(crate) fn header(tracked: &[Tracked]) -> String {
    let mut h = String::from("time_s");
    for t in tracked {
        let d = &t.model.digit;
        for c in digit_columns(t.model) {
            h.push(',');
            h.push_str(&c);
        }
        if let Some(a) = &t.adapter {
            let names = t.model.kind.link_names();
            for i in a.adapted() {
                h.push_str(&format!(",{d}_{}_mm", names[*i]));
            }
            for i in a.adapted() {
                h.push_str(&format!(",{d}_{}_sd_mm", names[*i]));
            }
            h.push_str(&format!(",{d}_follow"));
        }
    }
    h.push('\n');
    h
}

/// One digit's numbers of an output row up to `<d>_closed`, in [`digit_columns`] order:
/// the joint angles \[deg\] (the digit's joints of `theta`), the fingertip \[mm\], the
/// predicted redundant sensors `delta_hat` less the readings `s`, wrapped to
/// (−180°, 180°] \[deg\], and the closure flag. Made once per digit and row, then written
/// as CSV ([`DigitRow::write_csv`]) or kept as values ([`DigitRow::values`]), so the file
/// and the in-memory table cannot disagree.
pub(crate) struct DigitRow {
    numbers: [f64; 7],
    len: usize,
    closed: bool,
}

impl DigitRow {
    #[inline]
    fn new(model: &DigitModel, s: &Sensors, theta: &[f64; 3], tip: V2<f64>, delta_hat: [f64; 2], closed: bool) -> Self {
        let nj = model.kind.n_joints();
        let mut numbers = [0.0; 7];
        for (v, th) in numbers.iter_mut().zip(&theta[..nj]) {
            *v = th.to_degrees();
        }
        numbers[nj..nj + 4].copy_from_slice(&[
            tip.x,
            tip.y,
            wrap(delta_hat[0] - s.delta1).to_degrees(),
            wrap(delta_hat[1] - s.delta2).to_degrees(),
        ]);
        DigitRow { numbers, len: nj + 4, closed }
    }

    /// The row of the readings `s` and their forward solution `f` (links `seg` \[mm\]).
    #[inline]
    pub fn of_forward(model: &DigitModel, seg: &[f64; 3], s: &Sensors, f: &Forward<f64>) -> Self {
        let tip = model.fingertip(&f.theta, seg);
        Self::new(model, s, &f.theta, tip, f.delta_hat, f.closed)
    }

    /// The row of lane `l` of its block's [`BlockPose`] and the lane's readings `s`. The
    /// fingertip comes from the kernel's segment directions ([`lane_pose`]), the same point
    /// as [`DigitModel::fingertip`] of the joint angles to rounding.
    #[inline]
    pub fn of_lane(model: &DigitModel, seg: &[f64; 3], s: &Sensors, p: &BlockPose, l: usize) -> Self {
        let (theta, tip, delta_hat) = lane_pose(model, seg, p, l);
        Self::new(model, s, &theta, tip, delta_hat, p.out.closed.lane(l))
    }

    /// Whether the digit's linkage closed.
    pub fn closed(&self) -> bool {
        self.closed
    }

    /// The row's values, `<d>_closed` as 1 or 0.
    pub fn values(self) -> impl Iterator<Item = f64> {
        let closed = f64::from(u8::from(self.closed));
        self.numbers.into_iter().take(self.len).chain([closed])
    }

    /// Append the row's cells, each after a comma (shortest round-trip decimals, the flag as
    /// `1` or `0`).
    #[inline]
    pub fn write_csv(&self, line: &mut Vec<u8>) {
        for v in &self.numbers[..self.len] {
            line.push(b',');
            push_f64(line, *v);
        }
        line.extend_from_slice(if self.closed { b",1" } else { b",0" });
    }
}

/// Append the columns `--adapt` adds after `<d>_closed` (module docs of the crate): the
/// adapter's adapted links \[mm\], their standard deviations \[mm\] and whether the row
/// followed the adapted links.
#[inline]
pub(crate) fn write_adapted(line: &mut Vec<u8>, a: &Adapter, follow: bool) {
    let (_, sd) = a.offset_and_sd();
    for i in a.adapted() {
        line.push(b',');
        push_f64(line, a.links()[*i]);
    }
    for k in 0..a.n_adapted() {
        line.push(b',');
        push_f64(line, sd[k]);
    }
    line.extend_from_slice(if follow { b",1" } else { b",0" });
}

/// Lane `l` of a block's [`BlockPose`]: the joint angles \[rad\], the fingertip \[mm\] from the
/// kernel's segment directions (a finger's distal one is `e(φ2)` turned by `−k_dip·θ2`)
/// and the predicted redundant sensors \[rad\].
#[inline]
fn lane_pose(model: &DigitModel, seg: &[f64; 3], p: &BlockPose, l: usize) -> ([f64; 3], V2<f64>, [f64; 2]) {
    let theta = [0, 1, 2].map(|j| p.out.theta[j].v.0[l]);
    let e = |k: usize| V2::new(p.e[k][0].0[l], p.e[k][1].0[l]);
    let (e1, e2) = (e(0), e(1));
    let e3 = match model.kind {
        DigitKind::Thumb => e(2),
        DigitKind::Finger => {
            let (sn, cs) = (model.k_dip * theta[1]).sin_cos();
            V2::new(e2.x * cs + e2.y * sn, e2.y * cs - e2.x * sn)
        }
    };
    let tip = tip_from_directions(&[e1, e2, e3], seg);
    (theta, tip, [p.out.delta[0].v.0[l], p.out.delta[1].v.0[l]])
}

/// Append the output rows of `n` (1 to [`LANES`]) parsed rows, `rows` holding each
/// row's values in column order one row after the other, tracked together by the
/// four-lane kernel ([`fast::pose`]; each lane is the value of its row alone, so the
/// bytes do not depend on how rows are grouped). `scratch` is reused between calls.
/// Returns the rows in which some digit did not close.
pub(crate) fn push_rows(
    tracked: &[Tracked],
    schema: &Schema,
    rows: &[f64],
    n: usize,
    scratch: &mut Vec<(BlockPose, [Sensors; LANES])>,
    out: &mut Vec<u8>,
) -> usize {
    let ncol = schema.columns.len();
    let n = n.clamp(1, LANES);
    scratch.clear();
    for t in tracked {
        let mut s = [Sensors::default(); LANES];
        for (l, sl) in s.iter_mut().enumerate().take(n) {
            *sl = row_sensors(&rows[l * ncol..(l + 1) * ncol], &t.cols);
        }
        let block = Block::from_sensors(t.model, &s[..n]);
        scratch.push((fast::pose(&t.values, &block), s));
    }
    let mut not_closed = 0;
    for l in 0..n {
        push_f64(out, rows[l * ncol + schema.time]);
        let mut all_closed = true;
        for (t, (p, s)) in tracked.iter().zip(scratch.iter()) {
            let row = DigitRow::of_lane(t.model, &t.links.segments_mm, &s[l], p, l);
            row.write_csv(out);
            all_closed &= row.closed();
        }
        out.push(b'\n');
        not_closed += usize::from(!all_closed);
    }
    not_closed
}
