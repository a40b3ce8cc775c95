//! Every `wgpu::` call of duffsweep lives under this module: adapters and devices here, the
//! ensemble kernel's pipeline, buffers, chunked dispatch and readback in `ensemble.rs`.
//!
//! "Get a device" (`GpuContext::open`) is separate from "run on this device" (`GpuEnsemble`), so
//! tests and benches pass a context in. `WGPU_BACKEND` and `WGPU_ADAPTER_NAME` are honoured.

pub mod ensemble;

pub use ensemble::GpuEnsemble;

use crate::engine::device::DeviceInfo;
use crate::error::{Error, Result};
use serde::Serialize;

/// What `duffsweep info` reports of one adapter.
#[derive(Clone, Debug, Serialize)]
pub struct AdapterReport {
    pub name: String,
    pub device_type: String,
    pub backend: String,
    pub driver: String,
    pub driver_info: String,
    pub shader_f64: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
    pub max_compute_invocations_per_workgroup: u32,
    /// A real GPU (discrete, integrated or virtual), not a CPU rasteriser.
    pub hardware: bool,
}

fn report(a: &wgpu::Adapter) -> AdapterReport {
    let i = a.get_info();
    let l = a.limits();
    AdapterReport {
        name: i.name.clone(),
        device_type: format!("{:?}", i.device_type),
        backend: format!("{:?}", i.backend),
        driver: i.driver.clone(),
        driver_info: i.driver_info.clone(),
        shader_f64: a.features().contains(wgpu::Features::SHADER_F64),
        max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
        max_buffer_size: l.max_buffer_size,
        max_compute_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
        max_compute_invocations_per_workgroup: l.max_compute_invocations_per_workgroup,
        hardware: matches!(
            i.device_type,
            wgpu::DeviceType::DiscreteGpu
                | wgpu::DeviceType::IntegratedGpu
                | wgpu::DeviceType::VirtualGpu
        ),
    }
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// The adapters wgpu sees (after `WGPU_BACKEND`), with compute capability.
pub fn list_adapters() -> Vec<AdapterReport> {
    let inst = instance();
    pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(report)
        .filter(|r| r.max_compute_invocations_per_workgroup >= crate::layout::WORKGROUP_SIZE)
        .collect()
}

/// An open device and queue on one adapter.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: AdapterReport,
    pub limits: wgpu::Limits,
    /// SHADER_F64 was requested (the adapter has it), so the f64 kernel can be compiled.
    pub f64_enabled: bool,
}

impl GpuContext {
    /// Opens the first suitable adapter: the first matching `WGPU_ADAPTER_NAME` if set, else
    /// hardware adapters before software ones. With `require_hardware`, a software adapter
    /// (llvmpipe/lavapipe) is not taken and `Ok(None)` is returned instead.
    pub fn open(require_hardware: bool) -> Result<Option<GpuContext>> {
        let inst = instance();
        let mut adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        adapters.retain(|a| {
            a.limits().max_compute_invocations_per_workgroup >= crate::layout::WORKGROUP_SIZE
        });
        if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
            let want = want.to_lowercase();
            adapters.retain(|a| a.get_info().name.to_lowercase().contains(&want));
        }
        // Hardware first; among equals, native APIs before OpenGL.
        adapters.sort_by_key(|a| {
            (
                !report(a).hardware,
                a.get_info().backend == wgpu::Backend::Gl,
            )
        });
        if require_hardware {
            adapters.retain(|a| report(a).hardware);
        }
        let Some(adapter) = adapters.into_iter().next() else {
            return Ok(None);
        };
        let info = report(&adapter);
        let alim = adapter.limits();
        let mut limits = wgpu::Limits::downlevel_defaults();
        limits.max_storage_buffer_binding_size = alim.max_storage_buffer_binding_size;
        limits.max_buffer_size = alim.max_buffer_size;
        limits.max_compute_workgroups_per_dimension = alim.max_compute_workgroups_per_dimension;
        limits.max_storage_buffers_per_shader_stage =
            alim.max_storage_buffers_per_shader_stage.max(4);
        // f64 only where the adapter offers it; the f32 kernel needs no feature.
        let f64_enabled = info.shader_f64;
        let features = if f64_enabled {
            wgpu::Features::SHADER_F64
        } else {
            wgpu::Features::empty()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("duffsweep"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| Error::Gpu {
            context: format!("request_device on {}", info.name),
            message: e.to_string(),
        })?;
        Ok(Some(GpuContext {
            device,
            queue,
            info,
            limits,
            f64_enabled,
        }))
    }

    /// Metadata describing this device, with the reason it was chosen.
    pub fn device_info(&self, reason: &str) -> DeviceInfo {
        DeviceInfo {
            backend: "gpu".into(),
            name: self.info.name.clone(),
            api: self.info.backend.clone(),
            driver: format!("{} {}", self.info.driver, self.info.driver_info)
                .trim()
                .to_string(),
            device_type: self.info.device_type.clone(),
            reason: reason.to_string(),
        }
    }
}
