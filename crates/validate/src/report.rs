//! The validation report, in the shape of the paper's dataset table (DexVLG Table 1): per
//! object/part/style, the number of valid grasps, mean Pen and SPen (mm) and mean Q1 of the valid
//! grasps, the yield, per-direction pass rates and rejection counts.

use std::collections::BTreeMap;
use std::fmt;

use dexgrasp_format::GraspRecord;
use serde::{Deserialize, Serialize};

/// One row of the report: all candidates of one object, part and style.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupReport {
    /// Object category.
    pub object: String,
    /// Part name.
    pub part: String,
    /// Grasp style (`wrap`, `pinch`, or empty for records without one).
    pub style: String,
    /// Number of validated candidates.
    pub candidates: usize,
    /// Number of valid grasps.
    pub valid: usize,
    /// `valid / candidates` (0 when there are no candidates).
    pub yield_fraction: f64,
    /// Mean penetration of the valid grasps, mm (`None` without valid grasps).
    pub mean_pen_mm: Option<f64>,
    /// Mean self-penetration of the valid grasps, mm.
    pub mean_spen_mm: Option<f64>,
    /// Mean Q1 of the valid grasps.
    pub mean_q1: Option<f64>,
    /// Fraction of the valid grasps that touch the target part (PTA).
    pub touch_fraction: Option<f64>,
    /// Fraction of the valid grasps that grasp the target part (PGA).
    pub grasp_fraction: Option<f64>,
    /// Per direction (`+x`, …): how many candidates were simulated and how many passed.
    pub directions: BTreeMap<String, DirectionCount>,
    /// Rejection counts by reason code (a candidate can have several reasons).
    pub rejections: BTreeMap<String, usize>,
}

/// Pass counts of one push direction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DirectionCount {
    /// Candidates that passed this direction.
    pub passed: usize,
    /// Candidates simulated in this direction.
    pub simulated: usize,
}

/// The whole report: one row per object/part/style, in first-seen order, plus the total.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Rows, in the order their first record appeared.
    pub groups: Vec<GroupReport>,
    /// All candidates together (object, part and style set to `all`).
    pub total: GroupReport,
}

#[derive(Default)]
struct Accumulator {
    candidates: usize,
    valid: usize,
    pen: f64,
    spen: f64,
    q1: f64,
    touches: usize,
    grasps: usize,
    directions: BTreeMap<String, DirectionCount>,
    rejections: BTreeMap<String, usize>,
}

impl Accumulator {
    fn add(&mut self, record: &GraspRecord) {
        let Some(v) = &record.validation else { return };
        self.candidates += 1;
        if v.valid {
            self.valid += 1;
            self.pen += v.pen_mm;
            self.spen += v.spen_mm;
            self.q1 += v.q1;
            self.touches += usize::from(v.touches_part);
            self.grasps += usize::from(v.grasps_part);
        }
        for (direction, result) in &v.gravity {
            let entry = self.directions.entry(direction.clone()).or_default();
            entry.passed += usize::from(result.ok);
            entry.simulated += 1;
        }
        for reason in &v.reasons {
            *self.rejections.entry(reason.clone()).or_default() += 1;
        }
    }

    fn finish(self, object: &str, part: &str, style: &str) -> GroupReport {
        let mean = |sum: f64| (self.valid > 0).then(|| sum / self.valid as f64);
        GroupReport {
            object: object.to_owned(),
            part: part.to_owned(),
            style: style.to_owned(),
            candidates: self.candidates,
            valid: self.valid,
            yield_fraction: if self.candidates > 0 {
                self.valid as f64 / self.candidates as f64
            } else {
                0.0
            },
            mean_pen_mm: mean(self.pen),
            mean_spen_mm: mean(self.spen),
            mean_q1: mean(self.q1),
            touch_fraction: mean(self.touches as f64),
            grasp_fraction: mean(self.grasps as f64),
            directions: self.directions,
            rejections: self.rejections,
        }
    }
}

impl Report {
    /// Aggregates validated records (records without a `validation` are skipped).
    pub fn from_records(records: &[GraspRecord]) -> Report {
        let mut keys: Vec<(String, String, String)> = Vec::new();
        let mut groups: BTreeMap<(String, String, String), Accumulator> = BTreeMap::new();
        let mut total = Accumulator::default();
        for record in records.iter().filter(|r| r.validation.is_some()) {
            let key = (record.object.clone(), record.part.clone(), record.style.clone());
            if !groups.contains_key(&key) {
                keys.push(key.clone());
            }
            groups.entry(key).or_default().add(record);
            total.add(record);
        }
        let groups = keys
            .into_iter()
            .filter_map(|key| {
                let acc = groups.remove(&key)?;
                Some(acc.finish(&key.0, &key.1, &key.2))
            })
            .collect();
        Report { groups, total: total.finish("all", "all", "all") }
    }
}

fn opt(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "-".to_owned(), |v| format!("{v:.digits$}"))
}

impl fmt::Display for GroupReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let passes: Vec<String> = crate::sim::DIRECTIONS
            .iter()
            .map(|(d, _)| match self.directions.get(*d) {
                Some(c) if c.simulated > 0 => {
                    format!("{:.0}", 100.0 * c.passed as f64 / c.simulated as f64)
                }
                _ => "-".to_owned(),
            })
            .collect();
        write!(
            f,
            "{:<10} {:<12} {:<6} {:>6} {:>6} {:>6.1}% {:>7} {:>7} {:>7}  {}",
            self.object,
            self.part,
            self.style,
            self.candidates,
            self.valid,
            100.0 * self.yield_fraction,
            opt(self.mean_pen_mm, 2),
            opt(self.mean_spen_mm, 2),
            opt(self.mean_q1, 3),
            passes.join("/"),
        )
    }
}

impl fmt::Display for Report {
    /// A plain-text table; the last line lists the rejection counts of all candidates.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<10} {:<12} {:<6} {:>6} {:>6} {:>7} {:>7} {:>7} {:>7}  gravity pass % (-x/+x/-y/+y/-z/+z)",
            "object",
            "part",
            "style",
            "cands",
            "valid",
            "yield",
            "pen_mm",
            "spen_mm",
            "q1",
        )?;
        for group in &self.groups {
            writeln!(f, "{group}")?;
        }
        writeln!(f, "{}", self.total)?;
        let rejections: Vec<String> =
            self.total.rejections.iter().map(|(reason, n)| format!("{reason}: {n}")).collect();
        write!(
            f,
            "rejections: {}",
            if rejections.is_empty() { "none".to_owned() } else { rejections.join(", ") }
        )
    }
}
