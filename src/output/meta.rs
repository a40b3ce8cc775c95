//! The JSON metadata sidecar of a run: configuration, backend, adapter, precision, method,
//! version and wall time, so every number names the device that produced it.

use super::AtomicFile;
use crate::config::SweepConfig;
use crate::error::{Error, Result};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// The device a run used.
#[derive(Clone, Debug, Serialize, Default)]
pub struct DeviceInfo {
    /// "cpu" or "gpu".
    pub backend: String,
    /// Adapter name (GPU) or CPU description.
    pub name: String,
    /// wgpu backend (Vulkan, Metal, ...) or "rayon".
    pub api: String,
    pub driver: String,
    pub device_type: String,
    /// Why this backend was chosen (or what was substituted).
    pub reason: String,
}

#[derive(Serialize)]
pub struct RunMeta<'a> {
    pub program: &'static str,
    pub version: &'static str,
    pub config: &'a SweepConfig,
    pub n_trajectories: usize,
    pub total_steps: u32,
    pub measure_from_step: u32,
    pub precision: String,
    pub method: String,
    pub device: &'a DeviceInfo,
    pub wall_time_s: f64,
    pub row_order: &'static str,
    pub status_counts: std::collections::BTreeMap<String, usize>,
}

/// Writes the sidecar atomically.
pub fn write_meta(path: &Path, meta: &RunMeta) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    let s = serde_json::to_string_pretty(meta).map_err(|e| Error::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e),
    })?;
    f.writer()
        .write_all(s.as_bytes())
        .and_then(|_| f.writer().write_all(b"\n"))
        .map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e,
        })?;
    f.commit()
}
