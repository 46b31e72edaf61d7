//! Checks of command-line numbers that clap's types let through (0 counts, NaN, negative or
//! endless seconds): each error names the flag and the range, before any work.

use anyhow::{anyhow, Result};

/// A count a command needs at least one of (`--repeats`, `--workers`, …).
pub fn at_least_one(flag: &str, n: usize) -> Result<()> {
    if n == 0 {
        Err(anyhow!("{flag} 0: must be at least 1"))
    } else {
        Ok(())
    }
}

/// A duration in seconds in (0, `max`]: `f64` parses "nan", "inf" and (with
/// `allow_negative_numbers`) "-5", none of which is a time to wait or to walk.
pub fn seconds_up_to(flag: &str, s: f64, max: f64) -> Result<f64> {
    if s.is_finite() && s > 0.0 && s <= max {
        Ok(s)
    } else {
        Err(anyhow!("{flag} {s}: must be a number of seconds in (0, {max}]"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_errors_name_the_flag_and_the_range() {
        assert_eq!(at_least_one("--repeats", 0).unwrap_err().to_string(), "--repeats 0: must be at least 1");
        assert!(at_least_one("--repeats", 1).is_ok());
        assert_eq!(seconds_up_to("--timeout", 60.0, 60.0).unwrap(), 60.0);
        assert_eq!(seconds_up_to("--timeout", 0.1, 60.0).unwrap(), 0.1);
        for bad in [0.0, -1.0, 60.5, f64::NAN, f64::INFINITY] {
            let e = seconds_up_to("--timeout", bad, 60.0).unwrap_err().to_string();
            assert_eq!(e, format!("--timeout {bad}: must be a number of seconds in (0, 60]"));
        }
    }
}
