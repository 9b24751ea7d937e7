//! YAML parsing with errors that name line and column (serde-saphyr).

use serde::de::DeserializeOwned;

/// Parse YAML into `T`. The error message starts with `line L, column C:`
/// when the parser knows the position.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, String> {
    serde_saphyr::from_str::<T>(text).map_err(|e| {
        let full = e.to_string();
        let msg = full.strip_prefix("error: ").unwrap_or(&full).to_string();
        match e.location() {
            Some(loc) if !msg.contains("line") => {
                format!("line {}, column {}: {msg}", loc.line(), loc.column())
            }
            _ => msg,
        }
    })
}
