//! Errors of the contact-law crate.

use thiserror::Error;

/// A contact-law parameter out of range, or a damping that cannot be found.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ContactError {
    /// A parameter is outside its allowed range.
    #[error("contact parameter {name} = {value} is not allowed: {allowed}")]
    InvalidParameter {
        /// Parameter name (as in the configuration).
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

pub(crate) fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), ContactError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ContactError::InvalidParameter {
            name,
            value,
            allowed,
        })
    }
}
