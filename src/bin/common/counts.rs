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
