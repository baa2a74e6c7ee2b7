//! Orders the stages and owns the GPU context: backend choice, with the CPU fallback.

use crate::error::{Error, Result};
use crate::gpu::GpuContext;

/// Which backend the user asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// The GPU if an adapter exists, else the CPU with a notice.
    #[default]
    Auto,
    /// The CPU path (faer / rayon).
    Cpu,
    /// The GPU; fail if there is no adapter.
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

/// Resolves a [`BackendChoice`]: `gpu` fails without an adapter, `auto` falls back to the CPU.
pub fn select_backend(choice: BackendChoice) -> Result<Backend> {
    match choice {
        BackendChoice::Cpu => Ok(Backend {
            gpu: None,
            notice: None,
        }),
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
        BackendChoice::Auto => match GpuContext::new() {
            Ok(g) => Ok(Backend {
                gpu: Some(g),
                notice: None,
            }),
            Err(Error::Gpu(why)) => Ok(Backend {
                gpu: None,
                notice: Some(format!("{why}: using the CPU path")),
            }),
            Err(e) => Err(e),
        },
    }
}
