//! Grasp records as the database keeps them: a compact binary form of [`GraspRecord`].
//!
//! A validated record is ~2.6–3.2 kB of JSON, three quarters of it the names and decimal digits
//! of three 22-joint maps. Packed, the same record is ~1 kB: every float is its 8 IEEE-754 bytes,
//! map keys from the usual dictionaries ([`JOINTS`], [`ENERGY_TERMS`], [`DIRECTIONS`]) are one
//! bit of a mask each, and a hex `config_hash` is its bytes. Ingestion sends and writes a third
//! of the bytes per grasp, and the grasp table is a third of the size.
//!
//! The encoding is lossless: [`unpack`] gives back a record equal to the packed one, float bits
//! included (NaN payloads and signed zeros too), keys outside the dictionaries kept by name.
//! [`write_json`] writes a packed record's JSON without building the record (no map is built;
//! strings are borrowed from the bytes), exactly as serde_json writes the record that was packed
//! (`json_of_a_packed_record_is_the_records_json` checks it on records with and without
//! validation, with keys in and outside the dictionaries).
//!
//! The price is paid on reads: a served record's ~100 floats must be formatted again (shortest
//! round-trip decimals), which stored text did not need. `json.rs` writes the JSON by hand to
//! keep that the main cost (`cargo bench -p dexgrasp-store --bench packed`).
//!
//! Layout: one version byte ([`LAYOUT`]), then the `postcard` encoding of `PackedRecord`. A
//! layout is never changed once released: a new one gets a new version byte, and [`unpack`]
//! keeps reading every earlier one. The dictionaries are part of the layout (sorted, so a map's
//! keys are matched against them in one merge walk). Decoding is strict: a map whose other keys
//! are unsorted, repeated or in the dictionary, a mask bit outside the dictionary or a value
//! count that does not match the mask is [`PackError::Corrupt`], so both read paths see the
//! same record in whatever bytes they accept.

use std::borrow::Cow;
use std::collections::BTreeMap;

use crate::{GraspRecord, GravityResult, ObjectTransform, Validation, Wrist};
use serde::{Deserialize, Serialize};

/// Why bytes are not a packed record, or a record cannot be packed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PackError {
    /// The bytes are not a packed record of a known layout (truncated, trailing data,
    /// inconsistent maps, another layout version).
    #[error("{0}")]
    Corrupt(String),
    /// The record has something the layout cannot hold.
    #[error("{0}")]
    Unpackable(String),
}

mod json;

/// Version byte of the layout written by [`pack`].
pub const LAYOUT: u8 = 1;

/// Joint names packed as mask bits: the Shadow Hand's 24 joints (dexgrasp's model moves 22; the
/// two wrist joints appear in records from elsewhere). Part of layout 1.
pub const JOINTS: [&str; 24] = [
    "rh_FFJ1", "rh_FFJ2", "rh_FFJ3", "rh_FFJ4", "rh_LFJ1", "rh_LFJ2", "rh_LFJ3", "rh_LFJ4",
    "rh_LFJ5", "rh_MFJ1", "rh_MFJ2", "rh_MFJ3", "rh_MFJ4", "rh_RFJ1", "rh_RFJ2", "rh_RFJ3",
    "rh_RFJ4", "rh_THJ1", "rh_THJ2", "rh_THJ3", "rh_THJ4", "rh_THJ5", "rh_WRJ1", "rh_WRJ2",
];

/// Energy entries packed as mask bits (`total` and the synthesis terms). Part of layout 1.
pub const ENERGY_TERMS: [&str; 9] =
    ["bar", "bar_links", "dir", "dis", "fc", "limit", "pen", "spen", "total"];

/// Gravity directions packed as mask bits. Part of layout 1.
pub const DIRECTIONS: [&str; 6] = ["+x", "+y", "+z", "-x", "-y", "-z"];

/// A string map: the values of dictionary keys in dictionary order, flagged in `known` (bit `i`
/// for entry `i`), and the other entries by name in key order.
#[derive(Serialize, Deserialize)]
struct PackedMap<'a, V> {
    known: u64,
    values: Vec<V>,
    #[serde(borrow)]
    other: Vec<(&'a str, V)>,
}

impl<'a, V: Copy> PackedMap<'a, V> {
    /// Both `map` and `dictionary` are sorted, so one merge walk finds the dictionary keys and
    /// `values` comes out in dictionary order.
    fn pack(map: &'a BTreeMap<String, V>, dictionary: &[&str]) -> Self {
        debug_assert!(dictionary.len() <= 64);
        let (mut known, mut values, mut other) = (0u64, Vec::with_capacity(map.len()), Vec::new());
        let mut at = 0;
        for (key, value) in map {
            // Most keys are the next dictionary entry: one comparison instead of two.
            if dictionary.get(at) == Some(&key.as_str()) {
                known |= 1 << at;
                values.push(*value);
                at += 1;
                continue;
            }
            while at < dictionary.len() && dictionary[at] < key.as_str() {
                at += 1;
            }
            if at < dictionary.len() && dictionary[at] == key {
                known |= 1 << at;
                values.push(*value);
            } else {
                other.push((key.as_str(), *value));
            }
        }
        Self { known, values, other }
    }

    /// Whether this is what [`Self::pack`] writes: mask bits inside the dictionary, one value
    /// per bit, other keys strictly increasing and none of them in the dictionary.
    fn check(&self, dictionary: &[&str], what: &str) -> Result<(), PackError> {
        let corrupt = |detail: &str| PackError::Corrupt(format!("packed grasp {what}: {detail}"));
        if dictionary.len() < 64 && self.known >> dictionary.len() != 0 {
            return Err(corrupt("key bit outside the dictionary"));
        }
        if self.values.len() != self.known.count_ones() as usize {
            return Err(corrupt("value count does not match the key mask"));
        }
        if self.other.windows(2).any(|w| w[0].0 >= w[1].0) {
            return Err(corrupt("other keys out of order or repeated"));
        }
        if self.other.iter().any(|(key, _)| dictionary.binary_search(key).is_ok()) {
            return Err(corrupt("a dictionary key stored by name"));
        }
        Ok(())
    }

    /// The entries in key order: the dictionary's and the others merged.
    fn entries<'s>(
        &'s self,
        dictionary: &'s [&'s str],
    ) -> impl Iterator<Item = (&'s str, &'s V)> + 's {
        let known = dictionary
            .iter()
            .enumerate()
            .filter(|(i, _)| self.known & (1 << i) != 0)
            .map(|(_, name)| *name)
            .zip(&self.values);
        let mut known = known.peekable();
        let mut other = self.other.iter().map(|(k, v)| (*k, v)).peekable();
        std::iter::from_fn(move || match (known.peek(), other.peek()) {
            (Some(k), Some(o)) if o.0 < k.0 => other.next(),
            (Some(_), _) => known.next(),
            (None, _) => other.next(),
        })
    }

    fn unpack(&self, dictionary: &[&str]) -> BTreeMap<String, V> {
        self.entries(dictionary).map(|(k, v)| (k.to_owned(), *v)).collect()
    }
}

/// Text that is usually lowercase hex (`config_hash`): packed as its bytes when it is.
#[derive(Serialize, Deserialize)]
enum PackedText<'a> {
    Hex(Vec<u8>),
    Plain(&'a str),
}

impl<'a> PackedText<'a> {
    fn pack(text: &'a str) -> Self {
        let lower_hex = !text.is_empty()
            && text.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
        match hex::decode(text) {
            Ok(bytes) if lower_hex => Self::Hex(bytes),
            _ => Self::Plain(text),
        }
    }

    fn check(&self) -> Result<(), PackError> {
        match self {
            Self::Plain(text) if matches!(Self::pack(text), Self::Hex(_)) => {
                Err(PackError::Corrupt("packed grasp config_hash: hex stored as text".into()))
            }
            Self::Hex(bytes) if bytes.is_empty() => {
                Err(PackError::Corrupt("packed grasp config_hash: empty hex".into()))
            }
            _ => Ok(()),
        }
    }

    fn text(&self) -> Cow<'_, str> {
        match self {
            Self::Hex(bytes) => Cow::Owned(hex::encode(bytes)),
            Self::Plain(text) => Cow::Borrowed(*text),
        }
    }
}

#[derive(Serialize, Deserialize)]
struct PackedValidation<'a> {
    valid: bool,
    #[serde(borrow)]
    reasons: Vec<&'a str>,
    pen_mm: f64,
    spen_mm: f64,
    #[serde(borrow)]
    gravity: PackedMap<'a, GravityResult>,
    q1: f64,
    #[serde(borrow)]
    contact_fingers: Vec<&'a str>,
    touches_part: bool,
    grasps_part: bool,
    #[serde(borrow)]
    caption: &'a str,
    #[serde(borrow)]
    pregrasp: PackedMap<'a, f64>,
    #[serde(borrow)]
    squeeze: PackedMap<'a, f64>,
}

/// Every field of [`GraspRecord`], in its order.
#[derive(Serialize, Deserialize)]
struct PackedRecord<'a> {
    schema: u32,
    #[serde(borrow)]
    object: &'a str,
    #[serde(borrow)]
    part: &'a str,
    #[serde(borrow)]
    style: &'a str,
    seed: u64,
    index: u64,
    #[serde(borrow)]
    hand: &'a str,
    object_transform: Option<ObjectTransform>,
    wrist: Wrist,
    #[serde(borrow)]
    joints: PackedMap<'a, f64>,
    #[serde(borrow)]
    energy: PackedMap<'a, f64>,
    #[serde(borrow)]
    config_hash: PackedText<'a>,
    #[serde(borrow)]
    validation: Option<PackedValidation<'a>>,
}

impl PackedRecord<'_> {
    fn check(&self) -> Result<(), PackError> {
        self.joints.check(&JOINTS, "joints")?;
        self.energy.check(&ENERGY_TERMS, "energy")?;
        self.config_hash.check()?;
        if let Some(v) = &self.validation {
            v.gravity.check(&DIRECTIONS, "gravity")?;
            v.pregrasp.check(&JOINTS, "pregrasp")?;
            v.squeeze.check(&JOINTS, "squeeze")?;
        }
        Ok(())
    }
}

fn borrowed(strings: &[String]) -> Vec<&str> {
    strings.iter().map(String::as_str).collect()
}

fn owned(strings: &[&str]) -> Vec<String> {
    strings.iter().map(|s| (*s).to_owned()).collect()
}

/// The packed bytes of `record` (see the module documentation).
pub fn pack(record: &GraspRecord) -> Result<Vec<u8>, PackError> {
    // Destructured without `..`: a field added to the record must be added here too.
    let GraspRecord {
        schema,
        object,
        part,
        style,
        seed,
        index,
        hand,
        object_transform,
        wrist,
        joints,
        energy,
        config_hash,
        validation,
    } = record;
    let validation = validation.as_ref().map(|v| {
        let Validation {
            valid,
            reasons,
            pen_mm,
            spen_mm,
            gravity,
            q1,
            contact_fingers,
            touches_part,
            grasps_part,
            caption,
            pregrasp,
            squeeze,
        } = v;
        PackedValidation {
            valid: *valid,
            reasons: borrowed(reasons),
            pen_mm: *pen_mm,
            spen_mm: *spen_mm,
            gravity: PackedMap::pack(gravity, &DIRECTIONS),
            q1: *q1,
            contact_fingers: borrowed(contact_fingers),
            touches_part: *touches_part,
            grasps_part: *grasps_part,
            caption,
            pregrasp: PackedMap::pack(pregrasp, &JOINTS),
            squeeze: PackedMap::pack(squeeze, &JOINTS),
        }
    });
    let packed = PackedRecord {
        schema: *schema,
        object,
        part,
        style,
        seed: *seed,
        index: *index,
        hand,
        object_transform: *object_transform,
        wrist: *wrist,
        joints: PackedMap::pack(joints, &JOINTS),
        energy: PackedMap::pack(energy, &ENERGY_TERMS),
        config_hash: PackedText::pack(config_hash),
        validation,
    };
    let mut out = Vec::with_capacity(1024);
    out.push(LAYOUT);
    postcard::to_extend(&packed, out)
        .map_err(|e| PackError::Unpackable(format!("grasp record cannot be packed: {e}")))
}

/// The checked `PackedRecord` in `bytes`, borrowing its strings from them.
fn decode(bytes: &[u8]) -> Result<PackedRecord<'_>, PackError> {
    let corrupt = |detail: String| PackError::Corrupt(format!("packed grasp record: {detail}"));
    let Some((&layout, body)) = bytes.split_first() else {
        return Err(corrupt("empty".into()));
    };
    if layout != LAYOUT {
        return Err(corrupt(format!("unknown layout version {layout}")));
    }
    let (packed, rest): (PackedRecord<'_>, _) =
        postcard::take_from_bytes(body).map_err(|e| corrupt(e.to_string()))?;
    if !rest.is_empty() {
        return Err(corrupt(format!("{} bytes after the record", rest.len())));
    }
    packed.check()?;
    Ok(packed)
}

/// The record `bytes` was packed from. Bytes that are not a packed record (another layout
/// version, truncated, trailing data, inconsistent maps) are [`PackError::Corrupt`].
pub fn unpack(bytes: &[u8]) -> Result<GraspRecord, PackError> {
    let packed = decode(bytes)?;
    let validation = packed.validation.as_ref().map(|v| Validation {
        valid: v.valid,
        reasons: owned(&v.reasons),
        pen_mm: v.pen_mm,
        spen_mm: v.spen_mm,
        gravity: v.gravity.unpack(&DIRECTIONS),
        q1: v.q1,
        contact_fingers: owned(&v.contact_fingers),
        touches_part: v.touches_part,
        grasps_part: v.grasps_part,
        caption: v.caption.to_owned(),
        pregrasp: v.pregrasp.unpack(&JOINTS),
        squeeze: v.squeeze.unpack(&JOINTS),
    });
    Ok(GraspRecord {
        schema: packed.schema,
        object: packed.object.to_owned(),
        part: packed.part.to_owned(),
        style: packed.style.to_owned(),
        seed: packed.seed,
        index: packed.index,
        hand: packed.hand.to_owned(),
        object_transform: packed.object_transform,
        wrist: packed.wrist,
        joints: packed.joints.unpack(&JOINTS),
        energy: packed.energy.unpack(&ENERGY_TERMS),
        config_hash: packed.config_hash.text().into_owned(),
        validation,
    })
}

/// Appends the JSON text of the record packed in `bytes` to `out`: byte for byte what
/// serde_json writes for [`unpack`]'s record, written straight from the packed form.
pub fn write_json(bytes: &[u8], out: &mut Vec<u8>) -> Result<(), PackError> {
    let packed = decode(bytes)?;
    json::Json::new(out).record(&packed)
}

/// The fields of a record that the grasp table keeps in columns of their own (the keys a
/// grasp is found by and the metrics it is filtered on), read out of its packed bytes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GraspKeys {
    /// Object category (`GraspRecord::object`; empty when the record does not name one).
    pub object: String,
    /// Part name.
    pub part: String,
    /// Style.
    pub style: String,
    /// Synthesis seed.
    pub seed: u64,
    /// Initial-pose index.
    pub index: u64,
    /// The validation's summary, when the record was validated.
    pub validation: Option<ValidationKeys>,
}

/// The columns of a validated record.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ValidationKeys {
    /// Whether every check passed.
    pub valid: bool,
    /// Ferrari–Canny ε.
    pub q1: f64,
    /// Hand–object penetration, mm.
    pub pen_mm: f64,
    /// Self-penetration, mm.
    pub spen_mm: f64,
    /// Contacting fingers.
    pub contact_fingers: Vec<String>,
    /// Caption.
    pub caption: String,
}

/// A packed grasp record with its [`GraspKeys`]: what a completion hands the store. Made from a
/// record ([`PackedGrasp::pack`]) or from bytes packed elsewhere ([`PackedGrasp::from_bytes`],
/// checked as strictly as [`unpack`] checks them), so the bytes are always a record the read
/// paths accept, and the keys are the ones in the bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedGrasp {
    bytes: Vec<u8>,
    keys: GraspKeys,
}

impl PackedGrasp {
    /// `record`, packed.
    pub fn pack(record: &GraspRecord) -> Result<Self, PackError> {
        Self::from_bytes(pack(record)?)
    }

    /// Bytes packed by [`pack`] (here or in another process); [`PackError::Corrupt`] when they
    /// are not a packed record. Reads the keys without building the record.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Self, PackError> {
        let keys = {
            let r = decode(&bytes)?;
            GraspKeys {
                object: r.object.to_owned(),
                part: r.part.to_owned(),
                style: r.style.to_owned(),
                seed: r.seed,
                index: r.index,
                validation: r.validation.as_ref().map(|v| ValidationKeys {
                    valid: v.valid,
                    q1: v.q1,
                    pen_mm: v.pen_mm,
                    spen_mm: v.spen_mm,
                    contact_fingers: owned(&v.contact_fingers),
                    caption: v.caption.to_owned(),
                }),
            }
        };
        Ok(Self { bytes, keys })
    }

    /// The packed bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The packed bytes, owned.
    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }

    /// The keys read out of the bytes.
    pub fn keys(&self) -> &GraspKeys {
        &self.keys
    }

    /// The record.
    pub fn record(&self) -> Result<GraspRecord, PackError> {
        unpack(&self.bytes)
    }

    /// The record's JSON text, appended to `out` (see [`write_json`]).
    pub fn write_json(&self, out: &mut Vec<u8>) -> Result<(), PackError> {
        write_json(&self.bytes, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A validated record as dexgrasp writes it, with awkward floats.
    fn record() -> GraspRecord {
        let joints = |offset: f64| -> BTreeMap<String, f64> {
            JOINTS[..22]
                .iter()
                .enumerate()
                .map(|(i, n)| ((*n).to_owned(), offset + (i as f64 * 0.7315).sin()))
                .collect()
        };
        let gravity = DIRECTIONS
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let r = GravityResult {
                    ok: i != 2,
                    translation_mm: i as f64 / 3.0,
                    rotation_deg: -(i as f64) * 1e-300,
                };
                ((*d).to_owned(), r)
            })
            .collect();
        GraspRecord {
            schema: 1,
            object: "mug".into(),
            part: "handle".into(),
            style: "wrap".into(),
            seed: u64::MAX,
            index: 4711,
            hand: "shadow_right".into(),
            object_transform: Some(ObjectTransform {
                scale: 0.123_456_789_012_345_67,
                translation: [1e-17, -0.0, 3.0],
            }),
            wrist: Wrist {
                translation: [0.01, -0.02, 0.3],
                quat_wxyz: [0.5, -0.5, 0.5, f64::MIN_POSITIVE],
            },
            joints: joints(0.0),
            energy: ENERGY_TERMS.iter().map(|n| ((*n).to_owned(), n.len() as f64 / 7.0)).collect(),
            config_hash: "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08".into(),
            validation: Some(Validation {
                valid: false,
                reasons: vec!["gravity_+z".into(), "penetration".into()],
                pen_mm: 1.25,
                spen_mm: 0.0,
                gravity,
                q1: 0.031_415_926_535_897_93,
                contact_fingers: vec!["thumb".into(), "index".into(), "palm".into()],
                touches_part: true,
                grasps_part: true,
                caption:
                    "Grasp the handle of the mug object, with contacts on thumb, index and palm"
                        .into(),
                pregrasp: joints(-0.1),
                squeeze: joints(0.1),
            }),
        }
    }

    /// Records to round-trip: the validated one, one with keys outside the dictionaries before,
    /// between and after theirs and odd values, one without validation, and a bare external one.
    fn cases() -> Vec<GraspRecord> {
        let validated = record();
        let mut odd = record();
        for key in ["a_first", "rh_FFJ1x", "rh_MFJ", "zz_last", ""] {
            odd.joints.insert(key.into(), f64::INFINITY);
        }
        odd.joints.remove("rh_FFJ3");
        odd.energy = BTreeMap::from([("custom_term".into(), -0.0), ("fc".into(), f64::MAX)]);
        let v = odd.validation.as_mut().unwrap();
        v.gravity.insert(
            "+w".into(),
            GravityResult { ok: true, translation_mm: 0.0, rotation_deg: 0.0 },
        );
        v.pregrasp.clear();
        v.caption = "quotes \" and \\ and \u{1f} and ünïcödé".into();
        odd.object_transform = None;
        odd.wrist.translation[1] = f64::NAN;
        odd.config_hash = "ABCDEF".into();
        let mut candidate = record();
        candidate.validation = None;
        candidate.energy.clear();
        candidate.config_hash = String::new();
        let line =
            r#"{"wrist":{"translation":[0,0,0.1],"quat_wxyz":[1,0,0,0]},"joints":{"rh_FFJ3":0.5}}"#;
        let bare: GraspRecord = serde_json::from_str(line).unwrap();
        let mut hashes = Vec::new();
        for hash in ["abc", "not hex", "00", "0"] {
            let mut r = record();
            r.config_hash = hash.into();
            hashes.push(r);
        }
        [vec![validated, odd, candidate, bare], hashes].concat()
    }

    #[test]
    fn records_come_back_equal() {
        for record in cases() {
            // Compared through Debug, which tells every value apart but also equates NaN with
            // NaN (their bits are `float_bits_survive_nan_included`'s business).
            let back = unpack(&pack(&record).unwrap()).unwrap();
            assert_eq!(format!("{back:?}"), format!("{record:?}"));
        }
    }

    #[test]
    fn json_of_a_packed_record_is_the_records_json() {
        for record in cases() {
            let mut json = Vec::new();
            write_json(&pack(&record).unwrap(), &mut json).unwrap();
            assert_eq!(String::from_utf8(json).unwrap(), serde_json::to_string(&record).unwrap());
        }
    }

    #[test]
    fn float_bits_survive_nan_included() {
        let mut record = record();
        let nan = f64::from_bits(0x7ff8_0000_dead_beef);
        record.joints.insert("rh_FFJ1".into(), nan);
        record.wrist.translation[0] = -0.0;
        let back = unpack(&pack(&record).unwrap()).unwrap();
        assert_eq!(back.joints["rh_FFJ1"].to_bits(), nan.to_bits());
        assert_eq!(back.wrist.translation[0].to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn a_validated_record_packs_to_under_two_fifths_of_its_json() {
        let record = record();
        let packed = pack(&record).unwrap().len();
        let json = serde_json::to_string(&record).unwrap().len();
        assert!(packed * 5 < json * 2, "packed {packed} bytes, JSON {json} bytes");
    }

    /// Encodings `pack` never writes are refused, so each record has one encoding.
    #[test]
    fn non_canonical_maps_and_hashes_are_corrupt() {
        let record = record();
        type Edit = dyn Fn(&mut PackedRecord<'_>);
        let encode = |edit: &Edit| {
            let bytes = pack(&record).unwrap();
            let mut packed = decode(&bytes).unwrap();
            edit(&mut packed);
            let mut out = vec![LAYOUT];
            out.extend(postcard::to_allocvec(&packed).unwrap());
            out
        };
        let edits: [(&str, &Edit); 6] = [
            ("unsorted", &|p| p.joints.other = vec![("zz", 1.0), ("aa", 2.0)]),
            ("repeated", &|p| p.joints.other = vec![("aa", 1.0), ("aa", 2.0)]),
            ("dictionary key by name", &|p| p.energy.other = vec![("fc", 1.0)]),
            ("bit outside", &|p| p.energy.known |= 1 << 40),
            ("missing value", &|p| {
                p.joints.values.pop();
            }),
            ("hex as text", &|p| p.config_hash = PackedText::Plain("abcd")),
        ];
        for (what, edit) in edits {
            let bytes = encode(edit);
            assert!(matches!(unpack(&bytes), Err(PackError::Corrupt(_))), "{what}");
            assert!(matches!(write_json(&bytes, &mut Vec::new()), Err(PackError::Corrupt(_))));
        }
        // The unedited re-encoding is accepted: the edits, not the test's encoder, are refused.
        assert_eq!(unpack(&encode(&|_| {})).unwrap(), record);
    }

    #[test]
    fn dictionaries_are_sorted_distinct_and_plain() {
        for dictionary in [&JOINTS[..], &ENERGY_TERMS[..], &DIRECTIONS[..]] {
            assert!(dictionary.windows(2).all(|w| w[0] < w[1]), "{dictionary:?}");
            // Written into JSON as literals (`json.rs`): nothing to escape.
            for name in dictionary {
                assert!(name.bytes().all(|b| b.is_ascii_graphic() && b != b'"' && b != b'\\'));
            }
        }
    }

    #[test]
    fn bytes_that_are_not_a_packed_record_are_corrupt_not_a_panic() {
        let packed = pack(&record()).unwrap();
        let mut cases: Vec<Vec<u8>> = vec![
            Vec::new(),
            vec![LAYOUT],
            vec![LAYOUT + 1],
            b"{\"wrist\":{}}".to_vec(),
            [&packed[..], &[0]].concat(),
        ];
        // Every truncation, and every single-byte corruption of the header and first fields.
        cases.extend((0..packed.len()).map(|n| packed[..n].to_vec()));
        for at in 1..packed.len().min(200) {
            for flip in [0x01u8, 0x80, 0xff] {
                let mut bad = packed.clone();
                bad[at] ^= flip;
                cases.push(bad);
            }
        }
        let mut corrupt = 0;
        for bytes in &cases {
            match unpack(bytes) {
                Err(PackError::Corrupt(_)) => corrupt += 1,
                Err(other) => panic!("unexpected error {other}"),
                // A flipped float, string or varint byte can still be a record (postcard
                // accepts some overlong varints); both read paths must agree on it.
                Ok(record) => {
                    let mut json = Vec::new();
                    write_json(bytes, &mut json).unwrap();
                    assert_eq!(json, serde_json::to_vec(&record).unwrap());
                }
            }
        }
        assert!(corrupt >= packed.len() + 5, "{corrupt} of {} cases rejected", cases.len());
    }

    #[test]
    fn a_packed_grasp_carries_the_keys_of_its_record() {
        for record in cases() {
            let grasp = PackedGrasp::from_bytes(pack(&record).unwrap()).unwrap();
            let keys = grasp.keys();
            assert_eq!(
                (&keys.object, &keys.part, &keys.style, keys.seed, keys.index),
                (&record.object, &record.part, &record.style, record.seed, record.index)
            );
            match (&keys.validation, &record.validation) {
                (None, None) => {}
                (Some(k), Some(v)) => {
                    assert_eq!(
                        (k.valid, &k.contact_fingers, &k.caption),
                        (v.valid, &v.contact_fingers, &v.caption)
                    );
                    let bits = |x: f64| x.to_bits();
                    assert_eq!(
                        [bits(k.q1), bits(k.pen_mm), bits(k.spen_mm)],
                        [bits(v.q1), bits(v.pen_mm), bits(v.spen_mm)]
                    );
                }
                (k, v) => panic!("keys {k:?} for validation {v:?}"),
            }
            assert_eq!(format!("{:?}", grasp.record().unwrap()), format!("{record:?}"));
            assert_eq!(grasp, PackedGrasp::pack(&record).unwrap());
        }
    }

    #[test]
    fn bytes_from_elsewhere_that_are_not_a_packed_record_make_no_packed_grasp() {
        let packed = pack(&record()).unwrap();
        for bad in [Vec::new(), packed[..packed.len() - 1].to_vec(), [&packed[..], &[7]].concat()] {
            assert!(matches!(PackedGrasp::from_bytes(bad), Err(PackError::Corrupt(_))));
        }
    }
}
