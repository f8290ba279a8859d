//! Helpers shared by the integration tests (`mod common;` in each test file that uses them).

use std::path::Path;

#[allow(dead_code)]
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The twin's default cohort (`datasets/maestro-twin/cohort.toml`) with the device path
/// `device` and, when `subjects` is not empty, only those subjects (the list of subjects
/// recorded without a sync line is filtered the same way).
#[allow(dead_code)]
pub fn cohort_subset(device: &Path, subjects: &[&str]) -> toml::Table {
    let text = std::fs::read_to_string(Path::new(ROOT).join("datasets/maestro-twin/cohort.toml")).unwrap();
    let mut v: toml::Table = toml::from_str(&text).unwrap();
    v.insert("device".into(), toml::Value::String(device.display().to_string()));
    if subjects.is_empty() {
        return v;
    }
    let keep = |x: &toml::Value| subjects.contains(&x.as_str().unwrap_or_else(|| x["id"].as_str().unwrap()));
    let subs = v["subjects"].as_array().unwrap().iter().filter(|x| keep(x)).cloned().collect();
    v.insert("subjects".into(), toml::Value::Array(subs));
    let streams = v.get_mut("streams").unwrap().as_table_mut().unwrap();
    let without = streams["subjects_without_sync"].as_array().unwrap().iter().filter(|x| keep(x)).cloned().collect();
    streams.insert("subjects_without_sync".into(), toml::Value::Array(without));
    v
}

/// Copy the folder `from` into `to`, recursively (created as needed).
#[allow(dead_code)]
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}
