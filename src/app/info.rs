//! `duffsweep info`: the adapters wgpu sees, the CPU, and what `--backend auto` would pick.

use crate::engine::device::cpu_description;

/// `duffsweep info`.
pub fn run() -> anyhow::Result<()> {
    use std::fmt::Write as _;
    crate::engine::cpu::Simd::check_env()?;
    let adapters = crate::engine::gpu::list_adapters();
    // Written in one go, so a closed pipe (`duffsweep info | head`) is an error the binary
    // treats as success rather than a panic in println!.
    let mut o = String::new();
    if adapters.is_empty() {
        let _ = writeln!(o, "no wgpu adapters found");
    }
    for a in &adapters {
        let _ = writeln!(o, "adapter: {}", a.name);
        let _ = writeln!(
            o,
            "  type: {}  backend: {}  driver: {} {}",
            a.device_type, a.backend, a.driver, a.driver_info
        );
        let _ = writeln!(
            o,
            "  shader f64: {}  max storage binding: {} B  max buffer: {} B  max workgroups/dim: {}",
            a.shader_f64,
            a.max_storage_buffer_binding_size,
            a.max_buffer_size,
            a.max_compute_workgroups_per_dimension
        );
        let _ = writeln!(o, "  hardware: {}", a.hardware);
        let _ = writeln!(
            o,
            "  --precision f64: {}",
            if a.shader_f64 {
                "the f64 kernel (SHADER_F64), after its check against the CPU"
            } else {
                "on the CPU (no SHADER_F64)"
            }
        );
    }
    let _ = writeln!(
        o,
        "cpu: {}",
        cpu_description(crate::engine::cpu::Simd::detect())
    );
    let auto = adapters.iter().find(|a| a.hardware);
    let _ = match auto {
        Some(a) => writeln!(o, "auto picks: gpu ({})", a.name),
        None => writeln!(
            o,
            "auto picks: cpu ({}); software adapters run only with --backend gpu",
            cpu_description(crate::engine::cpu::Simd::detect())
        ),
    };
    std::io::Write::write_all(&mut std::io::stdout().lock(), o.as_bytes())?;
    Ok(())
}
