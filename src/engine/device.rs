//! The description of what ran a sweep (backend, device, driver, why it was chosen), recorded in
//! every output's sidecar so every number names its device.

use super::cpu::Simd;
use serde::Serialize;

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

pub fn cpu_info(reason: String) -> DeviceInfo {
    DeviceInfo {
        backend: "cpu".into(),
        name: cpu_name(),
        api: format!(
            "rayon ({} threads), {}",
            rayon::current_num_threads(),
            Simd::detect().name()
        ),
        driver: String::new(),
        device_type: "Cpu".into(),
        reason,
    }
}

/// The CPU's model name, from /proc/cpuinfo where there is one.
pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// The CPU as reports name it: model, threads and the vector instructions of the lanes loop.
pub fn cpu_description(simd: Simd) -> String {
    format!(
        "{} ({} threads, {})",
        cpu_name(),
        rayon::current_num_threads(),
        simd.name()
    )
}
