//! The C3D motion-capture format (placeholder: filled by the C3D work).

/// Errors reading or writing C3D.
#[derive(Debug, thiserror::Error)]
pub enum C3dError {
    /// Placeholder.
    #[error("{0}")]
    Other(String),
}
