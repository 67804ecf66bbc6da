//! The crate's one error type. The binding converts it to Python's `ValueError`.

/// Every fallible operation of the core returns this.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// A configuration value is missing, of the wrong kind, or outside its allowed range.
    /// `field` is the dotted path of the key, e.g. `"controller.q_2"`.
    #[error("{field}: {message}")]
    Config { field: String, message: String },
    /// A configuration value has the wrong type (a string where a number belongs, ...).
    /// The binding raises `TypeError` for it.
    #[error("{field}: {message}")]
    Type { field: String, message: String },
    /// A runtime argument (parameter name, array length, robot index) is invalid.
    #[error("{0}")]
    Invalid(String),
}

/// Shorthand for `std::result::Result<T, Error>`.
pub type Result<T> = std::result::Result<T, Error>;

/// Build an [`Error::Config`] for `field`.
pub fn config_err(field: impl Into<String>, message: impl Into<String>) -> Error {
    Error::Config {
        field: field.into(),
        message: message.into(),
    }
}

/// Check that `value` is finite and lies in `[lo, hi]`; the error names `field` and the range.
pub fn check_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(config_err(
            field,
            format!("must be a finite number in [{lo}, {hi}], got {value}"),
        ))
    }
}

/// Check that `value` is finite and strictly positive.
pub fn check_positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(config_err(
            field,
            format!("must be a finite number > 0, got {value}"),
        ))
    }
}

/// Check that `value` is finite and not negative.
pub fn check_nonneg(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(config_err(
            field,
            format!("must be a finite number >= 0, got {value}"),
        ))
    }
}

/// An allowed range of a real parameter: `[lo, hi]`, `(lo, hi]`, `> lo` or `>= lo` (an infinite
/// `hi` is never reached). Validation of a value ([`Range::check`]) also requires it finite. The
/// sections' `validate` functions and the run-time parameter table
/// ([`crate::sim::params`]) use the same constants, so the table states what validation accepts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower end.
    pub lo: f64,
    /// Upper end (`f64::INFINITY` for none).
    pub hi: f64,
    /// Whether `lo` itself is excluded.
    pub lo_open: bool,
    /// Whether `hi` itself is excluded (always for an infinite `hi`).
    pub hi_open: bool,
}

impl Range {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Range {
        Range {
            lo,
            hi,
            lo_open: false,
            hi_open: false,
        }
    }

    /// `(lo, hi]`.
    pub const fn open_closed(lo: f64, hi: f64) -> Range {
        Range {
            lo,
            hi,
            lo_open: true,
            hi_open: false,
        }
    }

    /// `> 0`.
    pub const POSITIVE: Range = Range {
        lo: 0.0,
        hi: f64::INFINITY,
        lo_open: true,
        hi_open: true,
    };

    /// `>= 0`.
    pub const NON_NEGATIVE: Range = Range {
        lo: 0.0,
        hi: f64::INFINITY,
        lo_open: false,
        hi_open: true,
    };

    /// Whether `value` is finite and inside the range.
    #[inline]
    pub fn contains(&self, value: f64) -> bool {
        value.is_finite()
            && (if self.lo_open {
                value > self.lo
            } else {
                value >= self.lo
            })
            && (if self.hi_open {
                value < self.hi
            } else {
                value <= self.hi
            })
    }

    /// Check `value` against the range; the error names `field` and the range in the words of
    /// [`check_range`], [`check_positive`] and [`check_nonneg`] (`must be a finite number in
    /// [0, 0.5], got 0.7`, `must be a finite number > 0, got 0`).
    #[inline]
    pub fn check(&self, field: &str, value: f64) -> Result<()> {
        if self.contains(value) {
            Ok(())
        } else {
            Err(config_err(
                field,
                format!("must be a finite number {}, got {value}", self.phrase()),
            ))
        }
    }

    /// The range in words as the error messages use it: `in [0, 0.5]`, `> 0`.
    pub fn phrase(&self) -> String {
        if self.hi.is_infinite() {
            self.to_string()
        } else {
            format!("in {self}")
        }
    }
}

/// `[0, 0.5]`, `(0, 20]`, `> 0`, `>= 0`.
impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.hi.is_infinite() {
            let op = if self.lo_open { ">" } else { ">=" };
            write!(f, "{op} {}", self.lo)
        } else {
            let (l, r) = (
                if self.lo_open { '(' } else { '[' },
                if self.hi_open { ')' } else { ']' },
            );
            write!(f, "{l}{}, {}{r}", self.lo, self.hi)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_errors_name_field_and_range() {
        let e = check_range("gait.alpha", 2.0, 0.0, 0.5).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("gait.alpha:"), "{msg}");
        assert!(msg.contains("[0, 0.5]"), "{msg}");
        assert!(check_range("x", f64::NAN, 0.0, 1.0).is_err());
        assert!(check_positive("x", 0.0).is_err());
        assert!(check_nonneg("x", 0.0).is_ok());
    }

    #[test]
    fn range_messages_are_those_of_the_check_functions() {
        let cases: [(Range, f64); 8] = [
            (Range::closed(0.0, 0.5), 0.7),
            (Range::closed(-2.0, 2.0), f64::NAN),
            (Range::POSITIVE, 0.0),
            (Range::POSITIVE, f64::INFINITY),
            (Range::NON_NEGATIVE, -1e-9),
            (Range::open_closed(0.0, 20.0), 0.0),
            (Range::open_closed(0.0, 20.0), 20.5),
            (Range::closed(1e-3, 100.0), 1e-4),
        ];
        for (r, v) in cases {
            let got = r.check("s.k", v).unwrap_err().to_string();
            let want = if r == Range::POSITIVE {
                check_positive("s.k", v).unwrap_err().to_string()
            } else if r == Range::NON_NEGATIVE {
                check_nonneg("s.k", v).unwrap_err().to_string()
            } else if r.lo_open {
                format!(
                    "s.k: must be a finite number in ({}, {}], got {v}",
                    r.lo, r.hi
                )
            } else {
                check_range("s.k", v, r.lo, r.hi).unwrap_err().to_string()
            };
            assert_eq!(got, want);
        }
        assert_eq!(Range::closed(0.0, 0.5).to_string(), "[0, 0.5]");
        assert_eq!(Range::open_closed(0.0, 20.0).to_string(), "(0, 20]");
        assert_eq!(Range::POSITIVE.to_string(), "> 0");
        assert_eq!(Range::NON_NEGATIVE.to_string(), ">= 0");
    }

    proptest::proptest! {
        #[test]
        fn range_contains_agrees_with_the_check_functions(v in proptest::num::f64::ANY) {
            let r = Range::closed(-0.9, 0.9);
            proptest::prop_assert_eq!(r.contains(v), check_range("x", v, -0.9, 0.9).is_ok());
            proptest::prop_assert_eq!(Range::POSITIVE.contains(v), check_positive("x", v).is_ok());
            proptest::prop_assert_eq!(Range::NON_NEGATIVE.contains(v), check_nonneg("x", v).is_ok());
            proptest::prop_assert_eq!(r.check("x", v).is_ok(), r.contains(v));
        }
    }
}
