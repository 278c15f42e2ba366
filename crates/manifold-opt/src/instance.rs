//! Unimodular quadratic program instances in the JSON format of the crate's reference data
//! (`tests/data/`, described in its PROVENANCE.md): `R` as `N × N` nested `[re, im]` pairs,
//! row-major; `a0` as `N` pairs; `starts_phases` as `K × N` phases; parsed without a JSON
//! dependency.

use faer::{Mat, c64};

/// One instance: `maximise Re(aᴴRa)` subject to `|a_n| = 1`.
#[derive(Debug, Clone)]
pub struct UqpInstance {
    /// The Hermitian matrix.
    pub r: Mat<c64>,
    /// The stored start (bit-exact).
    pub a0: Vec<c64>,
    /// Multi-start phases, one row per start.
    pub starts_phases: Vec<Vec<f64>>,
}

/// A minimal JSON value reader for numbers and nested arrays under named keys.
fn find_key<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!("\"{key}\"");
    let i = text.find(&pat)? + pat.len();
    let rest = text[i..].trim_start().strip_prefix(':')?.trim_start();
    // Return the balanced value starting at rest.
    let bytes = rest.as_bytes();
    if bytes.first() != Some(&b'[') {
        let end = rest.find([',', '}']).unwrap_or(rest.len());
        return Some(&rest[..end]);
    }
    let mut depth = 0usize;
    for (j, &b) in bytes.iter().enumerate() {
        match b {
            b'[' => depth += 1,
            b']' => {
                depth -= 1;
                if depth == 0 {
                    return Some(&rest[..=j]);
                }
            }
            _ => {}
        }
    }
    None
}

/// Parses a nested array of numbers into a flat vector and its shape (innermost last).
fn parse_numbers(v: &str) -> Result<(Vec<f64>, Vec<usize>), String> {
    let mut nums = Vec::new();
    let mut depth = 0usize;
    let mut counts: Vec<usize> = Vec::new();
    let mut shape: Vec<usize> = Vec::new();
    let mut tok = String::new();
    let flush = |tok: &mut String, nums: &mut Vec<f64>, counts: &mut Vec<usize>| -> Result<(), String> {
        if !tok.trim().is_empty() {
            nums.push(tok.trim().parse::<f64>().map_err(|e| format!("bad number {tok:?}: {e}"))?);
            if let Some(c) = counts.last_mut() {
                *c += 1;
            }
        }
        tok.clear();
        Ok(())
    };
    for ch in v.chars() {
        match ch {
            '[' => {
                if let Some(c) = counts.last_mut() {
                    *c += 1;
                }
                depth += 1;
                counts.push(0);
                if shape.len() < depth {
                    shape.push(0);
                }
            }
            ']' => {
                flush(&mut tok, &mut nums, &mut counts)?;
                let c = counts.pop().ok_or("unbalanced ]")?;
                shape[depth - 1] = shape[depth - 1].max(c);
                depth -= 1;
            }
            ',' => flush(&mut tok, &mut nums, &mut counts)?,
            c if c.is_whitespace() => {}
            c => tok.push(c),
        }
    }
    Ok((nums, shape))
}

impl UqpInstance {
    /// Parses the instance JSON text.
    pub fn from_json(text: &str) -> Result<Self, String> {
        let (r, rs) = parse_numbers(find_key(text, "R").ok_or("no key R")?)?;
        if rs.len() != 3 || rs[2] != 2 || rs[0] != rs[1] || r.len() != rs[0] * rs[1] * 2 {
            return Err(format!("R has shape {rs:?}, expected [N, N, 2]"));
        }
        let n = rs[0];
        let (a, as_) = parse_numbers(find_key(text, "a0").ok_or("no key a0")?)?;
        if as_ != vec![n, 2] || a.len() != 2 * n {
            return Err(format!("a0 has shape {as_:?}, expected [{n}, 2]"));
        }
        let starts_phases = match find_key(text, "starts_phases") {
            Some(v) => {
                let (s, ss) = parse_numbers(v)?;
                if ss.len() != 2 || ss[1] != n || s.len() != ss[0] * n {
                    return Err(format!("starts_phases has shape {ss:?}, expected [K, {n}]"));
                }
                s.chunks(n).map(<[f64]>::to_vec).collect()
            }
            None => Vec::new(),
        };
        Ok(Self {
            r: Mat::from_fn(n, n, |i, j| c64::new(r[2 * (i * n + j)], r[2 * (i * n + j) + 1])),
            a0: (0..n).map(|i| c64::new(a[2 * i], a[2 * i + 1])).collect(),
            starts_phases,
        })
    }

    /// Reads an instance file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, String> {
        Self::from_json(&std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?)
    }

    /// `N`.
    pub fn dim(&self) -> usize {
        self.a0.len()
    }
}
