//! Limit-surface contact mechanics (issue: contact).
