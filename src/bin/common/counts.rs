//! Bounds on the count flags (steps, iterations, samples, candidates): a value past its
//! bound is a usage error (exit 2) naming the flag, checked right after parsing, before a
//! count is added to or multiplied by another (`--steps 18446744073709551615` wrapped to
//! 99 steps in one tool and never ended in another). Each flag's `--help` says its bound.

use anyhow::Result;

/// The most steps (or iterations) a step-count flag takes: ten million, days of work.
pub const MAX_STEPS: usize = 10_000_000;
/// The most surface samples per side a sample-count flag takes.
pub const MAX_SAMPLES: usize = 10_000_000;
/// The most starting candidates a candidate-count flag takes.
pub const MAX_CANDIDATES: usize = 1_000;

/// Refuses the first `(flag, value, bound)` whose value is past its bound (values not
/// given pass).
pub fn check(counts: &[(&str, Option<usize>, usize)]) -> Result<()> {
    for &(flag, value, bound) in counts {
        if let Some(v) = value.filter(|&v| v > bound) {
            return super::usage(format!("{flag} takes at most {}, not {v}", with_commas(bound)));
        }
    }
    Ok(())
}

/// `10000000` as `10,000,000`.
pub fn with_commas(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The memory a run may still take, bytes: the smaller of what the system has available
/// (`MemAvailable` in /proc/meminfo) and what the address-space limit (`ulimit -v`) leaves
/// this process; `None` where /proc does not say.
pub fn available_memory() -> Option<f64> {
    let field = |text: &str, key: &str| -> Option<f64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        line[key.len()..].split_whitespace().next()?.parse::<f64>().ok()
    };
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let mut free = field(&meminfo, "MemAvailable:")? * 1024.0;
    if let Ok(limits) = std::fs::read_to_string("/proc/self/limits") {
        let soft = field(&limits, "Max address space");
        let used = std::fs::read_to_string("/proc/self/status").ok().and_then(|s| field(&s, "VmSize:"));
        if let (Some(limit), Some(used)) = (soft, used) {
            free = free.min((limit - used * 1024.0).max(0.0));
        }
    }
    Some(free)
}

/// Refuses (exit 2) `flag` with `value` when its work would need more memory than is
/// available ([`available_memory`]): `bytes_each` bytes for each of `units` (the value
/// itself, or what it makes: the faces of `--iterations`), described as `each` (e.g.
/// "256×256 pixels a view"). Unknown memory passes.
pub fn check_memory(flag: &str, value: usize, units: f64, bytes_each: f64, each: &str) -> Result<()> {
    let Some(free) = available_memory() else { return Ok(()) };
    let need = units * bytes_each;
    if need > free {
        let gb = |b: f64| {
            if b >= 1e10 {
                with_commas((b / 1e9).round() as usize)
            } else {
                format!("{:.1}", b / 1e9)
            }
        };
        return super::usage(format!(
            "{flag} {} needs about {} GB of memory ({each}); about {} GB is available: give fewer",
            with_commas(value),
            gb(need),
            gb(free)
        ));
    }
    Ok(())
}
