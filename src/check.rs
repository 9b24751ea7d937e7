//! Parameter checks shared by the modules whose error enums carry
//! `NotFinite`, `NotPositive` and `Negative { field, value }` variants.
//! `value_checks!(Error)` defines `finite`, `positive` and `non_negative`
//! for that `Error` in the calling module (one definition, one behaviour).

/// Define `finite`, `positive` and `non_negative(field, v) -> Result<f64, Error>`.
macro_rules! value_checks {
    ($err:ident) => {
        /// Check `v` is finite.
        pub(crate) fn finite(field: &str, v: f64) -> Result<f64, $err> {
            if v.is_finite() {
                Ok(v)
            } else {
                Err($err::NotFinite {
                    field: field.into(),
                    value: v,
                })
            }
        }

        /// Check `v` is finite and > 0.
        pub(crate) fn positive(field: &str, v: f64) -> Result<f64, $err> {
            finite(field, v)?;
            if v > 0.0 {
                Ok(v)
            } else {
                Err($err::NotPositive {
                    field: field.into(),
                    value: v,
                })
            }
        }

        /// Check `v` is finite and ≥ 0.
        pub(crate) fn non_negative(field: &str, v: f64) -> Result<f64, $err> {
            finite(field, v)?;
            if v >= 0.0 {
                Ok(v)
            } else {
                Err($err::Negative {
                    field: field.into(),
                    value: v,
                })
            }
        }
    };
}

pub(crate) use value_checks;
