use std::collections::BTreeMap;

/// The data of one C3D parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// Character data (C3D type -1), one byte per character.
    Char(Vec<u8>),
    /// Bytes (C3D type 1).
    Byte(Vec<u8>),
    /// 16-bit integers (C3D type 2).
    Int(Vec<i16>),
    /// 32-bit floats (C3D type 4).
    Float(Vec<f32>),
}

/// One C3D parameter: its dimensions (first fastest, as stored) and data.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// Dimensions, first fastest; empty for a scalar.
    pub dims: Vec<usize>,
    /// The data.
    pub value: ParamValue,
    /// The parameter's description as stored.
    pub description: String,
}

impl Parameter {
    /// Numeric values as f64 (empty for character data).
    pub fn numbers(&self) -> Vec<f64> {
        match &self.value {
            ParamValue::Char(_) => Vec::new(),
            ParamValue::Byte(b) => b.iter().map(|&v| v as f64).collect(),
            ParamValue::Int(v) => v.iter().map(|&v| v as f64).collect(),
            ParamValue::Float(v) => v.iter().map(|&v| v as f64).collect(),
        }
    }
    /// Integer values read as unsigned 16-bit, for counts that may exceed
    /// 32767 (POINT:USED, POINT:FRAMES, POINT:DATA_START).
    pub fn unsigned(&self) -> Vec<u32> {
        match &self.value {
            ParamValue::Int(v) => v.iter().map(|&v| v as u16 as u32).collect(),
            _ => self.numbers().iter().map(|&v| v.max(0.0) as u32).collect(),
        }
    }
    /// Character data as strings: one per column of the first dimension,
    /// trailing blanks and NULs trimmed.
    pub fn strings(&self) -> Vec<String> {
        let ParamValue::Char(bytes) = &self.value else {
            return Vec::new();
        };
        let text = |b: &[u8]| {
            String::from_utf8_lossy(b)
                .trim_end_matches([' ', '\0'])
                .trim_start()
                .to_string()
        };
        match self.dims.first() {
            None => vec![text(bytes)],
            Some(0) => Vec::new(),
            Some(&len) => bytes.chunks(len).map(text).collect(),
        }
    }
}

/// All parameters of a file, by upper-case group and parameter name.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Parameters {
    /// Parameters by (GROUP, NAME), both upper case.
    pub map: BTreeMap<(String, String), Parameter>,
}

impl Parameters {
    /// The parameter GROUP:NAME (case-insensitive), if present.
    pub fn get(&self, group: &str, name: &str) -> Option<&Parameter> {
        self.map
            .get(&(group.to_ascii_uppercase(), name.to_ascii_uppercase()))
    }
    /// GROUP:NAME's numeric values (empty when absent or character data).
    pub fn numbers(&self, group: &str, name: &str) -> Vec<f64> {
        self.get(group, name)
            .map(Parameter::numbers)
            .unwrap_or_default()
    }
    /// GROUP:NAME's first numeric value.
    pub fn first_number(&self, group: &str, name: &str) -> Option<f64> {
        self.numbers(group, name).first().copied()
    }
    /// GROUP:NAME's first value read as unsigned 16-bit (see [`Parameter::unsigned`]).
    pub fn first_unsigned(&self, group: &str, name: &str) -> Option<u32> {
        self.get(group, name)
            .and_then(|p| p.unsigned().first().copied())
    }
    /// GROUP:NAME's character data as strings (see [`Parameter::strings`]).
    pub fn strings(&self, group: &str, name: &str) -> Vec<String> {
        self.get(group, name)
            .map(Parameter::strings)
            .unwrap_or_default()
    }
    /// GROUP:NAME's first string, unless absent or empty.
    pub fn first_string(&self, group: &str, name: &str) -> Option<String> {
        self.strings(group, name)
            .into_iter()
            .next()
            .filter(|s| !s.is_empty())
    }
    /// Labels continued over NAME, NAME2, NAME3, ... (files with more than 255
    /// points or channels split them so).
    pub fn labels(&self, group: &str, name: &str) -> Vec<String> {
        let mut out = self.strings(group, name);
        for k in 2.. {
            match self.get(group, &format!("{name}{k}")) {
                Some(p) => out.extend(p.strings()),
                None => break,
            }
        }
        out
    }
}
