//! Argument parsers shared by the commands.

/// `--proxy N`: 0 is off; otherwise at least [`autorig::mesh::proxy::MIN_VERTICES`].
pub fn proxy_params(n: usize) -> autorig::Result<Option<autorig::mesh::proxy::ProxyParams>> {
    use autorig::mesh::proxy::{ProxyParams, MIN_VERTICES};
    if n == 0 {
        return Ok(None);
    }
    if n < MIN_VERTICES {
        return Err(autorig::Error::argument(format!(
            "--proxy {n}: a proxy needs at least {MIN_VERTICES} vertices to carry the limbs \
             (0 rigs every vertex)"
        )));
    }
    Ok(Some(ProxyParams::with_vertices(n)))
}

/// Parses `A..B`.
pub fn parse_range(s: &str) -> std::result::Result<(usize, usize), String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("'{s}' is not a range like 100..400"))?;
    let a: usize = a.trim().parse().map_err(|_| format!("'{s}': bad start"))?;
    let b: usize = b.trim().parse().map_err(|_| format!("'{s}': bad end"))?;
    if b <= a {
        return Err(format!("'{s}': the end must be after the start"));
    }
    Ok((a, b))
}

/// Parses `1000`, `100k`, `1m`, `2.5m`.
pub fn parse_count(s: &str) -> std::result::Result<usize, String> {
    let t = s.trim().to_ascii_lowercase();
    let (num, mul) = match t.chars().last() {
        Some('k') => (&t[..t.len() - 1], 1e3),
        Some('m') => (&t[..t.len() - 1], 1e6),
        _ => (&t[..], 1.0),
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("'{s}' is not a count like 1000, 100k or 1m"))?;
    if !(v.is_finite() && v >= 3.0 / mul && v * mul <= autorig::mesh::MAX_ELEMENTS as f64) {
        return Err(format!("'{s}' is out of range"));
    }
    Ok((v * mul).round() as usize)
}
