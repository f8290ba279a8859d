//! The files exocal reads and writes, each checked at the edge so code past the reader
//! relies on its invariants (docs/formats.md §6–§7).
//!
//! In floor order: [`device`], the device description TOML (constants, nominal links,
//! ranges, §2.6); [`links`], the virtual-links JSON that `calibrate` writes and `track`
//! reads (§7); [`recording`], the exoskeleton CSV (§7); [`c3d`], the C3D motion-capture
//! format, reader and writer (§6); [`mocap_recording`], one motion-capture recording
//! from C3D or a lab system's text export (QTM TSV, OpenSim TRC, Vicon Nexus CSV) by the
//! file's extension, and their writers (§6.2); [`xdf`], LabRecorder's XDF, reader (with
//! pyxdf's clock correction) and writer (§6.2); [`lsl`], Lab Streaming Layer streams as a source and
//! a sink of `track` (liblsl loaded at run time; §7 "Live with LSL"); [`artifacts`], the per-trial BUILD artifacts (Parquet
//! tables and summaries) that `ingest` writes and the study reads (§6, §7).
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

// The lower floors, as paths inside this crate (`crate::model`, …).
use exocal_core::calibration;
use exocal_core::device;
use exocal_core::error;
use exocal_core::exo_channels;
use exocal_core::files;
use exocal_core::model;
use exocal_core::protocol;
use exocal_core::settings;

pub mod c3d;
pub mod links;
pub mod lsl;
pub mod mocap_recording;
pub mod recording;
pub mod subject_file;
pub mod xdf;
