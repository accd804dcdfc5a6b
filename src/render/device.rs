//! Adapter and device setup: any wgpu backend (Vulkan preferred, GL allowed; Metal and DX12 where
//! the platform has them), chosen by [`Backend`].

use std::sync::{Arc, Mutex, PoisonError};

use super::{FacePipeline, RenderError};

/// Which renderer to use (`--backend auto|gpu|cpu`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Backend {
    /// The GPU if an adapter exists, else the CPU reference renderer (with a warning).
    #[default]
    Auto,
    /// The GPU; no adapter is an error.
    Gpu,
    /// The CPU reference renderer (render::cpu), no wgpu at all.
    Cpu,
}

impl Backend {
    /// Every backend, in the order of the docs.
    pub const ALL: [Backend; 3] = [Backend::Auto, Backend::Gpu, Backend::Cpu];

    /// The name on the command line (`--backend auto|gpu|cpu`).
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Gpu => "gpu",
            Backend::Cpu => "cpu",
        }
    }
}

/// Environment variable that makes GPU tests fail, instead of skip, when no adapter exists (CI sets
/// it to `1`).
pub const REQUIRE_GPU_ENV: &str = "FACEFUSE_REQUIRE_GPU";

/// Environment variable that caps the texture side, in pixels, that the device is opened with:
/// a GPU with smaller textures than this one's, to see what `--backend auto` does with a photo
/// larger than a GPU takes (it renders that photo on the CPU).
pub const MAX_TEXTURE_ENV: &str = "FACEFUSE_GPU_MAX_TEXTURE";

/// A wgpu device and queue, and what they run on.
///
/// `wgpu::Device` and `wgpu::Queue` are reference-counted handles, so a context is cheap to clone
/// and may be shared by several renderers; its clones share its face pipelines too.
#[derive(Clone, Debug)]
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter the device was created from.
    pub info: wgpu::AdapterInfo,
    /// The face pipelines built on this device so far, one per colour-target format
    /// ([`GpuContext::face_pipeline`]). Behind a lock because the viewer's export renders on
    /// a thread of its own with a clone of the window's context.
    face_pipelines: Arc<Mutex<Vec<FacePipeline>>>,
}

impl GpuContext {
    /// Opens the default adapter (high performance preferred) of any enabled backend, honouring
    /// wgpu's `WGPU_BACKEND`, `WGPU_ADAPTER_NAME` and related environment variables, and logs it.
    /// Blocks (pollster) until the device is ready.
    pub fn new() -> Result<GpuContext, RenderError> {
        pollster::block_on(GpuContext::new_async())
    }

    /// [`GpuContext::new`], without blocking.
    pub async fn new_async() -> Result<GpuContext, RenderError> {
        // `WGPU_BACKEND` names the backends outright. Otherwise the native APIs first (Vulkan
        // covers lavapipe and every desktop GPU on Linux; Metal and DX12 elsewhere), and GL only
        // where they give no adapter, so that a machine with both runs what CI tests (Vulkan)
        // and GL/EGL is not probed needlessly. No browser WebGPU: this is a native tool.
        let tries = match wgpu::Backends::from_env() {
            Some(backends) => vec![backends],
            None => vec![
                wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12,
                wgpu::Backends::GL,
            ],
        };
        let mut reasons = Vec::new();
        for backends in tries {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
            desc.backends = backends;
            let instance = wgpu::Instance::new(desc);
            let options = wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::from_env()
                    .unwrap_or(wgpu::PowerPreference::HighPerformance),
                ..Default::default()
            };
            // `WGPU_ADAPTER_NAME` as wgpu reads it (a case-insensitive part of the name), but a
            // name that matches nothing is this error, not wgpu's panic.
            let adapter = match std::env::var("WGPU_ADAPTER_NAME") {
                Ok(wanted) => {
                    let adapters = instance.enumerate_adapters(backends).await;
                    let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                    let wanted_lower = wanted.to_lowercase();
                    match adapters
                        .into_iter()
                        .find(|a| a.get_info().name.to_lowercase().contains(&wanted_lower))
                    {
                        Some(adapter) => Ok(adapter),
                        None => {
                            reasons.push(format!(
                                "{backends:?}: WGPU_ADAPTER_NAME={wanted} matches none of the \
                                 adapters [{}]",
                                names.join(", ")
                            ));
                            continue;
                        }
                    }
                }
                Err(_) => instance.request_adapter(&options).await,
            };
            match adapter {
                Ok(adapter) => return GpuContext::from_adapter(&adapter).await,
                Err(e) => reasons.push(format!("{backends:?}: {e}")),
            }
        }
        Err(RenderError::NoAdapter { reason: reasons.join("; ") })
    }

    /// Creates the device on a given adapter.
    pub async fn from_adapter(adapter: &wgpu::Adapter) -> Result<GpuContext, RenderError> {
        let info = adapter.get_info();
        // Downlevel defaults run on GL ES 3 and every Vulkan driver; take the adapter's own
        // texture size limits so that large photos fit.
        let mut limits = wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits());
        if let Some(cap) = std::env::var(MAX_TEXTURE_ENV).ok().and_then(|v| v.parse::<u32>().ok()) {
            limits.max_texture_dimension_2d = limits.max_texture_dimension_2d.min(cap.max(1));
        }
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("facefuse device"),
                required_limits: limits,
                ..Default::default()
            })
            .await?;
        log::info!(
            "GPU adapter: {} ({:?}, {:?}, driver {} {})",
            info.name,
            info.backend,
            info.device_type,
            info.driver,
            info.driver_info
        );
        Ok(GpuContext::from_device(device, queue, info))
    }

    /// Wraps a device made elsewhere (the viewer's, from eframe).
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, info: wgpu::AdapterInfo) -> Self {
        GpuContext { device, queue, info, face_pipelines: Arc::default() }
    }

    /// The face pipeline of this device for colour targets of `format`, built on first use and
    /// shared from then on by every face drawn here in that format: compiling face.wgsl and its
    /// pipelines once, not once per plan.
    pub fn face_pipeline(&self, format: wgpu::TextureFormat) -> Result<FacePipeline, RenderError> {
        // A panic elsewhere while the list was held leaves it whole (an entry is pushed only
        // once it is built), so a poisoned lock is used as it is.
        let mut pipelines = self.face_pipelines.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(pipeline) = pipelines.iter().find(|p| p.format() == format) {
            return Ok(pipeline.clone());
        }
        let pipeline = FacePipeline::new(&self.device, format)?;
        pipelines.push(pipeline.clone());
        Ok(pipeline)
    }

    /// How many face pipelines this device has built: one per colour format drawn in, however
    /// many faces are drawn ([`GpuContext::face_pipeline`]).
    pub fn face_pipelines(&self) -> usize {
        self.face_pipelines.lock().unwrap_or_else(PoisonError::into_inner).len()
    }

    /// The context a [`Backend`] asks for: `Ok(None)` means "use the CPU reference renderer" —
    /// chosen ([`Backend::Cpu`]) or fallen back to ([`Backend::Auto`] without an adapter, with a
    /// warning). [`Backend::Gpu`] without an adapter is an error.
    pub fn for_backend(backend: Backend) -> Result<Option<GpuContext>, RenderError> {
        match backend {
            Backend::Cpu => Ok(None),
            Backend::Gpu => GpuContext::new().map(Some),
            Backend::Auto => match GpuContext::new() {
                Ok(ctx) => Ok(Some(ctx)),
                Err(e) => {
                    log::warn!("{e}; rendering with the CPU reference renderer instead");
                    Ok(None)
                }
            },
        }
    }
}

/// A GPU context for a test, or `None` (with a loud message on stderr) when this machine has no
/// adapter — unless [`REQUIRE_GPU_ENV`] is `1`, where no adapter panics, failing the test.
///
/// A skipped test still passes in libtest's count, so the message bypasses libtest's capture
/// (it writes to the stderr handle, not through `eprintln!`): the README's test command shows,
/// in its normal output, every GPU test that did not run and how to install the driver.
///
/// # Panics
///
/// With `FACEFUSE_REQUIRE_GPU=1` and no usable adapter.
pub fn context_for_tests() -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(ctx) => Some(ctx),
        Err(e) => {
            let required = std::env::var(REQUIRE_GPU_ENV).is_ok_and(|v| v == "1");
            if required {
                panic!("{REQUIRE_GPU_ENV}=1 but {e}");
            }
            announce_skip(&e);
            None
        }
    }
}

/// Tells the terminal that the calling test (the thread's name is the test's) did not run for
/// want of an adapter: one line per test, and the driver's install line once per test binary.
fn announce_skip(error: &RenderError) {
    use std::io::Write as _;
    static HINT: std::sync::Once = std::sync::Once::new();
    let test = std::thread::current().name().unwrap_or("a GPU test").to_string();
    let mut err = std::io::stderr().lock();
    HINT.call_once(|| {
        let _ = writeln!(
            err,
            "\n*** GPU tests SKIPPED (not run, though libtest counts them as ok): {error}.\n\
             *** Install the CPU Vulkan driver to run them: sudo apt-get install mesa-vulkan-drivers\n\
             *** ({REQUIRE_GPU_ENV}=1 makes a missing adapter a failure, as in CI.)"
        );
    });
    let _ = writeln!(err, "*** skipped, no GPU adapter: {test}");
}
