//! Message definitions for the bag: the `ros2msg` schema text of a type with every type it depends on,
//! in the layout rosbag2 writes into MCAP (the type's own .msg text, then for each dependency a line of 80
//! `=`, `MSG: pkg/Type` and that type's .msg text), and the type's RIHS01 hash from the package's
//! `.json` type description. Both are read from the installed interface packages
//! (`<prefix>/share/<pkg>/msg/<Type>.msg`), so project types carry their own full definition.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum SchemaError {
    #[error("'{0}' is not a message type name (want pkg/msg/Type)")]
    BadName(String),
    #[error("no definition of {ty} in any of: {searched}")]
    NotFound { ty: String, searched: String },
    #[error("reading {0}: {1}")]
    Io(String, String),
}

const PRIMITIVES: &[&str] =
    &["bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"];

/// Where interface packages are installed: a list of prefixes, each with `share/<pkg>/msg/`.
#[derive(Debug, Clone)]
pub struct MsgPaths(pub Vec<PathBuf>);

/// `pkg/msg/Type` (or `pkg/Type`) split into (pkg, Type).
pub fn split_type(ty: &str) -> Result<(String, String), SchemaError> {
    let parts: Vec<&str> = ty.split('/').collect();
    let ok = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    match parts.as_slice() {
        [p, "msg", t] | [p, t] if ok(p) && ok(t) => Ok((p.to_string(), t.to_string())),
        _ => Err(SchemaError::BadName(ty.to_string())),
    }
}

impl MsgPaths {
    /// `AMENT_PREFIX_PATH`, then the active venv (`VIRTUAL_ENV`, `PINCER_VENV`): the PyPI wheels and the
    /// colcon-built `pincer_msgs` install there.
    pub fn from_env() -> MsgPaths {
        let mut v: Vec<PathBuf> = vec![];
        if let Ok(p) = std::env::var("AMENT_PREFIX_PATH") {
            v.extend(p.split(':').filter(|s| !s.is_empty()).map(PathBuf::from));
        }
        for k in ["VIRTUAL_ENV", "PINCER_VENV"] {
            if let Ok(p) = std::env::var(k) {
                if !p.is_empty() {
                    v.push(PathBuf::from(p))
                }
            }
        }
        v.dedup();
        MsgPaths(v)
    }

    fn file(&self, pkg: &str, name: &str, ext: &str) -> Option<PathBuf> {
        self.0.iter().map(|p| p.join("share").join(pkg).join("msg").join(format!("{name}.{ext}"))).find(|f| f.is_file())
    }

    fn read(&self, pkg: &str, name: &str) -> Result<String, SchemaError> {
        let f = self.file(pkg, name, "msg").ok_or_else(|| SchemaError::NotFound {
            ty: format!("{pkg}/msg/{name}"),
            searched: self.0.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(":"),
        })?;
        std::fs::read_to_string(&f).map_err(|e| SchemaError::Io(f.display().to_string(), e.to_string()))
    }

    /// The full `ros2msg` schema text of `ty` (`pkg/msg/Type`).
    pub fn definition(&self, ty: &str) -> Result<String, SchemaError> {
        let (pkg, name) = split_type(ty)?;
        let main = self.read(&pkg, &name)?;
        let mut out = main.clone();
        let mut seen = BTreeSet::new();
        seen.insert((pkg.clone(), name.clone()));
        let mut order = vec![];
        self.deps(&pkg, &main, &mut seen, &mut order)?;
        for (p, n, text) in order {
            if !out.ends_with('\n') {
                out.push('\n')
            }
            out.push_str(&"=".repeat(80));
            out.push_str(&format!("\nMSG: {p}/{n}\n"));
            out.push_str(&text);
        }
        Ok(out)
    }

    /// Depth first, each dependency once, in the order fields name them.
    fn deps(
        &self,
        pkg: &str,
        text: &str,
        seen: &mut BTreeSet<(String, String)>,
        order: &mut Vec<(String, String, String)>,
    ) -> Result<(), SchemaError> {
        for (p, n) in field_types(pkg, text) {
            if !seen.insert((p.clone(), n.clone())) {
                continue;
            }
            let t = self.read(&p, &n)?;
            order.push((p.clone(), n.clone(), t.clone()));
            self.deps(&p, &t, seen, order)?;
        }
        Ok(())
    }

    /// The RIHS01 type hash of `ty` from its `.json` type description (empty when not installed).
    pub fn type_hash(&self, ty: &str) -> String {
        let Ok((pkg, name)) = split_type(ty) else { return String::new() };
        let Some(f) = self.file(&pkg, &name, "json") else { return String::new() };
        let Ok(text) = std::fs::read_to_string(f) else { return String::new() };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return String::new() };
        let want = format!("{pkg}/msg/{name}");
        v["type_hashes"]
            .as_array()
            .and_then(|a| a.iter().find(|h| h["type_name"] == want.as_str()))
            .and_then(|h| h["hash_string"].as_str())
            .unwrap_or("")
            .to_string()
    }
}

/// The non-primitive field types a .msg text names, as (pkg, Type); constants and comments skipped.
pub fn field_types(pkg: &str, text: &str) -> Vec<(String, String)> {
    let mut v = vec![];
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        let (Some(ty), Some(field)) = (words.next(), words.next()) else { continue };
        if field.contains('=') || line.split_whitespace().nth(2).map(|w| w.starts_with('=')).unwrap_or(false) {
            // constants are primitives; `TYPE NAME=VALUE` or `TYPE NAME = VALUE`
            continue;
        }
        let base = ty.split('[').next().unwrap_or(ty);
        let base = base.split("<=").next().unwrap_or(base);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let (p, n) = match base.split('/').collect::<Vec<_>>().as_slice() {
            [p, n] | [p, "msg", n] => (p.to_string(), n.to_string()),
            [n] if *n == "Header" => ("std_msgs".to_string(), "Header".to_string()),
            [n] => (pkg.to_string(), n.to_string()),
            _ => continue,
        };
        if !v.contains(&(p.clone(), n.clone())) {
            v.push((p, n))
        }
    }
    v
}

/// Test helper and for users: a prefix laid out as `share/<pkg>/msg/<Type>.msg` from (type, text) pairs.
pub fn write_prefix(dir: &Path, types: &[(&str, &str)]) -> std::io::Result<()> {
    for (ty, text) in types {
        let (p, n) = split_type(ty).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string()))?;
        let d = dir.join("share").join(p).join("msg");
        std::fs::create_dir_all(&d)?;
        std::fs::write(d.join(format!("{n}.msg")), text)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_types_skip_primitives_constants_and_comments() {
        let text = "# a comment naming geometry_msgs/Pose\nstd_msgs/Header header\nuint8 KIND=3\nint32 X = 4\n\
                    Point32[] points\nstring<=10 name\ngeometry_msgs/msg/Pose[<=3] poses # Pose\nfloat64[9] k\n";
        assert_eq!(
            field_types("sensor_msgs", text),
            vec![("std_msgs".into(), "Header".into()), ("sensor_msgs".into(), "Point32".into()), ("geometry_msgs".into(), "Pose".into()),]
        );
    }

    #[test]
    fn definition_lists_each_dependency_once_depth_first() {
        let d = tempfile::tempdir().unwrap();
        write_prefix(
            d.path(),
            &[
                ("a/msg/Top", "Header header\nb/Mid m\nb/Leaf l\n"),
                ("std_msgs/msg/Header", "builtin_interfaces/Time stamp\nstring frame_id\n"),
                ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
                ("b/msg/Mid", "Leaf x\n"),
                ("b/msg/Leaf", "float64 v\n"),
            ],
        )
        .unwrap();
        let p = MsgPaths(vec![d.path().to_path_buf()]);
        let s = p.definition("a/msg/Top").unwrap();
        let bar = "=".repeat(80);
        let want = format!("Header header\nb/Mid m\nb/Leaf l\n{bar}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
                            {bar}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n{bar}\nMSG: b/Mid\nLeaf x\n{bar}\nMSG: b/Leaf\nfloat64 v\n");
        assert_eq!(s, want);
        assert!(matches!(p.definition("a/msg/Nope"), Err(SchemaError::NotFound { .. })));
        assert_eq!(p.definition("nonsense"), Err(SchemaError::BadName("nonsense".into())));
    }
}
