//! Small shared helpers: atomic file output (nothing half-written), TOML/JSON loading
//! with errors that name the file.

use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `-` as a file name: standard input when read, standard output when written.
pub fn is_stdio(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Read a whole file (`-`: standard input), naming it in the error.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    if is_stdio(path) {
        let mut buf = Vec::new();
        std::io::Read::read_to_end(&mut std::io::stdin().lock(), &mut buf).map_err(|e| Error::io(path, e))?;
        return Ok(buf);
    }
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Open a file (`-`: standard input) for buffered reading, naming it in the error.
pub fn open_read(path: &Path) -> Result<Box<dyn std::io::BufRead>> {
    if is_stdio(path) {
        return Ok(Box::new(std::io::BufReader::with_capacity(1 << 16, std::io::stdin())));
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    Ok(Box::new(std::io::BufReader::with_capacity(1 << 16, file)))
}

/// Read a whole file (`-`: standard input), naming it in the error.
pub fn read_to_string(path: &Path) -> Result<String> {
    if is_stdio(path) {
        let bytes = read_bytes(path)?;
        return String::from_utf8(bytes).map_err(|_| Error::bad_input(path, "standard input is not UTF-8 text"));
    }
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// Parse a TOML file into `T`; unknown keys are rejected where `T` says
/// `deny_unknown_fields`, and the message names the file and the key.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = read_to_string(path)?;
    toml::from_str(&text).map_err(|e| Error::bad_input(path, format!("invalid TOML: {e}")))
}

/// Parse a JSON file into `T`, naming the file, line and column on failure.
pub fn load_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = read_to_string(path)?;
    serde_json::from_str(&text).map_err(|e| Error::bad_input(path, format!("invalid JSON: {e}")))
}

/// A file written through a temporary sibling and renamed into place on [`commit`],
/// so a failed stage never leaves a half-written output behind.
///
/// [`commit`]: AtomicFile::commit
pub struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    writer: Option<std::io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    /// Create the temporary file next to `target` (creating parent folders).
    pub fn create(target: &Path) -> Result<Self> {
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = target.with_file_name(format!(".{name}.tmp{}", std::process::id()));
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        Ok(AtomicFile { target: target.to_path_buf(), tmp, writer: Some(std::io::BufWriter::new(file)) })
    }

    /// The buffered writer.
    pub fn writer(&mut self) -> &mut std::io::BufWriter<std::fs::File> {
        self.writer.as_mut().expect("AtomicFile used after commit")
    }

    /// Flush and rename into place.
    pub fn commit(mut self) -> Result<()> {
        let mut w = self.writer.take().expect("AtomicFile committed twice");
        w.flush().map_err(|e| Error::io(&self.tmp, e))?;
        drop(w);
        std::fs::rename(&self.tmp, &self.target).map_err(|e| Error::io(&self.target, e))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer().flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.is_some() {
            self.writer = None;
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write `bytes` to `path` atomically (`-`: to standard output).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if is_stdio(path) {
        let mut out = std::io::stdout().lock();
        return out.write_all(bytes).and_then(|()| out.flush()).map_err(|e| Error::io(path, e));
    }
    let mut f = AtomicFile::create(path)?;
    f.writer().write_all(bytes).map_err(|e| Error::io(path, e))?;
    f.commit()
}

/// Serialize `value` as pretty JSON to `path` atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| Error::Usage(format!("cannot serialize {}: {e}", path.display())))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// serde_json's `float_roundtrip` feature: every written f64 reads back bit-identical
    /// (without it about one value in ten in [0, 1000) comes back one ulp off).
    #[test]
    fn json_f64_round_trip_is_bit_identical() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut values: Vec<f64> = (0..20_000).map(|_| rng.random::<f64>() * 1000.0).collect();
        values.extend((0..20_000).map(|_| f64::from_bits(rng.random::<u64>())).filter(|v| v.is_finite()));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("floats.json");
        write_json(&path, &values).unwrap();
        let back: Vec<f64> = load_json(&path).unwrap();
        assert_eq!(back.len(), values.len());
        let off = values.iter().zip(&back).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!(off, 0, "{off} of {} values changed in the JSON round trip", values.len());
    }
}
