//! Writing output files safely: to a temporary file in the target folder, then renamed over the
//! target, so a failed or killed run never leaves a partial file behind.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically: to a temporary file in the same folder (named
/// `.autorig-<pid>-<random>.tmp`, locked while it is written), fsync, rename. A process killed
/// before the rename leaves only its hidden temporary file, never a partial `path`; the next
/// write into that folder removes temporaries no live writer holds
/// ([`remove_stale_temporaries`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let fail = |e: std::io::Error| Error::Io {
        path: path.to_path_buf(),
        message: format!("cannot write: {e}"),
    };
    if path.is_dir() {
        return Err(Error::Io {
            path: path.to_path_buf(),
            message: "is a directory; name a file to write".into(),
        });
    }
    remove_stale_temporaries(dir);
    let prefix = format!("{TEMP_PREFIX}{}-", std::process::id());
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // Like any created file: 0666 less the umask (tempfile's default, 0600, would make every
    // output private to its owner).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(dir).map_err(fail)?;
    // Held until this process ends: a temporary whose lock can be taken belongs to no live
    // writer (see `remove_stale_temporaries`).
    #[cfg(unix)]
    {
        use std::os::fd::AsRawFd;
        // SAFETY: flock on a file descriptor we own; failure only weakens the cleanup.
        unsafe { libc::flock(tmp.as_file().as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    }
    tmp.write_all(bytes).map_err(fail)?;
    tmp.as_file().sync_all().map_err(fail)?;
    tmp.persist(path).map_err(|e| fail(e.error))?;
    Ok(())
}

const TEMP_PREFIX: &str = ".autorig-";

/// Removes `dir`'s `.autorig-<pid>-*.tmp` files that no live writer holds: each writer keeps an
/// exclusive `flock` on its temporary until it exits, and the kernel drops it when the process
/// dies (SIGKILL included), so a temporary whose lock can be taken is one a killed run left.
/// This holds across PID namespaces and whatever `/proc` shows; only this tool's naming pattern
/// is touched, and errors are ignored (another run may be removing the same file). Unix only.
pub fn remove_stale_temporaries(dir: &Path) {
    #[cfg(unix)]
    {
        use std::os::fd::AsRawFd;
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let name = e.file_name();
            let Some(name) = name.to_str() else { continue };
            if !(name.starts_with(TEMP_PREFIX) && name.ends_with(".tmp")) {
                continue;
            }
            let Ok(f) = std::fs::OpenOptions::new().read(true).open(e.path()) else {
                continue;
            };
            // SAFETY: flock on a descriptor we own, closed when `f` drops.
            let free = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0;
            if free {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    #[cfg(not(unix))]
    let _ = dir;
}

/// Encodes a triangle mesh as binary little-endian PLY (float x y z; uchar/uint index lists).
pub fn ply_bytes(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by autorig\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        positions.len(),
        triangles.len()
    )
    .into_bytes();
    b.reserve(12 * positions.len() + 13 * triangles.len());
    for p in positions {
        for c in p {
            b.extend(c.to_le_bytes());
        }
    }
    for t in triangles {
        b.push(3);
        for i in t {
            b.extend(i.to_le_bytes());
        }
    }
    b
}

/// Element types the `.npy` encoder writes.
pub trait NpyElement: bytemuck::Pod {
    /// numpy's `descr` string.
    const DESCR: &'static str;
}
impl NpyElement for f32 {
    const DESCR: &'static str = "<f4";
}
impl NpyElement for f64 {
    const DESCR: &'static str = "<f8";
}
impl NpyElement for u32 {
    const DESCR: &'static str = "<u4";
}

/// Encodes `data` (row-major, of `shape`) as a numpy `.npy` file (format 1.0).
pub fn npy_bytes<T: NpyElement>(shape: &[usize], data: &[T]) -> Vec<u8> {
    assert_eq!(
        shape.iter().product::<usize>(),
        data.len(),
        "shape matches data"
    );
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_txt = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape_txt}, }}",
        T::DESCR
    );
    // Magic (6) + version (2) + length (2) + header, padded with spaces to 64 bytes, ending in \n.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut b = Vec::with_capacity(10 + header.len() + std::mem::size_of_val(data));
    b.extend_from_slice(b"\x93NUMPY\x01\x00");
    b.extend_from_slice(&(header.len() as u16).to_le_bytes());
    b.extend_from_slice(header.as_bytes());
    b.extend_from_slice(bytemuck::cast_slice(data));
    b
}
