//! The JSON of a packed record, written by hand: the bytes serde_json writes for the
//! [`GraspRecord`](crate::GraspRecord) it packs (same fields, order and skip rules;
//! floats formatted by the same `zmij` shortest round-trip algorithm serde_json uses, `null` for
//! non-finite ones as serde_json writes them; strings escaped by serde_json itself). Field and
//! dictionary names are written as literals: they need no escaping
//! (`dictionaries_are_sorted_distinct_and_plain` checks the dictionaries' characters).
//!
//! Measured against serde_json driven through `Serialize` views of the same packed record, one
//! after the other on a 2-core host: 7.7–8.0 µs against 11.5–11.7 µs per validated record, of
//! which ~4.5 µs is formatting its ~100 floats (the same host formats 100 such floats in
//! 4.1–4.4 µs in that period).

use crate::{GravityResult, ObjectTransform, Wrist};

use super::PackError;
use super::{
    PackedMap, PackedRecord, PackedText, PackedValidation, DIRECTIONS, ENERGY_TERMS, JOINTS,
};

/// A value of a packed map.
pub(super) trait MapValue: Copy {
    fn write(&self, json: &mut Json<'_>);
}

impl MapValue for f64 {
    fn write(&self, json: &mut Json<'_>) {
        json.f64(*self);
    }
}

impl MapValue for GravityResult {
    fn write(&self, json: &mut Json<'_>) {
        json.raw(b"{\"ok\":");
        json.bool(self.ok);
        json.raw(b",\"translation_mm\":");
        json.f64(self.translation_mm);
        json.raw(b",\"rotation_deg\":");
        json.f64(self.rotation_deg);
        json.raw(b"}");
    }
}

/// Appends JSON to a byte buffer.
pub(super) struct Json<'o> {
    out: &'o mut Vec<u8>,
    floats: zmij::Buffer,
    integers: itoa::Buffer,
}

impl<'o> Json<'o> {
    pub(super) fn new(out: &'o mut Vec<u8>) -> Self {
        Self { out, floats: zmij::Buffer::new(), integers: itoa::Buffer::new() }
    }

    fn raw(&mut self, bytes: &[u8]) {
        self.out.extend_from_slice(bytes);
    }

    fn f64(&mut self, value: f64) {
        if value.is_finite() {
            self.out.extend_from_slice(self.floats.format_finite(value).as_bytes());
        } else {
            self.out.extend_from_slice(b"null");
        }
    }

    fn f64s(&mut self, values: &[f64]) {
        self.raw(b"[");
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                self.raw(b",");
            }
            self.f64(*v);
        }
        self.raw(b"]");
    }

    fn u64(&mut self, value: u64) {
        self.out.extend_from_slice(self.integers.format(value).as_bytes());
    }

    fn bool(&mut self, value: bool) {
        self.raw(if value { b"true" } else { b"false" });
    }

    /// A string, escaped by serde_json.
    fn str(&mut self, value: &str) -> Result<(), PackError> {
        serde_json::to_writer(&mut *self.out, value)
            .map_err(|e| PackError::Corrupt(format!("packed grasp string as JSON: {e}")))
    }

    fn strs(&mut self, values: &[&str]) -> Result<(), PackError> {
        self.raw(b"[");
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                self.raw(b",");
            }
            self.str(v)?;
        }
        self.raw(b"]");
        Ok(())
    }

    /// The map's entries in key order: dictionary entries and the others merged.
    fn map<V: MapValue>(
        &mut self,
        map: &PackedMap<'_, V>,
        dictionary: &[&str],
    ) -> Result<(), PackError> {
        self.raw(b"{");
        let mut values = map.values.iter();
        let mut other = map.other.iter().peekable();
        let mut first = true;
        for (i, name) in dictionary.iter().enumerate() {
            if map.known & (1 << i) == 0 {
                continue;
            }
            while let Some((key, value)) = other.next_if(|(key, _)| key < name) {
                self.entry_sep(&mut first);
                self.str(key)?;
                self.raw(b":");
                value.write(self);
            }
            self.entry_sep(&mut first);
            self.raw(b"\"");
            self.raw(name.as_bytes());
            self.raw(b"\":");
            let value = values.next().ok_or_else(|| {
                PackError::Corrupt("packed grasp map: fewer values than keys".into())
            })?;
            value.write(self);
        }
        for (key, value) in other {
            self.entry_sep(&mut first);
            self.str(key)?;
            self.raw(b":");
            value.write(self);
        }
        self.raw(b"}");
        Ok(())
    }

    fn entry_sep(&mut self, first: &mut bool) {
        if !std::mem::take(first) {
            self.raw(b",");
        }
    }

    fn transform(&mut self, t: &ObjectTransform) {
        self.raw(b"{\"scale\":");
        self.f64(t.scale);
        self.raw(b",\"translation\":");
        self.f64s(&t.translation);
        self.raw(b"}");
    }

    fn wrist(&mut self, w: &Wrist) {
        self.raw(b"{\"translation\":");
        self.f64s(&w.translation);
        self.raw(b",\"quat_wxyz\":");
        self.f64s(&w.quat_wxyz);
        self.raw(b"}");
    }

    pub(super) fn record(&mut self, r: &PackedRecord<'_>) -> Result<(), PackError> {
        self.raw(b"{\"schema\":");
        self.u64(u64::from(r.schema));
        self.raw(b",\"object\":");
        self.str(r.object)?;
        self.raw(b",\"part\":");
        self.str(r.part)?;
        self.raw(b",\"style\":");
        self.str(r.style)?;
        self.raw(b",\"seed\":");
        self.u64(r.seed);
        self.raw(b",\"index\":");
        self.u64(r.index);
        self.raw(b",\"hand\":");
        self.str(r.hand)?;
        if let Some(transform) = &r.object_transform {
            self.raw(b",\"object_transform\":");
            self.transform(transform);
        }
        self.raw(b",\"wrist\":");
        self.wrist(&r.wrist);
        self.raw(b",\"joints\":");
        self.map(&r.joints, &JOINTS)?;
        if !(r.energy.values.is_empty() && r.energy.other.is_empty()) {
            self.raw(b",\"energy\":");
            self.map(&r.energy, &ENERGY_TERMS)?;
        }
        match &r.config_hash {
            // Lowercase hex digits need no escaping: written straight into the output, with no
            // string built for them (a tenth of a whole record's JSON time went to `hex::encode`).
            PackedText::Hex(bytes) if !bytes.is_empty() => {
                self.raw(b",\"config_hash\":\"");
                let start = self.out.len();
                self.out.resize(start + 2 * bytes.len(), 0);
                hex::encode_to_slice(bytes, &mut self.out[start..])
                    .map_err(|e| PackError::Corrupt(format!("packed grasp config_hash: {e}")))?;
                self.raw(b"\"");
            }
            PackedText::Plain(text) if !text.is_empty() => {
                self.raw(b",\"config_hash\":");
                self.str(text)?;
            }
            _ => {}
        }
        if let Some(v) = &r.validation {
            self.raw(b",\"validation\":");
            self.validation(v)?;
        }
        self.raw(b"}");
        Ok(())
    }

    fn validation(&mut self, v: &PackedValidation<'_>) -> Result<(), PackError> {
        self.raw(b"{\"valid\":");
        self.bool(v.valid);
        self.raw(b",\"reasons\":");
        self.strs(&v.reasons)?;
        self.raw(b",\"pen_mm\":");
        self.f64(v.pen_mm);
        self.raw(b",\"spen_mm\":");
        self.f64(v.spen_mm);
        self.raw(b",\"gravity\":");
        self.map(&v.gravity, &DIRECTIONS)?;
        self.raw(b",\"q1\":");
        self.f64(v.q1);
        self.raw(b",\"contact_fingers\":");
        self.strs(&v.contact_fingers)?;
        self.raw(b",\"touches_part\":");
        self.bool(v.touches_part);
        self.raw(b",\"grasps_part\":");
        self.bool(v.grasps_part);
        self.raw(b",\"caption\":");
        self.str(v.caption)?;
        self.raw(b",\"pregrasp\":");
        self.map(&v.pregrasp, &JOINTS)?;
        self.raw(b",\"squeeze\":");
        self.map(&v.squeeze, &JOINTS)?;
        self.raw(b"}");
        Ok(())
    }
}
