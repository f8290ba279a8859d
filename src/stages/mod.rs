//! The stages over one device, recording or dataset: each is one `exocal` subcommand
//! (docs/formats.md §7) and reads and writes the [`crate::formats`].
//!
//! [`ingest`]: recordings → checked BUILD artifacts (§6); [`sync`]: exo–mocap offsets by
//! TTL or cross-correlation (§6); [`track`]: sensors → joint angles and fingertips with a
//! links file (§7); [`draw`]: one digit's linkage at a pose (paper Fig. 2);
//! [`sensitivity`]: how far each virtual link moves the fingertip (§6, paper Fig. 4).

pub mod draw;
pub mod ingest;
pub mod sensitivity;
pub mod sync;
pub mod track;
