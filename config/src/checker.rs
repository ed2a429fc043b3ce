//! Checking a section: each error names its field once, the bad value and what is allowed.

use std::fmt;

use crate::FieldError;

/// Collects the errors of one section; each check names its field once.
pub struct Checker<'a> {
    section: &'static str,
    errors: &'a mut Vec<FieldError>,
}

/// A check of one value: None when it holds, else what is allowed.
type Rule<T> = fn(&T) -> Option<String>;

impl<'a> Checker<'a> {
    /// A checker for `section` that adds to `errors`.
    pub fn new(section: &'static str, errors: &'a mut Vec<FieldError>) -> Self {
        Self { section, errors }
    }

    /// `name` = `value` must satisfy `rule`.
    pub fn field<T: fmt::Debug>(&mut self, name: &str, value: &T, rule: Rule<T>) {
        if let Some(allowed) = rule(value) {
            self.push(name, format!("{value:?}"), allowed);
        }
    }

    /// `name` = `value` must satisfy `ok`, else `allowed` says what is.
    pub fn rule(&mut self, name: &str, value: impl fmt::Debug, ok: bool, allowed: String) {
        if !ok {
            self.push(name, format!("{value:?}"), allowed);
        }
    }

    /// Each entry of an array field, as `name[i]`.
    pub fn each(&mut self, name: &str, values: &[f64], rule: Rule<f64>) {
        for (i, v) in values.iter().enumerate() {
            if let Some(allowed) = rule(v) {
                self.push(&format!("{name}[{i}]"), format!("{v:?}"), allowed);
            }
        }
    }

    fn push(&mut self, name: &str, value: String, allowed: String) {
        let field = format!("{}.{name}", self.section);
        self.errors.push(FieldError { field, value, allowed });
    }
}
