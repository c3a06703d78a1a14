//! ROS-style YAML parameters (`node_name: ros__parameters: {...}`), with command-line overrides.
use anyhow::{anyhow, bail, Context as _, Result};
use ros2_client::ParameterValue;
use std::collections::BTreeMap;
use std::path::Path;

/// A node's parameters: defaults from code, then a params file, then `name:=value` overrides.
#[derive(Debug, Clone, Default)]
pub struct Params {
    values: BTreeMap<String, ParameterValue>,
}

fn from_yaml(v: &serde_yaml::Value) -> Result<ParameterValue> {
    use serde_yaml::Value as Y;
    Ok(match v {
        Y::Bool(b) => ParameterValue::Boolean(*b),
        Y::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64().unwrap()),
        Y::Number(n) => ParameterValue::Double(n.as_f64().ok_or_else(|| anyhow!("bad number {n}"))?),
        Y::String(s) => ParameterValue::String(s.clone()),
        Y::Sequence(items) if items.is_empty() => ParameterValue::StringArray(vec![]),
        Y::Sequence(items) => {
            let vals = items.iter().map(from_yaml).collect::<Result<Vec<_>>>()?;
            match &vals[0] {
                ParameterValue::Boolean(_) => ParameterValue::BooleanArray(vals.iter().map(|v| matches!(v, ParameterValue::Boolean(true))).collect()),
                ParameterValue::Integer(_) | ParameterValue::Double(_) if vals.iter().any(|v| matches!(v, ParameterValue::Double(_))) => {
                    ParameterValue::DoubleArray(
                        vals.iter()
                            .map(|v| match v {
                                ParameterValue::Integer(i) => Ok(*i as f64),
                                ParameterValue::Double(d) => Ok(*d),
                                _ => Err(anyhow!("mixed array")),
                            })
                            .collect::<Result<_>>()?,
                    )
                }
                ParameterValue::Integer(_) => ParameterValue::IntegerArray(
                    vals.iter()
                        .map(|v| match v {
                            ParameterValue::Integer(i) => Ok(*i),
                            _ => Err(anyhow!("mixed array")),
                        })
                        .collect::<Result<_>>()?,
                ),
                ParameterValue::String(_) => ParameterValue::StringArray(
                    vals.iter()
                        .map(|v| match v {
                            ParameterValue::String(s) => Ok(s.clone()),
                            _ => Err(anyhow!("mixed array")),
                        })
                        .collect::<Result<_>>()?,
                ),
                _ => bail!("unsupported array"),
            }
        }
        Y::Null => ParameterValue::NotSet,
        other => bail!("unsupported parameter value {other:?}"),
    })
}

impl Params {
    pub fn new(defaults: &[(&str, ParameterValue)]) -> Self {
        Params { values: defaults.iter().map(|(k, v)| (k.to_string(), v.clone())).collect() }
    }

    /// Merge `node_name: ros__parameters:` (or `/**: ros__parameters:`) from a YAML file.
    /// Unknown names are an error so that a typo in a config file is never silently ignored.
    pub fn load_file(&mut self, path: &Path, node_name: &str) -> Result<()> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read params file {}", path.display()))?;
        self.load_str(&text, node_name).with_context(|| format!("in params file {}", path.display()))
    }

    /// Like [`Params::load_file`] but only for the names already declared; the others (a node's topic
    /// names, say, when a tool reads the node's file for its algorithm settings) are returned, not an error.
    pub fn load_file_known(&mut self, path: &Path, node_name: &str) -> Result<Vec<String>> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read params file {}", path.display()))?;
        let mut ignored = vec![];
        let doc: serde_yaml::Value = serde_yaml::from_str(&text).context("not valid YAML")?;
        for key in ["/**", node_name, &format!("/{node_name}")] {
            let Some(map) = doc.get(key).and_then(|n| n.get("ros__parameters")).and_then(|p| p.as_mapping()) else { continue };
            for (k, v) in map {
                let k = k.as_str().ok_or_else(|| anyhow!("parameter name is not a string"))?;
                if self.values.contains_key(k) {
                    self.set(k, from_yaml(v).with_context(|| format!("parameter {k}"))?)
                        .with_context(|| format!("in params file {}", path.display()))?;
                } else {
                    ignored.push(k.to_string());
                }
            }
        }
        Ok(ignored)
    }

    /// Merge a params file's text. Names under the node's own key must be declared (a typo is an error); names
    /// under `/**` address every node, so each node takes those it declares and leaves the rest (a shared file
    /// such as config/scene.yaml), as ROS 2 does.
    pub fn load_str(&mut self, text: &str, node_name: &str) -> Result<()> {
        let doc: serde_yaml::Value = serde_yaml::from_str(text).context("not valid YAML")?;
        for key in ["/**", node_name, &format!("/{node_name}")] {
            let Some(p) = doc.get(key).and_then(|n| n.get("ros__parameters")) else { continue };
            let map = p.as_mapping().ok_or_else(|| anyhow!("{key}.ros__parameters is not a mapping"))?;
            for (k, v) in map {
                let k = k.as_str().ok_or_else(|| anyhow!("parameter name is not a string"))?;
                if key == "/**" && !self.values.contains_key(k) {
                    continue;
                }
                self.set(k, from_yaml(v).with_context(|| format!("parameter {k}"))?)?;
            }
        }
        Ok(())
    }

    /// `name:=value` with the value in YAML syntax (as `ros2 run ... -p name:=value`).
    pub fn apply_override(&mut self, arg: &str) -> Result<()> {
        let (k, v) = arg.split_once(":=").ok_or_else(|| anyhow!("override '{arg}' is not name:=value"))?;
        let y: serde_yaml::Value = serde_yaml::from_str(v).with_context(|| format!("value of {k}"))?;
        self.set(k, from_yaml(&y)?)
    }

    /// Sets a declared parameter to a value of its type (an integer where a double is declared is converted).
    pub fn set(&mut self, k: &str, v: ParameterValue) -> Result<()> {
        let Some(old) = self.values.get(k) else {
            bail!("unknown parameter '{k}' (known: {})", self.values.keys().cloned().collect::<Vec<_>>().join(", "))
        };
        let v = match (old, v) {
            (ParameterValue::Double(_), ParameterValue::Integer(i)) => ParameterValue::Double(i as f64),
            (ParameterValue::DoubleArray(_), ParameterValue::IntegerArray(a)) => {
                ParameterValue::DoubleArray(a.into_iter().map(|i| i as f64).collect())
            }
            (ParameterValue::DoubleArray(_) | ParameterValue::IntegerArray(_) | ParameterValue::BooleanArray(_), ParameterValue::StringArray(a))
                if a.is_empty() =>
            {
                old.clone()
            }
            (o, v) if std::mem::discriminant(o) == std::mem::discriminant(&v) => v,
            (o, v) => bail!("parameter '{k}': expected {:?}, got {v:?}", o.to_parameter_type()),
        };
        self.values.insert(k.to_string(), v);
        Ok(())
    }

    /// The value of a declared parameter.
    pub fn get(&self, k: &str) -> Option<&ParameterValue> {
        self.values.get(k)
    }

    pub fn iter(&self) -> impl Iterator<Item = (&String, &ParameterValue)> {
        self.values.iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_overrides_and_errors() {
        let mut p = Params::new(&[
            ("rate", ParameterValue::Double(1.0)),
            ("name", ParameterValue::String("a".into())),
            ("xs", ParameterValue::DoubleArray(vec![])),
        ]);
        p.load_str("n:\n  ros__parameters:\n    rate: 3\n    xs: [1, 2.5]\nother:\n  ros__parameters:\n    rate: 9\n", "n").unwrap();
        assert_eq!(crate::config::field::<f64>(&p, "rate").unwrap(), 3.0);
        assert_eq!(crate::config::field::<Vec<f64>>(&p, "xs").unwrap(), vec![1.0, 2.5]);
        p.apply_override("name:=hello").unwrap();
        assert_eq!(crate::config::field::<String>(&p, "name").unwrap(), "hello");
        assert!(p.apply_override("nope:=1").unwrap_err().to_string().contains("unknown parameter"));
        assert!(p.apply_override("rate:=abc").is_err());
        assert!(p.load_str("n:\n  ros__parameters:\n    typo: 1\n", "n").is_err());
        // a shared file: every node takes the `/**` names it declares and leaves the others
        p.load_str("/**:\n  ros__parameters:\n    rate: 4.5\n    other_nodes_value: 1\n", "n").unwrap();
        assert_eq!(crate::config::field::<f64>(&p, "rate").unwrap(), 4.5);
        assert!(p.load_str("/**:\n  ros__parameters:\n    rate: abc\n", "n").is_err(), "a declared name still has its type");
    }
}
