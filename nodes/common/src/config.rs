//! Typed node configuration: each node declares one struct with [`node_config!`], whose fields are its ROS
//! parameters (name = field name), each with its type, its default and its documentation in one place. The
//! struct gives the defaults the node declares, and reads itself from the node's [`Params`] with a clear error
//! (never a panic) for a missing or wrongly typed value; [`Validate`] adds the node's own range checks.
//!
//! ```
//! pincer_common::node_config! {
//!     /// The example node's settings.
//!     pub struct ExampleConfig {
//!         /// steps per second
//!         rate_hz: f64 = 10.0,
//!         /// what to call it
//!         label: String = "a".to_string(),
//!     }
//! }
//! impl pincer_common::config::Validate for ExampleConfig {
//!     fn validate(&self) -> Result<(), String> {
//!         if self.rate_hz > 0.0 { Ok(()) } else { Err("rate_hz must be > 0".into()) }
//!     }
//! }
//! let p = pincer_common::params::Params::new(&ExampleConfig::defaults());
//! assert_eq!(ExampleConfig::from_params(&p).unwrap(), ExampleConfig::default());
//! ```
use crate::params::Params;
pub use ros2_client::ParameterValue;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum ConfigError {
    #[error("parameter '{0}' is not declared")]
    Missing(String),
    #[error("parameter '{name}': {why}")]
    Type { name: String, why: String },
    #[error("invalid configuration: {0}")]
    Invalid(String),
}

/// A Rust type a ROS parameter can hold.
pub trait ParamValue: Sized {
    fn to_param(&self) -> ParameterValue;
    fn from_param(v: &ParameterValue) -> Result<Self, String>;
}

fn got(v: &ParameterValue) -> String {
    format!("got {v:?}")
}

impl ParamValue for f64 {
    fn to_param(&self) -> ParameterValue {
        ParameterValue::Double(*self)
    }
    fn from_param(v: &ParameterValue) -> Result<Self, String> {
        match v {
            ParameterValue::Double(d) => Ok(*d),
            ParameterValue::Integer(i) => Ok(*i as f64),
            v => Err(format!("expected a double, {}", got(v))),
        }
    }
}

impl ParamValue for i64 {
    fn to_param(&self) -> ParameterValue {
        ParameterValue::Integer(*self)
    }
    fn from_param(v: &ParameterValue) -> Result<Self, String> {
        match v {
            ParameterValue::Integer(i) => Ok(*i),
            v => Err(format!("expected an integer, {}", got(v))),
        }
    }
}

macro_rules! unsigned {
    ($($t:ty),*) => {$(
        impl ParamValue for $t {
            fn to_param(&self) -> ParameterValue {
                ParameterValue::Integer(*self as i64)
            }
            fn from_param(v: &ParameterValue) -> Result<Self, String> {
                let i = i64::from_param(v)?;
                <$t>::try_from(i).map_err(|_| format!("expected an integer in 0..={}, got {i}", <$t>::MAX))
            }
        }
    )*};
}
unsigned!(u32, usize, u8);

impl ParamValue for bool {
    fn to_param(&self) -> ParameterValue {
        ParameterValue::Boolean(*self)
    }
    fn from_param(v: &ParameterValue) -> Result<Self, String> {
        match v {
            ParameterValue::Boolean(b) => Ok(*b),
            v => Err(format!("expected true or false, {}", got(v))),
        }
    }
}

impl ParamValue for String {
    fn to_param(&self) -> ParameterValue {
        ParameterValue::String(self.clone())
    }
    fn from_param(v: &ParameterValue) -> Result<Self, String> {
        match v {
            ParameterValue::String(s) => Ok(s.clone()),
            v => Err(format!("expected a string, {}", got(v))),
        }
    }
}

impl ParamValue for Vec<f64> {
    fn to_param(&self) -> ParameterValue {
        ParameterValue::DoubleArray(self.clone())
    }
    fn from_param(v: &ParameterValue) -> Result<Self, String> {
        match v {
            ParameterValue::DoubleArray(a) => Ok(a.clone()),
            ParameterValue::IntegerArray(a) => Ok(a.iter().map(|&i| i as f64).collect()),
            v => Err(format!("expected an array of doubles, {}", got(v))),
        }
    }
}

impl ParamValue for Vec<String> {
    fn to_param(&self) -> ParameterValue {
        ParameterValue::StringArray(self.clone())
    }
    fn from_param(v: &ParameterValue) -> Result<Self, String> {
        match v {
            ParameterValue::StringArray(a) => Ok(a.clone()),
            v => Err(format!("expected an array of strings, {}", got(v))),
        }
    }
}

impl<const N: usize> ParamValue for [f64; N] {
    fn to_param(&self) -> ParameterValue {
        ParameterValue::DoubleArray(self.to_vec())
    }
    fn from_param(v: &ParameterValue) -> Result<Self, String> {
        let a = Vec::<f64>::from_param(v)?;
        <[f64; N]>::try_from(a.as_slice()).map_err(|_| format!("expected {N} doubles, got {}", a.len()))
    }
}

/// A node configuration's own checks (ranges, combinations), run by `from_params` after every field is read.
pub trait Validate {
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

/// Checks that each named value is a finite number > 0.
pub fn positive(values: &[(&str, f64)]) -> Result<(), String> {
    match values.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        Some((k, v)) => Err(format!("{k} must be a finite number > 0, got {v}")),
        None => Ok(()),
    }
}

/// Checks that each named value is a finite number >= 0.
pub fn non_negative(values: &[(&str, f64)]) -> Result<(), String> {
    match values.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        Some((k, v)) => Err(format!("{k} must be a finite number >= 0, got {v}")),
        None => Ok(()),
    }
}

/// Checks that a value is one of the choices.
pub fn one_of(name: &str, value: &str, choices: &[&str]) -> Result<(), String> {
    if choices.contains(&value) {
        Ok(())
    } else {
        Err(format!("{name} must be one of {}, got '{value}'", choices.join(", ")))
    }
}

/// One field of a configuration read from `p` (used by [`node_config!`]).
pub fn field<T: ParamValue>(p: &Params, name: &str) -> Result<T, ConfigError> {
    let v = p.get(name).ok_or_else(|| ConfigError::Missing(name.to_string()))?;
    T::from_param(v).map_err(|why| ConfigError::Type { name: name.to_string(), why })
}

/// A value that several tasks read and that is replaced as a whole between uses, such as a node's run-time
/// settings: a reader takes the `Arc` in force and keeps it for one job (a trial, a goal), so a change made
/// meanwhile applies from the next job and never half-way through one.
#[derive(Debug)]
pub struct Shared<T>(std::sync::Arc<std::sync::RwLock<std::sync::Arc<T>>>);

impl<T> Clone for Shared<T> {
    fn clone(&self) -> Self {
        Shared(self.0.clone())
    }
}

impl<T> Shared<T> {
    pub fn new(v: T) -> Self {
        Shared(std::sync::Arc::new(std::sync::RwLock::new(std::sync::Arc::new(v))))
    }
    /// The value in force.
    pub fn get(&self) -> std::sync::Arc<T> {
        self.0.read().unwrap_or_else(|e| e.into_inner()).clone()
    }
    /// Replaces the value for every later `get`; values already taken stay as they were.
    pub fn set(&self, v: T) {
        *self.0.write().unwrap_or_else(|e| e.into_inner()) = std::sync::Arc::new(v);
    }
}

/// A `node_config!` struct, for code generic over the node (e.g. [`crate::PincerNode::start_config`]).
pub trait NodeConfig: Sized {
    /// The parameters the node declares, with their defaults.
    fn defaults() -> Vec<(&'static str, ParameterValue)>;
    /// The configuration from the node's parameters: each field typed, then validated.
    fn from_params(p: &Params) -> Result<Self, ConfigError>;
    /// Each parameter's documentation (`ros2 param describe`).
    fn docs() -> Vec<(&'static str, &'static str)>;
}

/// Declares a node's configuration struct: `field: Type = default` with `///` documentation per field.
/// Generates the struct, `Default`, `fields()` (name, default, documentation), `defaults()` (what the node
/// declares) and `from_params()` (typed read, then [`Validate::validate`]).
#[macro_export]
macro_rules! node_config {
    ($(#[$meta:meta])* $vis:vis struct $name:ident { $( $(#[doc = $doc:literal])* $field:ident : $ty:ty = $default:expr ),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq)]
        $vis struct $name {
            $( $(#[doc = $doc])* pub $field: $ty, )*
        }
        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }
        impl $name {
            /// Every parameter: name, default, documentation.
            pub fn fields() -> Vec<(&'static str, $crate::config::ParameterValue, &'static str)> {
                let d = Self::default();
                vec![ $( (stringify!($field), $crate::config::ParamValue::to_param(&d.$field), concat!($($doc, "\n",)*)), )* ]
            }
            /// The parameters the node declares, with their defaults.
            pub fn defaults() -> Vec<(&'static str, $crate::config::ParameterValue)> {
                Self::fields().into_iter().map(|(k, v, _)| (k, v)).collect()
            }
            /// Each parameter's documentation (`ros2 param describe`).
            pub fn docs() -> Vec<(&'static str, &'static str)> {
                Self::fields().into_iter().map(|(k, _, d)| (k, d)).collect()
            }
            /// The configuration from the node's parameters: each field typed, then validated.
            pub fn from_params(p: &$crate::params::Params) -> Result<Self, $crate::config::ConfigError> {
                let c = $name { $( $field: $crate::config::field(p, stringify!($field))?, )* };
                $crate::config::Validate::validate(&c).map_err($crate::config::ConfigError::Invalid)?;
                Ok(c)
            }
        }
        impl $crate::config::NodeConfig for $name {
            fn defaults() -> Vec<(&'static str, $crate::config::ParameterValue)> {
                $name::defaults()
            }
            fn from_params(p: &$crate::params::Params) -> Result<Self, $crate::config::ConfigError> {
                $name::from_params(p)
            }
            fn docs() -> Vec<(&'static str, &'static str)> {
                $name::docs()
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    node_config! {
        /// a test configuration
        pub struct TestConfig {
            /// a rate
            rate_hz: f64 = 10.0,
            /// a count
            frames: u32 = 3,
            /// a name
            label: String = "a".to_string(),
            /// a colour
            rgb: [f64; 3] = [0.1, 0.2, 0.3],
            /// names
            topics: Vec<String> = vec![],
            /// a switch
            on: bool = true,
        }
    }
    impl Validate for TestConfig {
        fn validate(&self) -> Result<(), String> {
            if self.rate_hz > 0.0 {
                Ok(())
            } else {
                Err(format!("rate_hz must be > 0, got {}", self.rate_hz))
            }
        }
    }

    #[test]
    fn defaults_round_trip_and_every_field_is_documented() {
        let p = Params::new(&TestConfig::defaults());
        assert_eq!(TestConfig::from_params(&p).unwrap(), TestConfig::default());
        assert!(TestConfig::fields().iter().all(|(_, _, doc)| !doc.trim().is_empty()));
        assert_eq!(TestConfig::fields()[0].2.trim(), "a rate");
    }

    #[test]
    fn overrides_are_typed_and_bad_values_are_errors_not_panics() {
        let mut p = Params::new(&TestConfig::defaults());
        p.apply_override("rate_hz:=5").unwrap(); // an integer where a double is declared
        p.apply_override("rgb:=[1, 0, 0]").unwrap();
        let c = TestConfig::from_params(&p).unwrap();
        assert_eq!((c.rate_hz, c.rgb), (5.0, [1.0, 0.0, 0.0]));
        p.apply_override("frames:=-1").unwrap();
        let e = TestConfig::from_params(&p).unwrap_err();
        assert!(matches!(&e, ConfigError::Type { name, .. } if name == "frames"), "{e}");
        p.apply_override("frames:=2").unwrap();
        p.apply_override("rgb:=[1.0, 0.0]").unwrap();
        assert!(TestConfig::from_params(&p).unwrap_err().to_string().contains("expected 3 doubles"));
        p.apply_override("rgb:=[1.0, 0.0, 0.5]").unwrap();
        p.apply_override("rate_hz:=0.0").unwrap();
        assert_eq!(TestConfig::from_params(&p).unwrap_err(), ConfigError::Invalid("rate_hz must be > 0, got 0".into()));
        assert_eq!(TestConfig::from_params(&Params::new(&[])).unwrap_err(), ConfigError::Missing("rate_hz".into()));
    }
}

#[cfg(test)]
mod shared_tests {
    use super::Shared;

    #[test]
    fn a_value_taken_stays_while_later_gets_see_the_new_one() {
        let s = Shared::new(1);
        let (other, taken) = (s.clone(), s.get());
        other.set(2);
        assert_eq!((*taken, *s.get()), (1, 2));
    }
}
