//! Parsers for the numbers the commands take, with messages that say what is wanted (clap's own
//! range messages print the whole range of the type, and a negative number reads as a flag).

/// A whole number of at least `min`, named `what` in messages ("ticks", "runs").
fn at_least<T: std::str::FromStr + PartialOrd + std::fmt::Display + Copy>(
    s: &str,
    min: T,
    what: &str,
) -> Result<T, String> {
    let s = s.trim();
    if s.starts_with('-') {
        return Err(format!("`{s}` is negative: give a whole number of {what}, at least {min}"));
    }
    match s.parse::<T>() {
        Ok(v) if v >= min => Ok(v),
        Ok(v) => Err(format!("{v} {what} is too few: at least {min}")),
        Err(_) => Err(format!("`{s}` is not a whole number of {what}")),
    }
}

/// A run length: at least one tick.
pub fn ticks(s: &str) -> Result<u64, String> {
    at_least(s, 1u64, "ticks")
}

/// A soak run's length: at least ten ticks, so that its kills land inside it.
pub fn soak_ticks(s: &str) -> Result<u64, String> {
    at_least(s, 10u64, "ticks")
}

/// A number of runs: at least one.
pub fn runs(s: &str) -> Result<u32, String> {
    at_least(s, 1u32, "runs")
}

/// Threads of an in-process run: at least one, at most the crew's limit.
pub fn threads(s: &str) -> Result<usize, String> {
    let n = at_least(s, 1usize, "threads")?;
    let max = chapar_core::crew::MAX_THREADS;
    if n > max {
        return Err(format!("{n} threads is too many: at most {max}"));
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_refused_with_what_is_wanted() {
        assert_eq!(ticks("250"), Ok(250));
        assert_eq!(ticks("-5").err().as_deref(), Some("`-5` is negative: give a whole number of ticks, at least 1"));
        assert_eq!(ticks("0").err().as_deref(), Some("0 ticks is too few: at least 1"));
        assert_eq!(ticks("ten").err().as_deref(), Some("`ten` is not a whole number of ticks"));
        assert_eq!(soak_ticks("9").err().as_deref(), Some("9 ticks is too few: at least 10"));
        assert_eq!(runs("0").err().as_deref(), Some("0 runs is too few: at least 1"));
        assert_eq!(runs("3"), Ok(3));
        assert_eq!(threads("2"), Ok(2));
        assert_eq!(threads("0").err().as_deref(), Some("0 threads is too few: at least 1"));
        assert_eq!(threads("17").err().as_deref(), Some("17 threads is too many: at most 16"));
    }
}
