//! Strict JSON: objects with a key twice are refused.
//!
//! serde_json keeps the last of duplicate keys silently, so
//! `{"points": [...], "points": [...]}` would mean whichever came last. kfm's
//! readers of user files (landmark files, landmark index files) call
//! [`check_unique_keys`] before parsing.

use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use std::collections::HashSet;
use std::fmt;

/// Checks that no JSON object in `text` has a key twice.
///
/// # Errors
/// A [`serde_json::Error`] (with line and column) for a duplicate key, and for
/// any syntax error.
pub fn check_unique_keys(text: &str) -> Result<(), serde_json::Error> {
    serde_json::from_str::<Unique>(text).map(drop)
}

/// Any JSON value, validated for unique keys and then dropped.
struct Unique;

impl<'de> Deserialize<'de> for Unique {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(UniqueVisitor)
    }
}

struct UniqueVisitor;

impl<'de> Visitor<'de> for UniqueVisitor {
    type Value = Unique;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, _: bool) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_i64<E>(self, _: i64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_u64<E>(self, _: u64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_f64<E>(self, _: f64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_str<E>(self, _: &str) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_unit<E>(self) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Unique, A::Error> {
        while seq.next_element::<Unique>()?.is_some() {}
        Ok(Unique)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Unique, A::Error> {
        let mut keys = HashSet::new();
        while let Some(key) = map.next_key::<String>()? {
            if !keys.insert(key.clone()) {
                return Err(de::Error::custom(format!(
                    "duplicate key `{key}` (kfm refuses ambiguous JSON)"
                )));
            }
            map.next_value::<Unique>()?;
        }
        Ok(Unique)
    }
}

#[cfg(test)]
mod tests {
    use super::check_unique_keys;

    #[test]
    fn duplicates_are_refused_at_any_depth() {
        assert!(check_unique_keys(r#"{"a": 1, "b": [1, {"c": 2, "d": 3}]}"#).is_ok());
        for bad in [
            r#"{"points": [], "points": [1]}"#,
            r#"[{"x": 1, "x": 2}]"#,
            r#"{"a": {"b": {"c": 1, "c": 1}}}"#,
        ] {
            let e = check_unique_keys(bad).unwrap_err();
            assert!(e.to_string().contains("duplicate key"), "{bad}: {e}");
        }
        assert!(check_unique_keys("[1, 2").is_err());
    }
}
