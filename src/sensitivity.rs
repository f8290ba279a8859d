//! sensitivity (in progress)
