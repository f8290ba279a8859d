//! draw (in progress)
