//! Campaigns that outgrow one machine: `verify --shard K/N` flies the K-th of N disjoint,
//! contiguous seed ranges of a campaign and writes, with the shard's own summary, every run's
//! figures exactly (each number as JSON writes it, shortest round-trip; non-finite ones as
//! text); `verify --merge FILES` checks the shards form one whole campaign (same spec, same
//! campaign, every part exactly once) and prints the summary one run would have printed, the
//! statistics recomputed from the same figures in the same seed order, so bit for bit equal.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::verify_cmd::RunSummary;

/// The largest shard file `--merge` reads, bytes (a million runs are about 250 MB).
pub const MAX_SHARD_BYTES: u64 = 1 << 30;

/// `--shard K/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based part.
    pub index: u64,
    /// Parts in the campaign.
    pub count: u64,
}

impl Shard {
    /// Parses `K/N` (1 <= K <= N).
    pub fn parse(text: &str) -> Result<Shard, String> {
        let bad = || format!("--shard: found {text:?}, expected K/N with 1 <= K <= N (e.g. 2/8)");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse::<u64>().map_err(|_| bad())?,
            n.trim().parse::<u64>().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The offsets `[start, end)` of this part among `runs` runs: contiguous parts whose sizes
    /// differ by at most one.
    pub fn range(&self, runs: u64) -> (u64, u64) {
        let at = |k: u64| (u128::from(k) * u128::from(runs) / u128::from(self.count)) as u64;
        (at(self.index - 1), at(self.index))
    }
}

/// What a shard file says about the campaign it belongs to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// This part.
    pub shard: Shard,
    /// Runs in the whole campaign.
    pub campaign_runs: u64,
    /// First seed of the whole campaign.
    pub campaign_seed: u64,
    /// SHA-256 of the spec's text: every shard must fly the same spec.
    pub spec_sha256: String,
    /// `--estimated`'s position source, or `None` on the true state.
    pub position_source: Option<String>,
}

/// A shard file: its part's summary (as `verify --json` prints it), what campaign it belongs
/// to, and every run's figures.
#[derive(Debug, Serialize, Deserialize)]
pub struct ShardFile {
    /// Spec `name`.
    pub airframe: String,
    /// The campaign and the part.
    pub shard: ShardInfo,
    /// Worker threads the part used.
    pub jobs: usize,
    /// Wall-clock time of the part, s.
    pub elapsed_s: f64,
    /// Every run of the part, in seed order.
    pub results: Vec<RunRecord>,
}

/// One run, every figure exact.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    seed: u64,
    max_position_error_m: Float,
    max_tilt_deg: Float,
    envelope_ok: bool,
    estimation: Option<EstimationRecord>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct EstimationRecord {
    attitude_error_rms_deg: Float,
    attitude_error_max_deg: Float,
    tilt_error_rms_deg: Float,
    position_error_rms_m: Float,
    velocity_error_rms_m_s: Float,
    gyro_bias_error_rad_s: Float,
    rejected_samples: u64,
    nees_within_95_fraction: Float,
    longest_dead_reckoning_s: Float,
    final_status_flags: u32,
}

/// An f64 as JSON holds it: a number when finite (serde_json writes the shortest text that
/// reads back to the same bits), else `"nan"`, `"inf"` or `"-inf"`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Float(f64);

impl Serialize for Float {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0 {
            x if x.is_finite() => s.serialize_f64(x),
            x if x.is_nan() => s.serialize_str("nan"),
            x if x > 0.0 => s.serialize_str("inf"),
            _ => s.serialize_str("-inf"),
        }
    }
}

impl<'de> Deserialize<'de> for Float {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Number(f64),
            Text(String),
        }
        match Raw::deserialize(d)? {
            Raw::Number(x) => Ok(Float(x)),
            Raw::Text(t) => match t.as_str() {
                "nan" => Ok(Float(f64::NAN)),
                "inf" => Ok(Float(f64::INFINITY)),
                "-inf" => Ok(Float(f64::NEG_INFINITY)),
                other => Err(serde::de::Error::custom(format!(
                    "found {other:?}, expected a number, \"nan\", \"inf\" or \"-inf\""
                ))),
            },
        }
    }
}

impl From<&RunSummary> for RunRecord {
    fn from(r: &RunSummary) -> Self {
        RunRecord {
            seed: r.seed,
            max_position_error_m: Float(r.max_position_error_m),
            max_tilt_deg: Float(r.max_tilt_deg),
            envelope_ok: r.envelope_ok,
            estimation: r.estimation.map(|e| EstimationRecord {
                attitude_error_rms_deg: Float(e.attitude_error_rms_deg),
                attitude_error_max_deg: Float(e.attitude_error_max_deg),
                tilt_error_rms_deg: Float(e.tilt_error_rms_deg),
                position_error_rms_m: Float(e.position_error_rms_m),
                velocity_error_rms_m_s: Float(e.velocity_error_rms_m_s),
                gyro_bias_error_rad_s: Float(e.gyro_bias_error_rad_s),
                rejected_samples: e.rejected_samples,
                nees_within_95_fraction: Float(e.nees_within_95_fraction),
                longest_dead_reckoning_s: Float(e.longest_dead_reckoning_s),
                final_status_flags: e.final_status_flags,
            }),
        }
    }
}

impl From<&RunRecord> for RunSummary {
    fn from(r: &RunRecord) -> Self {
        RunSummary {
            seed: r.seed,
            max_position_error_m: r.max_position_error_m.0,
            max_tilt_deg: r.max_tilt_deg.0,
            envelope_ok: r.envelope_ok,
            estimation: r
                .estimation
                .as_ref()
                .map(|e| synth::verify::EstimationMetrics {
                    attitude_error_rms_deg: e.attitude_error_rms_deg.0,
                    attitude_error_max_deg: e.attitude_error_max_deg.0,
                    tilt_error_rms_deg: e.tilt_error_rms_deg.0,
                    position_error_rms_m: e.position_error_rms_m.0,
                    velocity_error_rms_m_s: e.velocity_error_rms_m_s.0,
                    gyro_bias_error_rad_s: e.gyro_bias_error_rad_s.0,
                    rejected_samples: e.rejected_samples,
                    nees_within_95_fraction: e.nees_within_95_fraction.0,
                    longest_dead_reckoning_s: e.longest_dead_reckoning_s.0,
                    final_status_flags: e.final_status_flags,
                }),
        }
    }
}

/// The shards, read and checked to form one whole campaign.
#[derive(Debug)]
pub struct Merged {
    /// Spec `name`.
    pub airframe: String,
    /// Runs in the campaign.
    pub runs: u64,
    /// Its first seed.
    pub seed: u64,
    /// Total worker threads over the shards.
    pub jobs: usize,
    /// Total wall-clock time over the shards, s.
    pub elapsed_s: f64,
    /// `--estimated`'s position source.
    pub position_source: Option<String>,
    /// Every run, in seed order.
    pub results: Vec<RunSummary>,
}

/// Reads the shard files and checks that they are the parts of one campaign, each exactly
/// once; the error names the file and what was expected.
pub fn merge(files: &[PathBuf]) -> Result<Merged, String> {
    let mut shards: Vec<(PathBuf, ShardFile)> = Vec::with_capacity(files.len());
    for f in files {
        shards.push((f.clone(), read(f)?));
    }
    let Some((first_path, first)) = shards.first() else {
        return Err("--merge: expected at least one shard file".into());
    };
    let reference = first.shard.clone();
    let count = reference.shard.count;
    if count != files.len() as u64 {
        return Err(format!(
            "--merge: {} is part {} of {count}, but {} file{} given; expected all {count} parts, each once",
            first_path.display(),
            reference.shard.index,
            files.len(),
            if files.len() == 1 { " was" } else { "s were" }
        ));
    }
    let mut seen = vec![None::<&Path>; count as usize];
    for (path, s) in &shards {
        let same = s.shard.campaign_runs == reference.campaign_runs
            && s.shard.campaign_seed == reference.campaign_seed
            && s.shard.spec_sha256 == reference.spec_sha256
            && s.shard.position_source == reference.position_source
            && s.shard.shard.count == count
            && s.airframe == first.airframe;
        if !same {
            return Err(format!(
                "--merge: {} is from another campaign than {} (expected spec {} sha256 {}, {} runs from seed {}, position source {:?}, {count} parts)",
                path.display(),
                first_path.display(),
                first.airframe,
                reference.spec_sha256,
                reference.campaign_runs,
                reference.campaign_seed,
                reference.position_source
            ));
        }
        let k = s.shard.shard.index;
        let slot = k
            .checked_sub(1)
            .and_then(|i| seen.get_mut(i as usize))
            .ok_or_else(|| {
                format!(
                    "--merge: {}: part {k} of {count} does not exist",
                    path.display()
                )
            })?;
        if let Some(other) = slot {
            return Err(format!(
                "--merge: {} and {} are both part {k} of {count}; expected each part once",
                other.display(),
                path.display()
            ));
        }
        *slot = Some(path);
        let (start, end) = s.shard.shard.range(reference.campaign_runs);
        let expected: Vec<u64> = (start..end).map(|o| reference.campaign_seed + o).collect();
        let got: Vec<u64> = s.results.iter().map(|r| r.seed).collect();
        if got != expected {
            return Err(format!(
                "--merge: {}: part {k} of {count} must hold the runs of seeds {} to {} in order; it holds {} runs{}",
                path.display(),
                reference.campaign_seed + start,
                (reference.campaign_seed + end).saturating_sub(1),
                got.len(),
                got.first()
                    .map(|s| format!(" from seed {s}"))
                    .unwrap_or_default()
            ));
        }
    }
    let airframe = first.airframe.clone();
    shards.sort_by_key(|(_, s)| s.shard.shard.index);
    Ok(Merged {
        airframe,
        runs: reference.campaign_runs,
        seed: reference.campaign_seed,
        jobs: shards.iter().map(|(_, s)| s.jobs).sum(),
        elapsed_s: shards.iter().map(|(_, s)| s.elapsed_s).sum(),
        position_source: reference.position_source.clone(),
        results: shards
            .iter()
            .flat_map(|(_, s)| s.results.iter().map(RunSummary::from))
            .collect(),
    })
}

fn read(path: &Path) -> Result<ShardFile, String> {
    let bytes = synth::spec::read::read_bounded(path, MAX_SHARD_BYTES, "1 GiB")
        .map_err(|e| format!("--merge: {}: {e}", path.display()))?;
    serde_json::from_slice(&bytes).map_err(|e| {
        format!(
            "--merge: {}:{}:{}: {e}; expected a shard file written by `rotorgen verify --shard K/N --json`",
            path.display(),
            e.line(),
            e.column()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_are_disjoint_contiguous_and_cover_the_campaign() {
        for runs in [1u64, 7, 100, 1_000_003] {
            for count in 1..=9u64.min(runs) {
                let mut next = 0;
                for index in 1..=count {
                    let (start, end) = Shard { index, count }.range(runs);
                    assert_eq!(start, next, "{runs} runs, {index}/{count}");
                    assert!(end > start, "{runs} runs, {index}/{count} is empty");
                    next = end;
                }
                assert_eq!(next, runs);
            }
        }
    }

    #[test]
    fn shard_arguments_parse_and_bad_ones_say_what_was_expected() {
        assert_eq!(Shard::parse("2/8"), Ok(Shard { index: 2, count: 8 }));
        for bad in ["0/4", "5/4", "4", "a/b", "1/0", "-1/4"] {
            let e = Shard::parse(bad).expect_err(bad);
            assert!(e.contains("expected K/N"), "{e}");
        }
    }

    #[test]
    fn non_finite_figures_round_trip_exactly() {
        for x in [
            0.1 + 0.2,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e-300,
            5e-324,
        ] {
            let text = serde_json::to_string(&Float(x)).expect("serialises");
            let back: Float = serde_json::from_str(&text).expect("reads back");
            assert!(
                back.0.to_bits() == x.to_bits() || (x.is_nan() && back.0.is_nan()),
                "{x} -> {text}"
            );
        }
    }
}
