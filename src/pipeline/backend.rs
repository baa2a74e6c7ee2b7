//! The backend choice: a hardware GPU adapter, the CPU path, or a software adapter when asked.

use crate::error::{Error, Result};
use crate::gpu::GpuContext;

/// Which backend the user asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// A hardware GPU adapter if there is one, else the CPU path, with a notice saying which
    /// and why. A software adapter (llvmpipe/lavapipe, SwiftShader, WARP: the CPU emulating a
    /// GPU) is not used unless `WGPU_ADAPTER_NAME` names it.
    #[default]
    Auto,
    /// The CPU path (faer / rayon).
    Cpu,
    /// The GPU, software adapters included; fail if there is no adapter.
    Gpu,
    /// Both, one after the other (`autorig bench` only; other commands refuse it).
    Both,
}

/// The backend actually used, with the notice to print when `auto` fell back.
pub struct Backend {
    /// The GPU context, when running on the GPU.
    pub gpu: Option<GpuContext>,
    /// A one-line notice for the user (e.g. why the CPU path is used).
    pub notice: Option<String>,
}

impl Backend {
    /// The CPU path, with no notice: what a library caller without a GPU passes.
    pub fn cpu() -> Backend {
        Backend {
            gpu: None,
            notice: None,
        }
    }
}

/// Resolves a [`BackendChoice`]: `gpu` fails without an adapter, `auto` uses a hardware adapter
/// or the CPU.
pub fn select_backend(choice: BackendChoice) -> Result<Backend> {
    match choice {
        BackendChoice::Cpu => Ok(Backend::cpu()),
        BackendChoice::Gpu => {
            let g = GpuContext::new()?;
            g.set_strict(true);
            Ok(Backend {
                gpu: Some(g),
                notice: None,
            })
        }
        BackendChoice::Both => Err(Error::numerical(
            "--backend both is only for `autorig bench`; choose auto, cpu or gpu",
        )),
        BackendChoice::Auto if !hardware_gpu_possible() => Ok(Backend {
            gpu: None,
            notice: Some(
                "no hardware GPU on this machine (no /dev/dri, /dev/nvidia* or /dev/dxg device): \
                 using the CPU path (--backend gpu tries a software adapter such as llvmpipe)"
                    .into(),
            ),
        }),
        BackendChoice::Auto => match GpuContext::hardware() {
            Ok(g) => {
                let notice = Some(format!("using the GPU adapter {}", g.describe()));
                Ok(Backend {
                    gpu: Some(g),
                    notice,
                })
            }
            Err(Error::Gpu(why)) => Ok(Backend {
                gpu: None,
                notice: Some(format!("{why}: using the CPU path")),
            }),
            Err(e) => Err(e),
        },
    }
}

/// Whether a hardware adapter can exist here. On Linux a GPU driver needs a device node (DRM
/// render nodes, NVIDIA's, WSL's `/dev/dxg`); without one only software adapters remain, and
/// finding that out through a Vulkan or GL instance costs a few tenths of a second (the
/// drivers load LLVM) — more than rigging a small mesh. `WGPU_ADAPTER_NAME` always asks the
/// instance. Elsewhere the instance is asked.
fn hardware_gpu_possible() -> bool {
    if std::env::var_os("WGPU_ADAPTER_NAME").is_some_and(|n| !n.is_empty()) {
        return true;
    }
    if cfg!(target_os = "linux") {
        let dev = std::path::Path::new("/dev");
        let nvidia = std::fs::read_dir(dev).is_ok_and(|entries| {
            entries
                .flatten()
                .any(|e| e.file_name().to_string_lossy().starts_with("nvidia"))
        });
        return dev.join("dri").exists() || dev.join("dxg").exists() || nvidia;
    }
    true
}
