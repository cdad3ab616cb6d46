//! The error every config section's `validate` returns: which field, dotted from the section
//! that was checked (`teleop.speed`), and what is wrong with its value.
#![warn(missing_docs)]

/// A config value the code cannot run with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}` {problem}")]
pub struct InvalidField {
    /// The offending field's dotted path from the outermost section checked (`teleop.speed`).
    pub field: String,
    /// What is wrong with the value, phrased to follow the field name ("must be positive, got -1").
    pub problem: String,
}

impl InvalidField {
    /// An error for `field`, named relative to the section that found it; `within` prefixes the
    /// enclosing sections.
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> Self {
        InvalidField {
            field: field.into(),
            problem: problem.into(),
        }
    }

    /// The same error seen from the enclosing section: `speed` within `teleop` is `teleop.speed`.
    pub fn within(self, section: &str) -> Self {
        InvalidField {
            field: format!("{section}.{}", self.field),
            problem: self.problem,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_names_its_field_from_the_outermost_section() {
        let e = InvalidField::new("speed", "must be positive, got -1")
            .within("teleop")
            .within("kitchen_data");
        assert_eq!(e.field, "kitchen_data.teleop.speed");
        assert_eq!(
            e.to_string(),
            "`kitchen_data.teleop.speed` must be positive, got -1"
        );
    }
}
