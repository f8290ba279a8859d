//! Beyond the paper (docs/protocol.md §3.3): choosing the extra calibration phase
//! by information, and the study of the extended protocol on the twin.
//!
//! - [`design_protocol`] (`exocal design-protocol`): a lab's device file and its two phase
//!   recordings → per digit, the paper calibration (even weights, with the prior), then the
//!   information each candidate phase would add ([`crate::calibrate::extended::design_digit`]),
//!   ranked by the standard error along the paper's free direction without a prior.
//! - [`run_extended`] (`exocal extended`, `make extended`): on the twin recorded with
//!   `protocol = "extended"` (docs/twin.md §5.8): the design per subject and digit from the
//!   exo data alone, the chosen phase per digit (smallest cohort-mean free-direction standard
//!   error), the weight search over the paper's and the new terms (`[extended] samples` draws
//!   per subject and digit, seeded like §4's, with the prior), the average, and the
//!   validation: per subject the extended protocol with even and with averaged optimal
//!   weights (with and without the prior) against the paper protocol with its optimal
//!   weights (`--paper-weights`, the study's `optimal_weights.json`), every MAE of §4, and
//!   per metric the paired difference extended − paper under the study's one rule (95 %
//!   subject-bootstrap CI excludes 0 and Wilcoxon p < 0.05, else a tie).
//!
//! The twin is a synthetic stand-in for human subjects; so is every number here.

use super::evaluate::{self, PreparedTrials};
use super::load::l2_for;
use super::metrics::Metric;
use super::search::draw_weights;
use super::statistics;
use crate::calibrate::diagnostics::Unmodelled;
use crate::calibrate::extended::{self, design_digit, Candidate, DigitDesign, ExtendedProblem, ExtraPhase};
use crate::calibrate::pinch::PinchSide;
use crate::calibrate::problem::{n_terms, PreparedData};
use crate::calibrate::{lm, prior_for, DigitInput};
use crate::calibration::Prior;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::recording::ExoRecording;
use crate::model::Digit;
use crate::protocol::{CalibrationData, SubjectData};
use crate::settings::{CalibrationSettings, Pipeline};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The scored digits of the extended study (its metrics are [`Metric::ALL`]).
pub const DIGITS: [Digit; 2] = [Digit::Index, Digit::Thumb];

/// Per scored digit a number.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct PerDigit {
    pub index: Option<f64>,
    pub thumb: Option<f64>,
}

impl PerDigit {
    /// The number of `digit` (the thumb's for any digit but the index).
    pub fn get(&self, digit: Digit) -> Option<f64> {
        match digit {
            Digit::Index => self.index,
            _ => self.thumb,
        }
    }

    fn set(&mut self, digit: Digit, v: Option<f64>) {
        match digit {
            Digit::Index => self.index = v,
            _ => self.thumb = v,
        }
    }
}

/// One candidate of `reports/protocol.json`: cohort means over the twin subjects (the digit
/// a phase does not move keeps the paper protocol's value; `null`: not computed, e.g. the
/// pinch without the device file's base transform).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CandidateRow {
    pub name: String,
    pub digits: Vec<Digit>,
    pub free_direction_se_mm: PerDigit,
    pub min_singular_value: PerDigit,
}

/// The free-direction standard errors without a prior, paper and extended protocol.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FreeSe {
    pub paper_no_prior: PerDigit,
    pub extended_no_prior: PerDigit,
}

/// One metric's comparison (cohort-mean MAEs; `mean_diff` extended − paper, Opt. weights).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MetricComparison {
    pub paper_opt: f64,
    pub extended_opt: f64,
    pub extended_even: f64,
    pub mean_diff: f64,
    pub ci95: [f64; 2],
    pub wilcoxon_p: f64,
    pub n: usize,
}

/// `reports/protocol.json`, exactly the schema.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProtocolResults {
    pub candidates: Vec<CandidateRow>,
    pub chosen: Vec<String>,
    pub free_direction_se_mm: FreeSe,
    pub comparison: BTreeMap<Metric, MetricComparison>,
}

/// A calibration compared in the extended study: the paper protocol with its optimal
/// weights, and the extended protocol with its optimal weights, all weights 1, or its
/// optimal weights without the link prior. serde writes its key ([`ExtendedMethod::key`]);
/// the variants are declared in their keys' alphabetical order, so a map keyed by it is
/// written as one keyed by the name was (a test checks the order).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExtendedMethod {
    ExtendedEven,
    ExtendedOpt,
    ExtendedOptNoPrior,
    PaperOpt,
}

impl ExtendedMethod {
    /// All four, in key order.
    pub const ALL: [ExtendedMethod; 4] = [
        ExtendedMethod::ExtendedEven,
        ExtendedMethod::ExtendedOpt,
        ExtendedMethod::ExtendedOptNoPrior,
        ExtendedMethod::PaperOpt,
    ];

    /// JSON key.
    pub fn key(self) -> &'static str {
        match self {
            ExtendedMethod::ExtendedEven => "extended_even",
            ExtendedMethod::ExtendedOpt => "extended_opt",
            ExtendedMethod::ExtendedOptNoPrior => "extended_opt_no_prior",
            ExtendedMethod::PaperOpt => "paper_opt",
        }
    }
}

/// Per subject: its designs and MAEs per method (what `reports/protocol.md` shows beyond the JSON).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SubjectExtended {
    pub subject: String,
    pub designs: Vec<DigitDesign>,
    /// Recorded phases: the free-direction SE without a prior per digit \[mm\].
    pub recorded_free_se_mm: PerDigit,
    /// method → metric → MAE.
    pub mae: BTreeMap<ExtendedMethod, BTreeMap<Metric, f64>>,
}

/// Everything the extended study computed: the JSON and the details.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ExtendedStudy {
    pub results: ProtocolResults,
    pub subjects: Vec<SubjectExtended>,
    /// Averaged optimal weights of the extended protocol per digit, with their names.
    pub weights: BTreeMap<Digit, (Vec<String>, Vec<f64>)>,
    /// The scale factor each subject's wearer reached per new phase is not known to the
    /// pipeline; recorded here: the phases' sample counts per subject and digit.
    pub samples: BTreeMap<String, BTreeMap<Digit, usize>>,
    /// The phase each digit is calibrated with: the chosen one, or where the chosen one is
    /// the pinch (no calibration terms yet) the best single-digit candidate.
    #[serde(default)]
    pub calibrated_with: BTreeMap<Digit, String>,
}

/// The paper calibration the design starts from: even weights, the pipeline's prior.
fn paper_links(
    model: &crate::model::DigitModel,
    data: &CalibrationData,
    hl: f64,
    l2: f64,
    s: &CalibrationSettings,
) -> Vec<f64> {
    DigitInput::new(model, data, hl, l2, s).calibrate(&vec![1.0; n_terms(model.kind)]).links_mm
}

/// Arguments of `exocal design-protocol`.
#[derive(Clone, Debug)]
pub struct DesignArgs<'a> {
    pub device: &'a Path,
    pub flat: &'a Path,
    pub mcp: &'a Path,
    pub pipeline: Option<&'a Path>,
    pub hand_length_cm: Option<f64>,
    pub out: &'a Path,
}

/// `exocal design-protocol`: the design of every digit of the device present in both
/// recordings, written as JSON `{"digits": [DigitDesign]}`; returns one line per digit
/// and candidate, ranked (smallest free-direction standard error first).
pub fn design_protocol(args: &DesignArgs<'_>) -> Result<Vec<String>> {
    let device = Device::load(args.device)?;
    let pipeline = match args.pipeline {
        Some(p) => Some(Pipeline::load(p)?),
        None => None,
    };
    let settings = pipeline.as_ref().map(|p| p.study.calibration.clone()).unwrap_or_default();
    let ext = pipeline.as_ref().map(|p| p.extended.clone()).unwrap_or_default();
    crate::calibrate::run::check_hand_length(args.hand_length_cm)?;
    let flat = ExoRecording::read(args.flat, &device)?;
    let mcp = ExoRecording::read(args.mcp, &device)?;
    let mut designs = Vec::new();
    let mut inputs = BTreeMap::new();
    for (digit, model) in &device.digits {
        if !(flat.digits.contains_key(digit) && mcp.digits.contains_key(digit)) {
            continue;
        }
        let data = crate::calibrate::input::calibration_data(&flat, &mcp, *digit, settings.decimate_hz)?;
        crate::calibrate::input::check_data(&data, *digit, &flat, &mcp, &settings.checks)?;
        // The paper calibration the design starts from is not determined without φ2's motion.
        if let Some(m) = crate::calibrate::checks::mcp_motion_check(model, &data) {
            return Err(Error::bad_input(
                args.mcp,
                format!("digit '{digit}': {m}: the paper calibration, and so the design, is not determined"),
            ));
        }
        let hl = args.hand_length_cm.unwrap_or(model.reference_hand_length_cm);
        let l2 = args.hand_length_cm.map(|h| model.segments_for_hand(h)).unwrap_or(model.nominal_segments)[1];
        let x = paper_links(model, &data, hl, l2, &settings);
        designs.push(design_digit(model, &data, &x, l2, &Unmodelled::from_settings(&settings), &ext));
        inputs.insert(*digit, (data, x, l2, hl));
    }
    let mut notes = Vec::new();
    match (inputs.get(&Digit::Index), inputs.get(&Digit::Thumb), device.base_frames_of(Digit::Index, Digit::Thumb)) {
        (Some(i), Some(t), Ok(frames)) => {
            let un = Unmodelled::from_settings(&settings);
            let [di, dt] = pick_two(&mut designs, Digit::Index, Digit::Thumb);
            let (mi, mt) = (&device.digits[&Digit::Index], &device.digits[&Digit::Thumb]);
            pinch_design((di, dt), (mi, i), (mt, t), frames, &un, &ext);
        }
        (Some(_), Some(_), Err(m)) => notes.push(format!("pinch: not computed: {m}")),
        _ => {}
    }
    if designs.is_empty() {
        return Err(Error::bad_input(
            args.flat,
            format!("no digit of device '{}' has columns in both recordings", device.name),
        ));
    }
    crate::files::write_json(args.out, &serde_json::json!({ "digits": designs }))?;
    let mut lines = notes;
    for d in &designs {
        let mut ranked: Vec<_> = d.designs.iter().collect();
        ranked.sort_by(|a, b| se_key(a.free_direction_se_mm).total_cmp(&se_key(b.free_direction_se_mm)));
        for (r, p) in ranked.iter().enumerate() {
            lines.push(format!(
                "{} #{}: {:<12} free direction {} SE {} mm, sigma_min {:.3e}",
                d.digit,
                r + 1,
                p.phases,
                d.free_direction,
                p.free_direction_se_mm.map(|v| format!("{v:.2}")).unwrap_or_else(|| "inf".into()),
                p.min_singular_value
            ));
        }
    }
    Ok(lines)
}

/// The two designs of `a` and `b`, mutably (both present).
fn pick_two(designs: &mut [DigitDesign], a: Digit, b: Digit) -> [&mut DigitDesign; 2] {
    let ia = designs.iter().position(|d| d.digit == a).expect("present");
    let ib = designs.iter().position(|d| d.digit == b).expect("present");
    designs.get_disjoint_mut([ia, ib]).expect("two digits")
}

/// One digit of one wearer as the pinch's design needs it: the paper recordings, the paper
/// calibration, L2 and the hand length.
type Planned = (CalibrationData, Vec<f64>, f64, f64);

/// One side of the pinch: the tip's L2, L3 from the hand length (the thumb's L2 its own).
fn pinch_side<'a>(
    m: &'a crate::model::DigitModel,
    p: &'a Planned,
    frame: crate::model::frames::BaseFrame,
) -> PinchSide<'a> {
    let (data, x, l2, hl) = p;
    let seg = m.segments_for_hand(*hl);
    let l2_tip = if m.kind == crate::model::DigitKind::Thumb { *l2 } else { seg[1] };
    PinchSide { model: m, data, x_hat: x, l2: *l2, tip_segments: [l2_tip, seg[2]], frame }
}

/// The pinch's design for one wearer (`crate::calibrate::pinch::design_pinch`).
fn pinch_design(
    designs: (&mut DigitDesign, &mut DigitDesign),
    index: (&crate::model::DigitModel, &Planned),
    thumb: (&crate::model::DigitModel, &Planned),
    frames: (crate::model::frames::BaseFrame, crate::model::frames::BaseFrame),
    un: &Unmodelled,
    ext: &crate::settings::ExtendedSettings,
) {
    let (i, t) = (pinch_side(index.0, index.1, frames.0), pinch_side(thumb.0, thumb.1, frames.1));
    crate::calibrate::pinch::design_pinch(designs, &i, &t, un, ext);
}

fn se_key(v: Option<f64>) -> f64 {
    v.filter(|v| v.is_finite()).unwrap_or(f64::INFINITY)
}

/// Arguments of `exocal extended`.
#[derive(Clone, Debug)]
pub struct ExtendedArgs<'a> {
    /// BUILD of the extended twin dataset (ingested and synced).
    pub build: &'a Path,
    /// The extended twin dataset (its `exo/<phase>.csv`).
    pub dataset: &'a Path,
    pub pipeline: &'a Path,
    /// The paper study's averaged optimal weights (`optimal_weights.json`).
    pub paper_weights: &'a Path,
}

/// One subject's new phases per digit, decimated, from `DATASET/<subject>/exo/<phase>.csv`.
fn load_phases(
    dataset: &Path,
    subject: &str,
    device: &Device,
    decimate_hz: f64,
) -> Result<BTreeMap<(Digit, Candidate), crate::protocol::PhaseData>> {
    let mut out = BTreeMap::new();
    for c in Candidate::ALL.into_iter().filter(|c| c.kind().is_some()) {
        let path = dataset.join(subject).join("exo").join(format!("{}.csv", c.name()));
        if !path.is_file() {
            return Err(Error::bad_input(
                &path,
                "missing: the extended study needs the twin simulated with `--protocol extended` (docs/twin.md §5.8)",
            ));
        }
        let rec = ExoRecording::read(&path, device)?;
        for d in c.digits() {
            if rec.digits.contains_key(d) {
                out.insert((*d, c), crate::calibrate::input::decimate(&rec, *d, decimate_hz)?);
            }
        }
    }
    Ok(out)
}

/// The MAEs of one calibration of one digit (the thumb's or the index's metrics).
fn maes(
    model: &crate::model::DigitModel,
    s: &SubjectData,
    links: &[f64],
    l2: f64,
    scoring: &crate::settings::ScoringSettings,
) -> [(Metric, f64); 3] {
    let seg = evaluate::segments(s, model);
    let e = evaluate::errors(model, links, l2, &seg, scoring, s.trials_for(model.digit));
    let [mcp, second, tip] = if model.digit == Digit::Thumb {
        [Metric::ThumbMcp, Metric::ThumbIp, Metric::ThumbTip]
    } else {
        [Metric::IndexMcp, Metric::IndexPip, Metric::IndexTip]
    };
    [(mcp, e.joint_mae_deg[0]), (second, e.joint_mae_deg[1]), (tip, e.tip_mae_mm)]
}

/// Solve the extended problem from the nominal links (Levenberg–Marquardt, the pipeline's tolerances).
fn calibrate_extended(
    input: &DigitInput<'_>,
    pre: &PreparedData,
    phases: &[ExtraPhase],
    w: &[f64],
    with_prior: bool,
) -> Vec<f64> {
    let m = input.model;
    let prior = if with_prior { prior_for(m, input.hand_length_cm, w, input.settings) } else { Prior::none(m) };
    let p = ExtendedProblem::new(m, input.data, pre, phases, w, prior, input.l2);
    lm::solve(&p, &m.nominal_links, &input.settings.solver.clone(), false).x
}

/// What every step of the extended study reads: the device, the subjects, the pipeline's
/// calibration and extended settings, the unmodelled-error model, the paper protocol's
/// averaged weights and each subject's recorded new phases.
struct Study<'a> {
    pipeline: &'a Pipeline,
    device: &'a Device,
    subjects: &'a [SubjectData],
    paper_w: BTreeMap<Digit, Vec<f64>>,
    un: Unmodelled,
    phase_data: Vec<BTreeMap<(Digit, Candidate), crate::protocol::PhaseData>>,
}

impl Study<'_> {
    fn settings(&self) -> &CalibrationSettings {
        &self.pipeline.study.calibration
    }
    fn ext(&self) -> &crate::settings::ExtendedSettings {
        &self.pipeline.extended
    }
}

/// `exocal extended` (module documentation): the design per subject and digit, the
/// candidates ranked, the phase chosen per digit, the weight search with it, the
/// validation, and the comparison with the paper protocol under the study's rule.
pub fn run_extended(args: &ExtendedArgs<'_>) -> Result<ExtendedStudy> {
    let pipeline = Pipeline::load(args.pipeline)?;
    let device = Device::load(pipeline.device()?)?;
    let subjects = super::stages::load_subjects(args.build, &pipeline, &device)?;
    // The paper's weights before the recordings, so a bad weights file is named first.
    let paper_w = crate::calibrate::run::load_weights(args.paper_weights, &device)?;
    let phase_data = subjects
        .iter()
        .map(|s| load_phases(args.dataset, &s.id, &device, pipeline.study.calibration.decimate_hz))
        .collect::<Result<_>>()?;
    let cx = Study {
        paper_w,
        un: Unmodelled::from_settings(&pipeline.study.calibration),
        pipeline: &pipeline,
        device: &device,
        subjects: &subjects,
        phase_data,
    };
    let designs = design_all(&cx);
    let candidates = rank_candidates(&designs);
    let choice = choose(&designs, cx.ext());
    let weights = search_weights(&cx, &choice);
    let rows: Vec<SubjectExtended> =
        (0..subjects.len()).into_par_iter().map(|i| validate_subject(&cx, &choice, &designs, &weights, i)).collect();
    let st = &pipeline.study;
    let comparison = compare(&rows, st.seed, pipeline.statistics.bootstrap_resamples);
    let free = free_direction_se(&designs, &rows);
    let mut samples = BTreeMap::new();
    for (i, s) in subjects.iter().enumerate() {
        let per: BTreeMap<Digit, usize> = DIGITS
            .iter()
            .map(|d| (*d, choice.phases_of(&cx, i, *d).iter().map(|p| p.data.sensors.len()).sum()))
            .collect();
        samples.insert(s.id.clone(), per);
    }
    Ok(ExtendedStudy {
        results: ProtocolResults { candidates, chosen: choice.chosen, free_direction_se_mm: free, comparison },
        subjects: rows,
        weights,
        samples,
        calibrated_with: choice.calibrated_with,
    })
}

/// Step 1: the design per subject and digit, from the exo data alone (the pinch's where
/// the device file gives the base frames).
fn design_all(cx: &Study<'_>) -> Vec<Vec<DigitDesign>> {
    let (device, settings, ext, un) = (cx.device, cx.settings(), cx.ext(), &cx.un);
    cx.subjects
        .par_iter()
        .map(|s| {
            let inputs: Vec<_> = DIGITS
                .iter()
                .map(|d| {
                    let m = &device.digits[d];
                    let l2 = l2_for(s, m);
                    let x = paper_links(m, &s.calibration[d], s.hand_length_cm, l2, settings);
                    (s.calibration[d].clone(), x, l2, s.hand_length_cm)
                })
                .collect();
            let mut ds: Vec<DigitDesign> = DIGITS
                .iter()
                .zip(&inputs)
                .map(|(d, (data, x, l2, _))| design_digit(&device.digits[d], data, x, *l2, un, ext))
                .collect();
            if let Ok(frames) = device.base_frames_of(Digit::Index, Digit::Thumb) {
                let [di, dt] = pick_two(&mut ds, Digit::Index, Digit::Thumb);
                let (mi, mt) = (&device.digits[&Digit::Index], &device.digits[&Digit::Thumb]);
                pinch_design((di, dt), (mi, &inputs[0]), (mt, &inputs[1]), frames, un, ext);
            }
            ds
        })
        .collect()
}

/// The cohort mean of `f` over the subjects' designs of phase set `name` for the digit at
/// `digit` in [`DIGITS`]; `None` unless every subject has a value.
fn cohort_mean(
    designs: &[Vec<DigitDesign>],
    digit: usize,
    name: &str,
    f: &dyn Fn(&extended::PhaseDesign) -> Option<f64>,
) -> Option<f64> {
    let v: Vec<f64> =
        designs.iter().filter_map(|ds| ds[digit].designs.iter().find(|p| p.phases == name).and_then(f)).collect();
    (v.len() == designs.len() && !v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// The cohort-mean free-direction SE of phase set `name` for the digit at `digit`.
fn mean_se(designs: &[Vec<DigitDesign>], digit: usize, name: &str) -> Option<f64> {
    cohort_mean(designs, digit, name, &|p| p.free_direction_se_mm)
}

/// Step 1's table: per candidate, the cohort means of each digit's free-direction SE and
/// smallest singular value (a digit the candidate does not move keeps the paper's).
fn rank_candidates(designs: &[Vec<DigitDesign>]) -> Vec<CandidateRow> {
    Candidate::ALL
        .iter()
        .map(|c| {
            let mut row = CandidateRow {
                name: c.name().into(),
                digits: c.digits().to_vec(),
                free_direction_se_mm: PerDigit::default(),
                min_singular_value: PerDigit::default(),
            };
            for (k, d) in DIGITS.iter().enumerate() {
                let name = if c.digits().contains(d) { c.name() } else { "paper" };
                row.free_direction_se_mm.set(*d, mean_se(designs, k, name));
                row.min_singular_value.set(*d, cohort_mean(designs, k, name, &|p| Some(p.min_singular_value)));
            }
            row
        })
        .collect()
}

/// Step 2's outcome: the candidates chosen (in digit order, each once), and per digit the
/// phase it is calibrated with.
struct Choice {
    chosen: Vec<String>,
    calibrated_for: BTreeMap<Digit, Candidate>,
    calibrated_with: BTreeMap<Digit, String>,
}

impl Choice {
    /// Subject `i`'s recorded extra phase for `d` (none where the digit has no chosen phase).
    fn phases_of(&self, cx: &Study<'_>, i: usize, d: Digit) -> Vec<ExtraPhase> {
        self.calibrated_for
            .get(&d)
            .and_then(|c| cx.phase_data[i].get(&(d, *c)).map(|data| ExtraPhase { candidate: *c, data: data.clone() }))
            .into_iter()
            .collect()
    }
}

/// Step 2: chosen, per digit, the smallest cohort-mean free-direction SE among its
/// candidates (the pinch among them). The calibration needs a phase with terms of the
/// digit's own links; the pinch has none yet (its rows couple both digits), so where it is
/// chosen the digit is calibrated with the best single-digit candidate (`calibrated_with`).
fn choose(designs: &[Vec<DigitDesign>], ext: &crate::settings::ExtendedSettings) -> Choice {
    let requested: Vec<Candidate> = ext.phases.iter().filter_map(|n| Candidate::parse(n)).collect();
    let mut chosen_for: BTreeMap<Digit, Candidate> = BTreeMap::new();
    let mut calibrated_for: BTreeMap<Digit, Candidate> = BTreeMap::new();
    for (k, d) in DIGITS.iter().enumerate() {
        let pool: Vec<Candidate> = if requested.is_empty() { Candidate::ALL.to_vec() } else { requested.clone() }
            .into_iter()
            .filter(|c| c.digits().contains(d))
            .collect();
        let best = |pool: &mut dyn Iterator<Item = Candidate>| {
            pool.min_by(|a, b| se_key(mean_se(designs, k, a.name())).total_cmp(&se_key(mean_se(designs, k, b.name()))))
        };
        if let Some(b) = best(&mut pool.iter().copied()) {
            chosen_for.insert(*d, b);
        }
        if let Some(b) = best(&mut pool.iter().copied().filter(|c| c.kind().is_some())) {
            calibrated_for.insert(*d, b);
        }
    }
    let mut chosen: Vec<String> = Vec::new();
    for c in DIGITS.iter().filter_map(|d| chosen_for.get(d)) {
        if !chosen.iter().any(|n| n == c.name()) {
            chosen.push(c.name().to_string());
        }
    }
    let calibrated_with = calibrated_for.iter().map(|(d, c)| (*d, c.name().to_string())).collect();
    Choice { chosen, calibrated_for, calibrated_with }
}

/// Step 3: the weight search per subject and digit with the chosen phase (with the prior),
/// then the average over subjects; per digit the weights' names and their means.
fn search_weights(cx: &Study<'_>, choice: &Choice) -> BTreeMap<Digit, (Vec<String>, Vec<f64>)> {
    let (study, settings, ext) = (&cx.pipeline.study, cx.settings(), cx.ext());
    let mut weights = BTreeMap::new();
    for d in DIGITS {
        let m = &cx.device.digits[&d];
        let per_subject: Vec<Vec<f64>> = cx
            .subjects
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let phases = choice.phases_of(cx, i, d);
                let l2 = l2_for(s, m);
                let cal = &s.calibration[&d];
                let input = DigitInput::new(m, cal, s.hand_length_cm, l2, settings);
                let pre = PreparedData::new(m, cal);
                let trials = PreparedTrials::new(m, s.trials_for(d));
                let k = extended::n_weights(m, &phases);
                let draws = draw_weights(study.seed ^ 0x23, &s.id, d, k, ext.samples, study.weight_range);
                let scores: Vec<f64> = draws
                    .par_iter()
                    .map(|w| {
                        evaluate::score_prepared(m, &trials, &calibrate_extended(&input, &pre, &phases, w, true), l2)
                    })
                    .collect();
                let best = (0..scores.len()).fold(0, |b, i| if scores[i] < scores[b] { i } else { b });
                draws[best].clone()
            })
            .collect();
        let k = per_subject.first().map(Vec::len).unwrap_or(0);
        let mean: Vec<f64> =
            (0..k).map(|j| per_subject.iter().map(|w| w[j]).sum::<f64>() / per_subject.len() as f64).collect();
        weights.insert(d, (extended::weight_names(m, &choice.phases_of(cx, 0, d)), mean));
    }
    weights
}

/// Step 4: subject `i` validated with the paper protocol's and the extended protocol's
/// calibrations, and the free-direction SE its recorded phases reach (no prior).
fn validate_subject(
    cx: &Study<'_>,
    choice: &Choice,
    designs: &[Vec<DigitDesign>],
    weights: &BTreeMap<Digit, (Vec<String>, Vec<f64>)>,
    i: usize,
) -> SubjectExtended {
    let (s, settings, ext, study) = (&cx.subjects[i], cx.settings(), cx.ext(), &cx.pipeline.study);
    let mut mae: BTreeMap<ExtendedMethod, BTreeMap<Metric, f64>> = BTreeMap::new();
    let mut recorded = PerDigit::default();
    for (k, d) in DIGITS.into_iter().enumerate() {
        let m = &cx.device.digits[&d];
        let phases = choice.phases_of(cx, i, d);
        let l2 = l2_for(s, m);
        let cal = &s.calibration[&d];
        let input = DigitInput::new(m, cal, s.hand_length_cm, l2, settings);
        let pre = PreparedData::new(m, cal);
        let opt = &weights[&d].1;
        let even = vec![1.0; opt.len()];
        let paper_links = input.calibrate(&cx.paper_w[&d]).links_mm;
        let runs = [
            (ExtendedMethod::PaperOpt, paper_links),
            (ExtendedMethod::ExtendedOpt, calibrate_extended(&input, &pre, &phases, opt, true)),
            (ExtendedMethod::ExtendedEven, calibrate_extended(&input, &pre, &phases, &even, true)),
            (ExtendedMethod::ExtendedOptNoPrior, calibrate_extended(&input, &pre, &phases, opt, false)),
        ];
        for (method, links) in &runs {
            mae.entry(*method).or_default().extend(maes(m, s, links, l2, &study.scoring));
        }
        // The recorded phase's information at the paper calibration, no prior.
        let x = self::paper_links(m, cal, s.hand_length_cm, l2, settings);
        let paper =
            crate::calibrate::problem::CalibrationProblem::new(m, cal, &vec![1.0; n_terms(m.kind)], Prior::none(m), l2);
        let jd = paper.data_jacobian(&x);
        let (ap, bp, _) = crate::calibrate::diagnostics::data_information(&paper, &x, &jd, &cx.un);
        let (mut a, mut b) = (ap, bp);
        for p in &phases {
            let w = vec![1.0; p.candidate.terms(m).len()];
            let (ac, bc) = extended::phase_information(
                p.candidate,
                m,
                &x,
                l2,
                &p.data.sensors,
                &w,
                &extended::PhaseErrors::from_settings(ext),
            );
            a += ac;
            b += bc;
        }
        let v = nalgebra::DVector::from_vec(designs[i][k].free_direction_vector.clone());
        let se =
            crate::calibrate::diagnostics::covariance(a, &b).map(|c| (v.transpose() * c * &v)[(0, 0)].max(0.0).sqrt());
        recorded.set(d, se);
    }
    SubjectExtended { subject: s.id.clone(), designs: designs[i].clone(), recorded_free_se_mm: recorded, mae }
}

/// Step 5: extended Opt. against paper Opt. per metric under the study's one rule.
fn compare(rows: &[SubjectExtended], seed: u64, resamples: usize) -> BTreeMap<Metric, MetricComparison> {
    let cohort = |method: ExtendedMethod, metric: Metric| -> f64 {
        rows.iter().map(|r| r.mae[&method][&metric]).sum::<f64>() / rows.len().max(1) as f64
    };
    let mut comparison = BTreeMap::new();
    for metric in Metric::ALL {
        let diffs: Vec<f64> = rows
            .iter()
            .map(|r| r.mae[&ExtendedMethod::ExtendedOpt][&metric] - r.mae[&ExtendedMethod::PaperOpt][&metric])
            .collect();
        let c = statistics::PairedTest::of(seed, resamples, &format!("extended_opt-paper_opt/{metric}"), &diffs);
        comparison.insert(
            metric,
            MetricComparison {
                paper_opt: cohort(ExtendedMethod::PaperOpt, metric),
                extended_opt: cohort(ExtendedMethod::ExtendedOpt, metric),
                extended_even: cohort(ExtendedMethod::ExtendedEven, metric),
                mean_diff: c.mean_diff,
                ci95: c.ci95,
                wilcoxon_p: c.wilcoxon_p,
                n: c.n,
            },
        );
    }
    comparison
}

/// The cohort-mean free-direction SE without a prior: the paper protocol's (from the
/// designs) and the extended protocol's with its phases as recorded (from the validation).
fn free_direction_se(designs: &[Vec<DigitDesign>], rows: &[SubjectExtended]) -> FreeSe {
    let mut free = FreeSe { paper_no_prior: PerDigit::default(), extended_no_prior: PerDigit::default() };
    for (k, d) in DIGITS.into_iter().enumerate() {
        free.paper_no_prior.set(d, mean_se(designs, k, "paper"));
        let v: Vec<f64> = rows
            .iter()
            .filter_map(|r| if d == Digit::Index { r.recorded_free_se_mm.index } else { r.recorded_free_se_mm.thumb })
            .collect();
        free.extended_no_prior
            .set(d, (v.len() == rows.len() && !v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64));
    }
    free
}

#[cfg(test)]
mod tests {
    use super::ExtendedMethod;

    #[test]
    fn extended_methods_order_and_serialise_as_their_keys() {
        for w in ExtendedMethod::ALL.windows(2) {
            assert!(w[0] < w[1] && w[0].key() < w[1].key(), "{:?} {:?}", w[0], w[1]);
        }
        for m in ExtendedMethod::ALL {
            assert_eq!(serde_json::to_value(m).unwrap(), serde_json::Value::String(m.key().into()));
        }
    }
}
