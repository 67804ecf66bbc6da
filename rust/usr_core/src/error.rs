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
}
