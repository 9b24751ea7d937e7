//! Parameter checks shared by the modules whose error enums carry
//! `NotFinite`, `NotPositive` and `Negative { field, value }` variants.
//! `value_checks!(Error)` defines `finite`, `positive` and `non_negative`
//! for that `Error` in the calling module (one definition, one behaviour).
//! [`Invalid`] is the parameter error of the modules without such an enum.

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

/// A parameter that does not hold what it must: which field, what it
/// holds, what it must be. The crate's one parameter-error type: task
/// files, the pad geometry, the grip limits, the executor's and the
/// robot bridge's settings report through it (the modules whose error
/// enums carry `{ field, value }` variants through [`value_checks`]
/// name their fields the same dotted way).
#[derive(Debug, Clone, PartialEq)]
pub struct Invalid {
    /// Dotted path of the field (`box.mass`, `motion.via[2].translation`,
    /// `pad.load_cells.circle_radius`).
    pub field: String,
    /// What the field holds (`None` when the fault is the combination of
    /// fields, or the value says nothing more).
    pub value: Option<String>,
    /// What the field must hold (`must be in (0, 100] kg`).
    pub expected: String,
    /// How `Display` joins the field and what it must hold.
    pub wording: Wording,
}

/// How an [`Invalid`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wording {
    /// `field: expected, got value` (task files).
    Labelled,
    /// `field expected, got value`, one sentence (the pad geometry, the
    /// grip limits, the executor's and the bridge's settings).
    Sentence,
}

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sep = match self.wording {
            Wording::Labelled => ": ",
            Wording::Sentence => " ",
        };
        write!(f, "{}{sep}{}", self.field, self.expected)?;
        if let Some(v) = &self.value {
            write!(f, ", got {v}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Invalid {}

impl Invalid {
    /// The same fault worded as one sentence (`field expected, got value`).
    pub fn sentence(self) -> Self {
        Self {
            wording: Wording::Sentence,
            ..self
        }
    }
}

/// `field` holds `value` instead of `expected` (labelled; see
/// [`Invalid::sentence`]).
pub fn invalid(field: &str, expected: String, value: impl std::fmt::Display) -> Invalid {
    Invalid {
        field: field.to_string(),
        value: Some(value.to_string()),
        expected,
        wording: Wording::Labelled,
    }
}

/// A rule on how `field`'s parts combine, or a fault the value adds
/// nothing to (no value shown).
pub fn rule(field: &str, expected: impl Into<String>) -> Invalid {
    Invalid {
        field: field.to_string(),
        value: None,
        expected: expected.into(),
        wording: Wording::Labelled,
    }
}

/// `Err(fault())` unless `ok`.
pub fn ensure(ok: bool, fault: impl FnOnce() -> Invalid) -> Result<(), Invalid> {
    if ok { Ok(()) } else { Err(fault()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_wordings() {
        let e = invalid("box.mass", "must be in (0, 100] kg".into(), 500);
        assert_eq!(e.to_string(), "box.mass: must be in (0, 100] kg, got 500");
        assert_eq!(
            e.sentence().to_string(),
            "box.mass must be in (0, 100] kg, got 500"
        );
        assert_eq!(
            rule("grasp", "give box_pose or joints").to_string(),
            "grasp: give box_pose or joints"
        );
        assert_eq!(
            rule("median_window", "must be >= 1").sentence().to_string(),
            "median_window must be >= 1"
        );
    }
}
