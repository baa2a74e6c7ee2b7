//! Stage-independent wgpu plumbing: the context (adapter and device), kernels described as data,
//! buffer upload and readback, and dispatch sizing.
//!
//! Every compute kernel is described once by a [`KernelDesc`]: its name (which is also the shader
//! file's stem, the WGSL entry point, the pipeline label and the bench id), its WGSL source, its
//! workgroup size, its bindings (group 0, binding = position in the table) and the layout of its
//! params struct. The same table builds the bind-group layout at run time and is checked against
//! the parsed WGSL by a CPU-only test (`tests/shaders.rs`), so a layout mismatch fails without a
//! GPU. This module names no kernel: [`crate::kernels::KERNELS`] lists them, above the stages
//! that define them.

use crate::error::{Error, Result};
use std::sync::Arc;

/// How a kernel binding is accessed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BindingKind {
    /// `var<uniform>`: the params struct.
    Uniform,
    /// `var<storage, read>`.
    StorageRead,
    /// `var<storage, read_write>`.
    StorageReadWrite,
}

/// One binding of a kernel: `@group(0) @binding(<index in the table>) var<...> name`.
#[derive(Clone, Copy, Debug)]
pub struct Binding {
    /// The WGSL variable's name.
    pub name: &'static str,
    /// Its address space and access.
    pub kind: BindingKind,
}

impl Binding {
    /// `var<uniform> name` (the params struct).
    pub const fn uniform(name: &'static str) -> Binding {
        Binding {
            name,
            kind: BindingKind::Uniform,
        }
    }
    /// `var<storage, read> name`.
    pub const fn read(name: &'static str) -> Binding {
        Binding {
            name,
            kind: BindingKind::StorageRead,
        }
    }
    /// `var<storage, read_write> name`.
    pub const fn read_write(name: &'static str) -> Binding {
        Binding {
            name,
            kind: BindingKind::StorageReadWrite,
        }
    }
}

/// Layout of a params struct shared between Rust and WGSL: name, total size, field offsets.
#[derive(Clone, Copy, Debug)]
pub struct ParamsLayout {
    /// The WGSL struct's name.
    pub name: &'static str,
    /// `size_of` the Rust struct; must equal the WGSL struct's span.
    pub size: usize,
    /// `(field name, byte offset)` for every field, in order.
    pub fields: &'static [(&'static str, usize)],
}

/// A compute kernel, described as data.
#[derive(Clone, Copy, Debug)]
pub struct KernelDesc {
    /// The one name: shader stem, entry point, pipeline label, bench id.
    pub name: &'static str,
    /// Path of the shader relative to the crate root (for messages).
    pub path: &'static str,
    /// WGSL source.
    pub source: &'static str,
    /// `@workgroup_size(x, 1, 1)`.
    pub workgroup_size: u32,
    /// Bindings in group 0, binding index = position.
    pub bindings: &'static [Binding],
    /// The params struct (binding 0 is always its uniform).
    pub params: ParamsLayout,
}

impl KernelDesc {
    /// Whether the shader uses f64 (WGSL `f64`): it builds only where the device has
    /// `SHADER_F64` ([`GpuContext::f64`]).
    pub fn needs_f64(&self) -> bool {
        self.source.contains("f64")
    }
}

/// A [`KernelDesc`] whose name, shader path and source all come from one stem: the shader
/// `shaders/<dir>/<name>.wgsl` with entry point `<name>`; the braces hold the other fields.
#[macro_export]
#[doc(hidden)]
macro_rules! kernel_desc {
    ($dir:literal, $name:literal, { $($rest:tt)* }) => {
        $crate::gpu::KernelDesc {
            name: $name,
            path: concat!("shaders/", $dir, "/", $name, ".wgsl"),
            source: include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/shaders/",
                $dir,
                "/",
                $name,
                ".wgsl"
            )),
            $($rest)*
        }
    };
}

/// Builds a [`ParamsLayout`] from a `#[repr(C)]` struct and its field names.
#[macro_export]
#[doc(hidden)]
macro_rules! params_layout {
    ($wgsl_name:literal, $ty:ty, [$($field:ident),* $(,)?]) => {
        $crate::gpu::ParamsLayout {
            name: $wgsl_name,
            size: ::std::mem::size_of::<$ty>(),
            fields: &[$((stringify!($field), ::std::mem::offset_of!($ty, $field))),*],
        }
    };
}

/// The device and queue, with what we learned about the adapter.
pub struct GpuContext {
    /// The logical device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Adapter name, backend, driver.
    pub info: wgpu::AdapterInfo,
    /// The limits the device was created with (the adapter's own, or lower where
    /// `AUTORIG_GPU_MAX_BINDING` asks for it).
    pub limits: wgpu::Limits,
    /// Whether the device was opened with `SHADER_F64` (f64 arithmetic in shaders: Vulkan
    /// drivers that report `shaderFloat64`, lavapipe and NVIDIA's among them; not Metal).
    pub f64: bool,
    pipelines: std::sync::Mutex<std::collections::HashMap<&'static str, Arc<Kernel>>>,
    health: Arc<Health>,
    counters: Counters,
    stages: std::sync::Mutex<Vec<StageUse>>,
    input: std::sync::atomic::AtomicU64,
    /// [`GpuContext::storage_shared`]'s buffers, each with the bytes it holds.
    shared: std::sync::Mutex<Vec<(Vec<u8>, Arc<wgpu::Buffer>)>>,
}

/// Host bytes [`GpuContext::storage_shared`] keeps at most (the oldest entries go first).
const SHARED_BYTES: usize = 256 << 20;

/// The bytes of a mesh's operator inputs as the host holds them: positions (3 × f32 per
/// vertex), triangles (3 × u32), L (CSR: u32 row offsets and columns, f64 values) and M (f64
/// per vertex) — what a device-resident stage needs at the least, and the yardstick of its
/// uploads ([`GpuContext::add_input`]).
pub fn operator_bytes(vertices: usize, triangles: usize, nnz: usize) -> u64 {
    (12 * vertices + 12 * triangles + 4 * (vertices + 1) + 12 * nnz + 8 * vertices) as u64
}

/// What the device was asked to move, counted by [`GpuContext`] as the work is recorded:
/// bytes written to it from the host (buffer creation and queue writes), bytes read back,
/// dispatches, and the **modelled** traffic of the dispatches — each dispatch counted as
/// reading or writing every buffer bound to it once (a streaming kernel's traffic; a kernel
/// that re-reads through its cache moves no more from memory, one that misses moves more).
/// `bytes_moved` divided by a GPU's memory bandwidth is the physical floor of its time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Traffic {
    /// Host → device bytes.
    pub upload_bytes: u64,
    /// Device → host bytes.
    pub download_bytes: u64,
    /// Compute dispatches recorded.
    pub dispatches: u64,
    /// Σ over dispatches of the bytes of the buffers bound to each (the roofline model).
    pub bytes_moved: u64,
}

impl Traffic {
    /// The traffic between `before` (an earlier [`GpuContext::traffic`]) and `self`.
    pub fn since(self, before: Traffic) -> Traffic {
        Traffic {
            upload_bytes: self.upload_bytes - before.upload_bytes,
            download_bytes: self.download_bytes - before.download_bytes,
            dispatches: self.dispatches - before.dispatches,
            bytes_moved: self.bytes_moved - before.bytes_moved,
        }
    }
}

impl std::ops::AddAssign for Traffic {
    fn add_assign(&mut self, o: Traffic) {
        self.upload_bytes += o.upload_bytes;
        self.download_bytes += o.download_bytes;
        self.dispatches += o.dispatches;
        self.bytes_moved += o.bytes_moved;
    }
}

/// An NVIDIA H100 SXM's peak memory bandwidth, bytes per second (HBM3, 3.35 TB/s): what
/// [`Traffic::bytes_moved`] is divided by for the modelled floor of a run's device time.
pub const H100_BYTES_PER_S: f64 = 3.35e12;

/// The counters behind [`Traffic`].
#[derive(Default)]
struct Counters {
    upload: std::sync::atomic::AtomicU64,
    download: std::sync::atomic::AtomicU64,
    dispatches: std::sync::atomic::AtomicU64,
    moved: std::sync::atomic::AtomicU64,
}

impl Counters {
    fn add(c: &std::sync::atomic::AtomicU64, n: u64) {
        c.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }
}

/// One stage's use of the device, as [`with_fallback`] records it (runs of the same stage on
/// the same backend are summed).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StageUse {
    /// The stage (`"k-means"`, `"bone heat"`, …).
    pub stage: String,
    /// `"gpu"`, or `"cpu"` where the stage fell back to its CPU twin.
    pub backend: &'static str,
    /// How many times the stage ran.
    pub runs: u32,
    /// The device traffic of those runs.
    #[serde(flatten)]
    pub traffic: Traffic,
    /// Their wall-clock seconds.
    pub seconds: f64,
}

/// A bind group with the bytes of the buffers bound to it (what a dispatch over it counts in
/// [`Traffic::bytes_moved`]).
pub struct Bound {
    group: wgpu::BindGroup,
    bytes: u64,
}

/// What went wrong on the device, shared with wgpu's callbacks, and the fallback policy.
#[derive(Default)]
struct Health {
    /// `--backend gpu`: a GPU fault fails the run instead of falling back.
    strict: std::sync::atomic::AtomicBool,
    /// Set after the first fault: later stages go straight to the CPU.
    faulted: std::sync::atomic::AtomicBool,
    /// The device-lost message, once lost.
    lost: std::sync::Mutex<Option<String>>,
    /// Errors raised outside any error scope (wgpu's default would panic on them).
    uncaptured: std::sync::Mutex<Vec<String>>,
    /// One-line notices of the fallbacks taken, for the caller to print.
    notices: std::sync::Mutex<Vec<String>>,
}

/// Runs a stage on the GPU when there is a healthy device, else (or when the GPU part fails with
/// [`Error::Gpu`]: a validation error, out of memory, a limit exceeded, a lost device) on the CPU.
/// A fallback is recorded as a notice ([`GpuContext::take_notices`]) and later stages go straight
/// to the CPU; when the context is strict (`--backend gpu`), the GPU error is returned instead.
/// Errors other than [`Error::Gpu`] are returned as they are.
pub fn with_fallback<T>(
    gpu: Option<&GpuContext>,
    stage: &str,
    on_gpu: impl FnOnce(&GpuContext) -> Result<T>,
    on_cpu: impl FnOnce() -> Result<T>,
) -> Result<T> {
    match gpu {
        Some(g) if g.healthy() => {
            let (t0, before) = (std::time::Instant::now(), g.traffic());
            match on_gpu(g).and_then(|t| {
                g.check()?;
                Ok(t)
            }) {
                Ok(t) => {
                    g.record_stage(stage, "gpu", g.traffic().since(before), t0.elapsed());
                    Ok(t)
                }
                Err(e @ Error::Gpu(_)) => {
                    g.fall_back(stage, e)?;
                    let out = on_cpu();
                    g.record_stage(stage, "cpu", g.traffic().since(before), t0.elapsed());
                    out
                }
                Err(e) => Err(e),
            }
        }
        _ => cpu_stage(gpu, stage, on_cpu),
    }
}

/// Runs `stage` on the CPU; with a GPU context, logs it there as a "cpu" stage (a stage with no
/// device twin in this run, or a faulted context), so the device report lists every compute
/// stage of the run.
pub fn cpu_stage<T>(gpu: Option<&GpuContext>, stage: &str, run: impl FnOnce() -> T) -> T {
    let t0 = std::time::Instant::now();
    let out = run();
    if let Some(g) = gpu {
        g.record_stage(stage, "cpu", Traffic::default(), t0.elapsed());
    }
    out
}

/// Runs `f` with the process's stderr (descriptor 2) sent to a temporary file. Vulkan and GL
/// drivers write there while an instance, adapter or device is made — Mesa prints `error:
/// XDG_RUNTIME_DIR is invalid or not set` twice without a runtime folder although nothing
/// failed — and a user reads that as our error. `AUTORIG_GPU_LOG=1` passes what they wrote on.
/// Whatever fails is reported through the [`Result`]s of the calls inside, not by the driver's
/// text. Anything else the process writes to stderr meanwhile (a spinner) is dropped too, so
/// keep `f` to the driver calls.
pub fn quiet_driver<T>(f: impl FnOnce() -> T) -> T {
    #[cfg(unix)]
    {
        use std::io::{Read, Seek, Write};
        use std::os::fd::AsRawFd;
        /// Puts the saved descriptor back, also when `f` panics.
        struct Restore(libc::c_int);
        impl Drop for Restore {
            fn drop(&mut self) {
                // SAFETY: `self.0` is a descriptor this guard owns (from `dup`); `dup2` onto 2
                // and `close` of our own copy touch no memory.
                unsafe {
                    libc::dup2(self.0, 2);
                    libc::close(self.0);
                }
            }
        }
        let Ok(mut log) = tempfile::tempfile() else {
            return f();
        };
        let _ = std::io::stderr().flush();
        // SAFETY: plain descriptor calls on descriptor 2 and on a file we hold open.
        let saved = unsafe { libc::dup(2) };
        if saved < 0 || unsafe { libc::dup2(log.as_raw_fd(), 2) } < 0 {
            if saved >= 0 {
                // SAFETY: our own duplicate, not used after this.
                unsafe { libc::close(saved) };
            }
            return f();
        }
        let out = {
            let _restore = Restore(saved);
            f()
        };
        if std::env::var("AUTORIG_GPU_LOG").as_deref() == Ok("1") {
            let mut text = String::new();
            if log.rewind().is_ok() && log.read_to_string(&mut text).is_ok() {
                eprint!("{text}");
            }
        }
        out
    }
    #[cfg(not(unix))]
    f()
}

/// A compiled kernel: pipeline and bind-group layout.
pub struct Kernel {
    /// The description it was built from.
    pub desc: &'static KernelDesc,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

impl GpuContext {
    /// Opens the first suitable adapter, software ones included (lavapipe/llvmpipe, SwiftShader,
    /// WARP): what `--backend gpu` and the parity tests use. Only the primary backends (Vulkan,
    /// Metal, DX12) are tried unless `WGPU_BACKEND` (e.g. `vulkan`, `gl`) names others, and
    /// `WGPU_ADAPTER_NAME` picks an adapter by a substring of its name; without them the default
    /// (high-performance) adapter is used. Fails with [`Error::Gpu`] when none exists.
    pub fn new() -> Result<GpuContext> {
        quiet_driver(|| pollster::block_on(Self::new_async(true)))
    }

    /// Like [`GpuContext::new`], but refuses (with [`Error::Gpu`], saying why) an adapter that
    /// is the CPU emulating a GPU — wgpu's `DeviceType::Cpu` — unless `WGPU_ADAPTER_NAME` asked
    /// for it by name: on such an adapter every stage is slower than the CPU path. What
    /// `--backend auto` opens.
    pub fn hardware() -> Result<GpuContext> {
        quiet_driver(|| pollster::block_on(Self::new_async(false)))
    }

    async fn new_async(software: bool) -> Result<GpuContext> {
        // The primary backends (Vulkan, Metal, DX12) unless `WGPU_BACKEND` names others: where
        // Mesa's EGL is installed (Blender pulls it in) wgpu also offers a GL llvmpipe adapter,
        // whose context lock deadlocks under concurrent devices and which no compute user wants.
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::PRIMARY;
        let instance = wgpu::Instance::new(desc.with_env());
        let adapter = wgpu::util::initialize_adapter_from_env_or_default(&instance, None)
            .await
            .map_err(|e| Error::gpu(format!("no GPU adapter available ({e})")))?;
        let named = std::env::var_os("WGPU_ADAPTER_NAME").is_some_and(|n| !n.is_empty());
        if !software && !named && adapter.get_info().device_type == wgpu::DeviceType::Cpu {
            return Err(Error::gpu(format!(
                "the only GPU adapter is {}, a software one (the CPU emulating a GPU, slower \
                 than the CPU path; --backend gpu uses it)",
                adapter.get_info().name
            )));
        }
        let info = adapter.get_info();
        let mut limits = adapter.limits();
        if let Some(cap) = std::env::var("AUTORIG_GPU_MAX_BINDING")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
        {
            // Diagnostics and tests: behave like a device with a smaller storage binding.
            limits.max_storage_buffer_binding_size = limits
                .max_storage_buffer_binding_size
                .min(cap.max(limits.min_storage_buffer_offset_alignment as u64));
        }
        // f64 shaders where the adapter has them (the device LOBPCG); `AUTORIG_GPU_NO_F64`
        // behaves like an adapter without (diagnostics and tests of the f32-only path).
        let features = adapter.features() & wgpu::Features::SHADER_F64;
        let features = if std::env::var_os("AUTORIG_GPU_NO_F64").is_some() {
            wgpu::Features::empty()
        } else {
            features
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("autorig"),
                required_features: features,
                required_limits: limits.clone(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|e| Error::gpu(format!("cannot open device on {}: {e}", info.name)))?;
        let health = Arc::new(Health::default());
        let h = health.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            h.uncaptured.lock().unwrap().push(e.to_string());
        }));
        let h = health.clone();
        device.set_device_lost_callback(move |reason, message| {
            *h.lost.lock().unwrap() = Some(format!("device lost ({reason:?}: {message})"));
        });
        if std::env::var("AUTORIG_GPU_FAULT").as_deref() == Ok("lost") {
            // Diagnostics and tests: a real device loss, as a driver reset would cause.
            device.destroy();
        }
        Ok(GpuContext {
            device,
            queue,
            info,
            limits,
            f64: features.contains(wgpu::Features::SHADER_F64),
            pipelines: Default::default(),
            health,
            counters: Counters::default(),
            stages: Default::default(),
            input: Default::default(),
            shared: Default::default(),
        })
    }

    /// The traffic counted so far ([`Traffic`]).
    pub fn traffic(&self) -> Traffic {
        let get = |c: &std::sync::atomic::AtomicU64| c.load(std::sync::atomic::Ordering::Relaxed);
        let c = &self.counters;
        Traffic {
            upload_bytes: get(&c.upload),
            download_bytes: get(&c.download),
            dispatches: get(&c.dispatches),
            bytes_moved: get(&c.moved),
        }
    }

    /// Adds a run of `stage` on `backend` to the stage log ([`GpuContext::take_stage_uses`]).
    pub fn record_stage(
        &self,
        stage: &str,
        backend: &'static str,
        traffic: Traffic,
        took: std::time::Duration,
    ) {
        let mut log = self.stages.lock().unwrap();
        match log
            .iter_mut()
            .find(|u| u.stage == stage && u.backend == backend)
        {
            Some(u) => {
                u.runs += 1;
                u.traffic += traffic;
                u.seconds += took.as_secs_f64();
            }
            None => log.push(StageUse {
                stage: stage.to_string(),
                backend,
                runs: 1,
                traffic,
                seconds: took.as_secs_f64(),
            }),
        }
    }

    /// Counts `bytes` of operator inputs ([`operator_bytes`]) for the run's report.
    pub fn add_input(&self, bytes: u64) {
        Counters::add(&self.input, bytes);
    }

    /// The operator input bytes counted since the last call.
    pub fn take_input(&self) -> u64 {
        self.input.swap(0, std::sync::atomic::Ordering::Relaxed)
    }

    /// The stages run since the last call, in the order they first ran.
    pub fn take_stage_uses(&self) -> Vec<StageUse> {
        std::mem::take(&mut *self.stages.lock().unwrap())
    }

    /// Writes `data` into `buffer` at `offset` through the queue (counted as an upload).
    pub fn write<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer, offset: u64, data: &[T]) {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        Counters::add(&self.counters.upload, bytes.len() as u64);
        self.queue.write_buffer(buffer, offset, bytes);
    }

    /// `--backend gpu`: GPU faults fail the run instead of falling back to the CPU.
    pub fn set_strict(&self, strict: bool) {
        self.health
            .strict
            .store(strict, std::sync::atomic::Ordering::Relaxed);
    }

    /// Whether no GPU fault has happened yet (after one, stages run on the CPU).
    pub fn healthy(&self) -> bool {
        !self
            .health
            .faulted
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Records a GPU fault in `stage`: returns `err` (named with the stage) when strict, else
    /// notes the fallback to the CPU, which the caller then takes.
    pub fn fall_back(&self, stage: &str, err: Error) -> Result<()> {
        use std::sync::atomic::Ordering::Relaxed;
        self.health.faulted.store(true, Relaxed);
        let why = match err {
            Error::Gpu(why) => why,
            e => e.to_string(),
        };
        if self.health.strict.load(Relaxed) {
            return Err(Error::Gpu(format!(
                "{stage}: {why} (--backend gpu: no fallback)"
            )));
        }
        self.health.notices.lock().unwrap().push(format!(
            "the GPU failed in {stage} ({why}); this and the later stages run on the CPU"
        ));
        Ok(())
    }

    /// Adds a notice for the caller to print (a GPU result not used, say), without a fault.
    pub fn notice(&self, text: String) {
        self.health.notices.lock().unwrap().push(text);
    }

    /// The notices of the fallbacks taken so far (each once).
    pub fn take_notices(&self) -> Vec<String> {
        std::mem::take(&mut *self.health.notices.lock().unwrap())
    }

    /// Fails with [`Error::Gpu`] when the device was lost or an error was raised outside an
    /// error scope since the last check.
    pub fn check(&self) -> Result<()> {
        if let Some(why) = self.health.lost.lock().unwrap().clone() {
            return Err(Error::gpu(why));
        }
        let errors = std::mem::take(&mut *self.health.uncaptured.lock().unwrap());
        match errors.first() {
            Some(e) => Err(Error::gpu(e)),
            None => Ok(()),
        }
    }

    /// `name (backend, device type)`, for notices and reports.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.info.name, self.info.backend, self.info.device_type
        )
    }

    /// The compiled kernel for `desc`, built on first use. Shader or layout errors are caught with
    /// an error scope and reported with the kernel's name.
    pub fn kernel(&self, desc: &'static KernelDesc) -> Result<Arc<Kernel>> {
        if let Some(k) = self.pipelines.lock().unwrap().get(desc.name) {
            return Ok(k.clone());
        }
        if desc.needs_f64() && !self.f64 {
            return Err(Error::gpu(format!(
                "kernel '{}' ({}) needs f64 shaders, which {} does not offer",
                desc.name, desc.path, self.info.name
            )));
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(desc.name),
                source: wgpu::ShaderSource::Wgsl(desc.source.into()),
            });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = desc
            .bindings
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupLayoutEntry {
                binding: i as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: match b.kind {
                        BindingKind::Uniform => wgpu::BufferBindingType::Uniform,
                        BindingKind::StorageRead => {
                            wgpu::BufferBindingType::Storage { read_only: true }
                        }
                        BindingKind::StorageReadWrite => {
                            wgpu::BufferBindingType::Storage { read_only: false }
                        }
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let layout = self
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(desc.name),
                entries: &entries,
            });
        let pipeline_layout = self
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(desc.name),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(desc.name),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(desc.name),
                compilation_options: Default::default(),
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::gpu(format!(
                "kernel '{}' ({}) failed to build: {e}",
                desc.name, desc.path
            )));
        }
        let k = Arc::new(Kernel {
            desc,
            pipeline,
            layout,
        });
        self.pipelines.lock().unwrap().insert(desc.name, k.clone());
        Ok(k)
    }

    /// Largest buffer this device binds as one storage binding, in bytes.
    pub fn max_binding_bytes(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    fn check_size(&self, label: &str, bytes: u64) -> Result<()> {
        if bytes > self.max_binding_bytes() {
            return Err(Error::gpu(format!(
                "buffer '{label}' needs {bytes} bytes, more than this adapter's {} byte storage binding limit",
                self.max_binding_bytes()
            )));
        }
        Ok(())
    }

    /// A storage buffer initialised from `data` (at least 4 bytes, so empty inputs still bind).
    ///
    /// Created empty and filled through the queue: wgpu's `create_buffer_init` maps the buffer at
    /// creation and panics when the device is lost or out of memory, where this reports it.
    pub fn storage_from<T: bytemuck::Pod>(&self, label: &str, data: &[T]) -> Result<wgpu::Buffer> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        self.check_size(label, bytes.len() as u64)?;
        self.filled(
            label,
            bytes,
            wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        )
    }

    /// A read-only storage buffer holding `data`, shared by content: a later call with the same
    /// bytes gets the same buffer without uploading them again (the eigensolver and the heat
    /// solve of one mesh both bind its L). The entries are kept, oldest dropped first, up to
    /// 256 MiB of host copies; the caller must not write to the buffer.
    pub fn storage_shared<T: bytemuck::Pod>(
        &self,
        label: &str,
        data: &[T],
    ) -> Result<Arc<wgpu::Buffer>> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let mut cache = self.shared.lock().unwrap();
        if let Some((_, b)) = cache.iter().find(|(k, _)| k.as_slice() == bytes) {
            return Ok(b.clone());
        }
        let b = Arc::new(self.storage_from(label, data)?);
        cache.push((bytes.to_vec(), b.clone()));
        while cache.len() > 1 && cache.iter().map(|(k, _)| k.len()).sum::<usize>() > SHARED_BYTES {
            cache.remove(0);
        }
        Ok(b)
    }

    /// Registers `buffer`, whose contents are `bytes` (read back from it), with
    /// [`GpuContext::storage_shared`]: a later call with the same bytes gets this buffer
    /// instead of uploading them (the GPS embedding the device eigensolver computed, which
    /// k-means binds). The caller must not write to the buffer afterwards.
    pub fn adopt_shared(&self, bytes: Vec<u8>, buffer: Arc<wgpu::Buffer>) {
        let mut cache = self.shared.lock().unwrap();
        if cache.iter().any(|(k, _)| *k == bytes) {
            return;
        }
        cache.push((bytes, buffer));
        while cache.len() > 1 && cache.iter().map(|(k, _)| k.len()).sum::<usize>() > SHARED_BYTES {
            cache.remove(0);
        }
    }

    fn filled(&self, label: &str, bytes: &[u8], usage: wgpu::BufferUsages) -> Result<wgpu::Buffer> {
        self.check()?;
        let size = (bytes.len() as u64).next_multiple_of(4).max(4);
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: usage | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        if !bytes.is_empty() {
            Counters::add(&self.counters.upload, bytes.len() as u64);
            let whole = bytes.len() / 4 * 4;
            self.queue.write_buffer(&buffer, 0, &bytes[..whole]);
            if whole < bytes.len() {
                let mut tail = [0u8; 4];
                tail[..bytes.len() - whole].copy_from_slice(&bytes[whole..]);
                self.queue.write_buffer(&buffer, whole as u64, &tail);
            }
        }
        Ok(buffer)
    }

    /// A zero-filled storage buffer of `len` elements of `T`.
    pub fn storage_zeroed<T: bytemuck::Pod>(
        &self,
        label: &str,
        len: usize,
    ) -> Result<wgpu::Buffer> {
        let bytes = (len * std::mem::size_of::<T>()).max(4) as u64;
        self.check_size(label, bytes)?;
        Ok(self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes.next_multiple_of(4),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        }))
    }

    /// A uniform buffer holding `params` (fails only when the device is lost).
    pub fn uniform<T: bytemuck::Pod>(&self, label: &str, params: &T) -> Result<wgpu::Buffer> {
        self.filled(
            label,
            bytemuck::bytes_of(params),
            wgpu::BufferUsages::UNIFORM,
        )
    }

    /// Records one dispatch of `kernel` over `invocations` threads with `buffers` bound in table
    /// order. Nothing runs until the encoder is submitted.
    pub fn dispatch(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        kernel: &Kernel,
        buffers: &[&wgpu::Buffer],
        invocations: usize,
    ) {
        let bound = self.bind(kernel, buffers);
        self.pass(encoder, kernel.desc.name, &[(kernel, &bound, invocations)]);
    }

    /// A bind group of `kernel` over `buffers` (binding order), to record many times with
    /// [`GpuContext::pass`].
    pub fn bind(&self, kernel: &Kernel, buffers: &[&wgpu::Buffer]) -> Bound {
        assert_eq!(
            buffers.len(),
            kernel.desc.bindings.len(),
            "kernel '{}' takes {} bindings",
            kernel.desc.name,
            kernel.desc.bindings.len()
        );
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(kernel.desc.name),
            layout: &kernel.layout,
            entries: &entries,
        });
        Bound {
            group,
            bytes: buffers.iter().map(|b| b.size()).sum(),
        }
    }

    /// Records the dispatches `(kernel, bind group, invocations)` in order in one compute pass
    /// (one pass per dispatch costs milliseconds each on lavapipe).
    pub fn pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        label: &str,
        work: &[(&Kernel, &Bound, usize)],
    ) {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(label),
            timestamp_writes: None,
        });
        for (kernel, bound, invocations) in work {
            let [x, y, z] = workgroups(*invocations, kernel.desc.workgroup_size);
            pass.set_pipeline(&kernel.pipeline);
            pass.set_bind_group(0, &bound.group, &[]);
            pass.dispatch_workgroups(x, y, z);
            Counters::add(&self.counters.dispatches, 1);
            Counters::add(&self.counters.moved, bound.bytes);
        }
    }

    /// A fresh command encoder.
    pub fn encoder(&self, label: &str) -> wgpu::CommandEncoder {
        self.device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) })
    }

    /// Submits `encoder` and blocks until the device has finished it (for timing).
    pub fn submit_wait(&self, encoder: wgpu::CommandEncoder) -> Result<()> {
        self.check()?;
        self.queue.submit([encoder.finish()]);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::gpu(format!("device poll failed: {e}")))?;
        self.check()
    }

    /// Submits `encoder`, then copies each buffer back and returns its first `len` elements.
    /// Validation and out-of-memory errors raised by the submitted work are reported as
    /// [`Error::Gpu`] naming `label`.
    pub fn submit_and_read<T: bytemuck::Pod>(
        &self,
        label: &str,
        mut encoder: wgpu::CommandEncoder,
        reads: &[(&wgpu::Buffer, usize)],
    ) -> Result<Vec<Vec<T>>> {
        self.check()?;
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let staging: Vec<(wgpu::Buffer, usize)> = reads
            .iter()
            .map(|(buf, len)| {
                let bytes = ((*len * std::mem::size_of::<T>()) as u64)
                    .next_multiple_of(4)
                    .max(4);
                let s = self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("readback"),
                    size: bytes,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                encoder.copy_buffer_to_buffer(buf, 0, &s, 0, bytes);
                Counters::add(&self.counters.download, bytes);
                (s, *len)
            })
            .collect();
        self.queue.submit([encoder.finish()]);
        for (s, _) in &staging {
            s.slice(..).map_async(wgpu::MapMode::Read, |_| {});
        }
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::gpu(format!("{label}: device poll failed: {e}")))?;
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::gpu(format!("{label}: {e}")));
        }
        if let Some(e) = pollster::block_on(oom.pop()) {
            return Err(Error::gpu(format!("{label}: {e}")));
        }
        self.check()?;
        let mut out = Vec::with_capacity(staging.len());
        for (s, len) in staging {
            let view = s
                .get_mapped_range(..)
                .map_err(|e| Error::gpu(format!("{label}: readback failed: {e}")))?;
            let all: &[T] = bytemuck::cast_slice(&view);
            out.push(all[..len].to_vec());
        }
        Ok(out)
    }
}

/// Workgroup counts covering `invocations` threads of `wg` each. Counts above the 65 535 limit
/// of one dimension spill into y; shaders recover the linear index as
/// `gid.x + gid.y * num_workgroups.x * wg`.
pub fn workgroups(invocations: usize, wg: u32) -> [u32; 3] {
    let groups = invocations.div_ceil(wg as usize).max(1);
    const MAX: usize = 65_535;
    if groups <= MAX {
        [groups as u32, 1, 1]
    } else {
        let y = groups.div_ceil(MAX);
        [groups.div_ceil(y) as u32, y as u32, 1]
    }
}

#[cfg(test)]
mod tests {
    use super::workgroups;

    #[test]
    fn workgroups_cover_every_invocation_within_the_per_dimension_limit() {
        for n in [
            0usize,
            1,
            63,
            64,
            65,
            65_535 * 64,
            65_535 * 64 + 1,
            10_000_000,
            100_000_000,
        ] {
            let [x, y, z] = workgroups(n, 64);
            assert!(x <= 65_535 && y <= 65_535 && z == 1, "n={n}");
            assert!(x as usize * y as usize * 64 >= n, "n={n} covered");
            // No whole row of workgroups is wasted.
            assert!(
                (x as usize * (y as usize - 1)) * 64 < n.max(1),
                "n={n} tight"
            );
        }
    }
}
