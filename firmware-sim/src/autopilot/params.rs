//! The parameter protocol (PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET → PARAM_VALUE) over a
//! small typed table. Pure.

use mavlink::dialects::ardupilotmega::{MavMessage, MavParamType, PARAM_VALUE_DATA};

/// How integer parameters travel in the float `param_value` field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// PX4: the int32's bytes reinterpreted as a float ("bytewise").
    Bytewise,
    /// ArduPilot: the integer cast to float.
    CCast,
}

/// One parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub value: f64,
    pub kind: MavParamType,
}

impl Param {
    /// A REAL32 parameter.
    pub fn real(name: &'static str, value: f64) -> Self {
        Self { name, value, kind: MavParamType::MAV_PARAM_TYPE_REAL32 }
    }

    /// An integer parameter of `kind`.
    pub fn int(name: &'static str, value: f64, kind: MavParamType) -> Self {
        Self { name, value, kind }
    }
}

/// A parameter table.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamTable {
    params: Vec<Param>,
    encoding: Encoding,
}

/// Result of PARAM_SET.
#[derive(Clone, Debug, PartialEq)]
pub enum SetOutcome {
    Changed { name: &'static str, old: f64, new: f64 },
    Unchanged,
    Unknown,
}

fn is_int(kind: MavParamType) -> bool {
    !matches!(kind, MavParamType::MAV_PARAM_TYPE_REAL32 | MavParamType::MAV_PARAM_TYPE_REAL64)
}

impl ParamTable {
    pub fn new(encoding: Encoding, params: Vec<Param>) -> Self {
        Self { params, encoding }
    }

    pub fn get(&self, name: &str) -> Option<f64> {
        self.params.iter().find(|p| p.name == name).map(|p| p.value)
    }

    /// The value of a parameter that must exist (the flavour's own table).
    pub fn value(&self, name: &str) -> f64 {
        self.get(name).unwrap_or_else(|| panic!("parameter {name} missing from table"))
    }

    /// Sets a parameter directly (configuration overrides); false when unknown.
    pub fn set(&mut self, name: &str, value: f64) -> bool {
        match self.params.iter_mut().find(|p| p.name == name) {
            Some(p) => {
                p.value = if is_int(p.kind) { value.round() } else { value };
                true
            }
            None => false,
        }
    }

    fn wire(&self, p: &Param) -> f32 {
        if is_int(p.kind) && self.encoding == Encoding::Bytewise {
            f32::from_bits(p.value as i32 as u32)
        } else {
            p.value as f32
        }
    }

    fn unwire(&self, kind: MavParamType, v: f32) -> f64 {
        if is_int(kind) && self.encoding == Encoding::Bytewise {
            v.to_bits() as i32 as f64
        } else if is_int(kind) {
            (v as f64).round()
        } else {
            v as f64
        }
    }

    fn value_msg(&self, index: usize) -> MavMessage {
        let p = &self.params[index];
        MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: self.wire(p),
            param_count: self.params.len() as u16,
            param_index: index as u16,
            param_id: p.name.into(),
            param_type: p.kind,
        })
    }

    /// PARAM_REQUEST_LIST: every parameter.
    pub fn list(&self, out: &mut Vec<MavMessage>) {
        out.extend((0..self.params.len()).map(|i| self.value_msg(i)));
    }

    /// PARAM_REQUEST_READ by index (≥ 0) or name.
    pub fn read(&self, index: i16, name: &str) -> Option<MavMessage> {
        let i = if index >= 0 { (index as usize) < self.params.len() } else { false }
            .then_some(index as usize)
            .or_else(|| self.params.iter().position(|p| p.name == name))?;
        Some(self.value_msg(i))
    }

    /// PARAM_SET: sets and returns the PARAM_VALUE echo (None for an unknown name).
    pub fn handle_set(&mut self, name: &str, kind: MavParamType, v: f32) -> (SetOutcome, Option<MavMessage>) {
        let Some(i) = self.params.iter().position(|p| p.name == name) else {
            return (SetOutcome::Unknown, None);
        };
        // Decode with the table's type (a client may send a different type tag).
        let decode_kind = if is_int(self.params[i].kind) && is_int(kind) { kind } else { self.params[i].kind };
        let new = self.unwire(decode_kind, v);
        let old = self.params[i].value;
        let outcome = if new.is_finite() && new != old {
            let pname = self.params[i].name;
            self.params[i].value = new;
            SetOutcome::Changed { name: pname, old, new }
        } else {
            SetOutcome::Unchanged
        };
        (outcome, Some(self.value_msg(i)))
    }

    pub fn len(&self) -> usize {
        self.params.len()
    }

    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }
}

/// Reads a PARAM id (NUL-padded, 16 bytes) as a string.
pub fn param_name(id: &[u8]) -> &str {
    let end = id.iter().position(|&b| b == 0).unwrap_or(id.len());
    std::str::from_utf8(&id[..end]).unwrap_or("")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(enc: Encoding) -> ParamTable {
        ParamTable::new(
            enc,
            vec![
                Param { name: "COM_OF_LOSS_T", value: 1.0, kind: MavParamType::MAV_PARAM_TYPE_REAL32 },
                Param { name: "NAV_DLL_ACT", value: 2.0, kind: MavParamType::MAV_PARAM_TYPE_INT32 },
            ],
        )
    }

    #[test]
    fn bytewise_and_ccast_int_encoding_round_trip() {
        for enc in [Encoding::Bytewise, Encoding::CCast] {
            let mut t = table(enc);
            let Some(MavMessage::PARAM_VALUE(v)) = t.read(-1, "NAV_DLL_ACT") else { panic!() };
            let expect = if enc == Encoding::Bytewise { f32::from_bits(2) } else { 2.0 };
            assert_eq!(v.param_value.to_bits(), expect.to_bits());
            assert_eq!((v.param_index, v.param_count), (1, 2));
            let wire = if enc == Encoding::Bytewise { f32::from_bits(5) } else { 5.0 };
            let (o, echo) = t.handle_set("NAV_DLL_ACT", MavParamType::MAV_PARAM_TYPE_INT32, wire);
            assert_eq!(o, SetOutcome::Changed { name: "NAV_DLL_ACT", old: 2.0, new: 5.0 });
            assert!(echo.is_some());
            assert_eq!(t.get("NAV_DLL_ACT"), Some(5.0));
        }
    }

    #[test]
    fn list_read_and_unknown() {
        let mut t = table(Encoding::Bytewise);
        let mut out = Vec::new();
        t.list(&mut out);
        assert_eq!(out.len(), 2);
        assert!(t.read(0, "").is_some());
        assert!(t.read(7, "NOPE").is_none());
        assert_eq!(t.handle_set("NOPE", MavParamType::MAV_PARAM_TYPE_REAL32, 1.0).0, SetOutcome::Unknown);
        let (o, _) = t.handle_set("COM_OF_LOSS_T", MavParamType::MAV_PARAM_TYPE_REAL32, 0.5);
        assert_eq!(o, SetOutcome::Changed { name: "COM_OF_LOSS_T", old: 1.0, new: 0.5 });
        assert_eq!(param_name(b"ABC\0\0\0"), "ABC");
    }
}
