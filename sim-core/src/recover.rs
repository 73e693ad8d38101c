//! `saa-sim recover`: a telemetry file whose run was killed hard (SIGKILL, the
//! OOM killer, a power cut) ends inside a chunk and has no summary section,
//! so indexed readers refuse it. Every chunk closed before that is whole (the
//! writer closes one per second of simulation time); this reads them in order
//! and writes them again as a complete, indexed MCAP.

use crate::error::{Result, SimError};
use mcap::records::Record;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// What a recovery kept.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Recovered {
    pub path: PathBuf,
    pub messages: u64,
    /// Log time of the first and the last message kept, ns of simulation time.
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
    /// The input was already complete (it had its data-end record).
    pub input_complete: bool,
    /// Why reading the input stopped before its end, when it did.
    pub stopped: Option<String>,
}

impl Recovered {
    /// The simulation time the kept messages span, s.
    pub fn span_s(&self) -> f64 {
        match (self.first_log_time_ns, self.last_log_time_ns) {
            (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
            _ => 0.0,
        }
    }
}

fn mcap_err(path: &Path, e: mcap::McapError) -> SimError {
    SimError::Telemetry(format!("{}: {e}", path.display()))
}

/// Reads `input` up to its first damaged record and writes what came before
/// to `output` (a new file; never the input itself).
pub fn recover(input: &Path, output: &Path) -> Result<Recovered> {
    if same_file(input, output) {
        return Err(SimError::Telemetry(format!("{}: recover writes a new file, not the input", output.display())));
    }
    let bytes = std::fs::read(input).map_err(|source| SimError::Io { path: input.to_owned(), source })?;
    let options = mcap::read::Options::IgnoreEndMagic;
    let records =
        mcap::read::ChunkFlattener::new_with_options(&bytes, options.into()).map_err(|e| mcap_err(input, e))?;
    let file = File::create(output).map_err(|source| SimError::Io { path: output.to_owned(), source })?;
    let mut writer = crate::telemetry::write_options(concat!("saa-hil ", env!("CARGO_PKG_VERSION"), " (recovered)"))
        .create(BufWriter::new(file))
        .map_err(|e| mcap_err(output, e))?;
    let mut kept = Recovered {
        path: output.to_owned(),
        messages: 0,
        first_log_time_ns: None,
        last_log_time_ns: None,
        input_complete: false,
        stopped: None,
    };
    for record in records {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                kept.stopped = Some(e.to_string());
                break;
            }
        };
        if copy_record(&mut writer, record, &mut kept).map_err(|e| mcap_err(output, e))? == Copied::DataEnd {
            kept.input_complete = true;
            break;
        }
    }
    writer.finish().map_err(|e| mcap_err(output, e))?;
    Ok(kept)
}

#[derive(Debug, PartialEq, Eq)]
enum Copied {
    Record,
    DataEnd,
}

fn copy_record<W: std::io::Write + std::io::Seek>(
    writer: &mut mcap::Writer<W>,
    record: Record<'_>,
    kept: &mut Recovered,
) -> mcap::McapResult<Copied> {
    match record {
        Record::Schema { header, data } => {
            writer.add_schema_with_id(header.id, &header.name, &header.encoding, &data)?;
        }
        Record::Channel(c) => {
            writer.add_channel_with_id(c.id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata)?;
        }
        Record::Message { header, data } => {
            writer.write_to_known_channel(&header, &data)?;
            kept.messages += 1;
            kept.first_log_time_ns = Some(kept.first_log_time_ns.map_or(header.log_time, |t| t.min(header.log_time)));
            kept.last_log_time_ns = Some(kept.last_log_time_ns.map_or(header.log_time, |t| t.max(header.log_time)));
        }
        Record::Metadata(m) => writer.write_metadata(&m)?,
        Record::Attachment { header, data, .. } => writer.attach(&mcap::Attachment {
            log_time: header.log_time,
            create_time: header.create_time,
            name: header.name,
            media_type: header.media_type,
            data,
        })?,
        Record::DataEnd(_) => return Ok(Copied::DataEnd),
        // The header is the writer's own; indexes and statistics it rebuilds.
        _ => {}
    }
    Ok(Copied::Record)
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// The default output next to the input: `telemetry.mcap` → `telemetry.recovered.mcap`.
pub fn default_output(input: &Path) -> PathBuf {
    let stem = input.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "telemetry".into());
    input.with_file_name(format!("{stem}.recovered.mcap"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::Telemetry;
    use saa_types::SimTime;
    use std::collections::BTreeMap;

    /// A log of `seconds` at 100 Hz, its last `cut_tail` bytes cut off as a crash would.
    fn crashed_log(dir: &Path, seconds: u64, cut_tail: usize) -> PathBuf {
        let path = dir.join("telemetry.mcap");
        let mut t = Telemetry::create(&path).unwrap();
        t.metadata("saa-hil.run", BTreeMap::from([("scenario".into(), "x".into())])).unwrap();
        for i in 0..seconds * 100 {
            let time = SimTime::new(i, 100);
            // Pseudo-random padding: chunks of some kB, as real telemetry compresses.
            let pad: String =
                (0..25).map(|k| format!("{:08x}", (i * 25 + k).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 32)).collect();
            t.write("/own/truth", time, &serde_json::json!({ "i": i, "pad": pad })).unwrap();
        }
        t.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - cut_tail]).unwrap();
        path
    }

    #[test]
    fn a_cut_file_gives_back_its_whole_chunks_in_a_complete_file() {
        let dir = tempfile::tempdir().unwrap();
        // Cutting 30 kB takes the summary and part of the last chunks.
        let input = crashed_log(dir.path(), 10, 30_000);
        assert!(crate::telemetry::read_log(&input).is_err(), "a cut file is not readable as it is");
        let out = default_output(&input);
        assert_eq!(out.file_name().unwrap(), "telemetry.recovered.mcap");
        let r = recover(&input, &out).unwrap();
        assert!(!r.input_complete && r.stopped.is_some(), "{r:?}");
        assert!(r.messages >= 500 && r.messages < 1000, "{r:?}");
        let back = crate::telemetry::read_log(&out).unwrap();
        assert_eq!(back.messages.len() as u64, r.messages);
        assert_eq!(back.metadata["scenario"], "x");
        // In order and without gaps: message i is the i-th.
        for (i, m) in back.messages.iter().enumerate() {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["i"], i as u64);
        }
    }

    #[test]
    fn a_whole_file_is_kept_whole_and_the_input_is_never_overwritten() {
        let dir = tempfile::tempdir().unwrap();
        let input = crashed_log(dir.path(), 3, 0);
        let r = recover(&input, &dir.path().join("copy.mcap")).unwrap();
        assert!(r.input_complete && r.stopped.is_none(), "{r:?}");
        assert_eq!(r.messages, 300);
        assert!((r.span_s() - 2.99).abs() < 1e-9);
        assert!(recover(&input, &input).is_err());
        assert_eq!(crate::telemetry::read_log(&input).unwrap().messages.len(), 300);
    }
}
