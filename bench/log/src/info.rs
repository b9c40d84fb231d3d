//! The summary of a log for `bench info`: its MCAP summary section (read from the end of the
//! file, without reading the data).

use std::collections::BTreeSet;
use std::fmt;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{io_err, LogError};
use crate::open::{open_mcap, read_summary_section};

/// One channel of [`McapSummary`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ChannelSummary {
    pub id: u16,
    pub topic: String,
    pub schema: String,
    pub message_encoding: String,
    pub messages: u64,
}

/// The MCAP summary section of a file (read from its end, without reading the data).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct McapSummary {
    pub path: PathBuf,
    pub file_bytes: u64,
    pub messages: u64,
    pub channels: Vec<ChannelSummary>,
    pub chunks: u32,
    pub attachments: u32,
    pub metadata: u32,
    pub start_ns: u64,
    pub end_ns: u64,
    pub compression: Vec<String>,
    pub compressed_bytes: u64,
    pub uncompressed_bytes: u64,
}

impl fmt::Display for McapSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "file:        {}", self.path.display())?;
        writeln!(
            f,
            "size:        {} bytes ({:.2} MiB)",
            self.file_bytes,
            self.file_bytes as f64 / 1048576.0
        )?;
        writeln!(
            f,
            "time:        {:.3} s .. {:.3} s ({:.3} s)",
            self.start_ns as f64 * 1e-9,
            self.end_ns as f64 * 1e-9,
            self.end_ns.saturating_sub(self.start_ns) as f64 * 1e-9
        )?;
        writeln!(f, "messages:    {}", self.messages)?;
        let ratio = if self.compressed_bytes > 0 {
            self.uncompressed_bytes as f64 / self.compressed_bytes as f64
        } else {
            0.0
        };
        writeln!(
            f,
            "chunks:      {} ({}; {} -> {} bytes, {ratio:.2}x)",
            self.chunks,
            self.compression.join(", "),
            self.uncompressed_bytes,
            self.compressed_bytes
        )?;
        writeln!(f, "attachments: {}", self.attachments)?;
        writeln!(f, "metadata:    {}", self.metadata)?;
        writeln!(f, "channels:")?;
        for c in &self.channels {
            writeln!(
                f,
                "  ({}) {:<10} {:>9} msgs  {} [{}]",
                c.id, c.topic, c.messages, c.schema, c.message_encoding
            )?;
        }
        Ok(())
    }
}

/// The footer's record at the end of an intact file: opcode (1), length (8), summary_start (8),
/// summary_offset_start (8), summary_crc (4), then the 8-byte magic.
const FOOTER_RECORD: u64 = 1 + 8 + 20;
const MAGIC_LEN: u64 = 8;

/// Checks the summary section's CRC32 against the footer's (as `read_run` does while it reads
/// the whole file): every byte from the summary's start through the footer's
/// summary_offset_start. A footer CRC of 0 means none was written (MCAP's convention).
pub(crate) fn check_summary_crc(file: &mut File, len: u64, path: &Path) -> Result<(), LogError> {
    let corrupt = |detail: String| LogError::Corrupt {
        path: path.to_path_buf(),
        detail,
    };
    let Some(footer_at) = len.checked_sub(MAGIC_LEN + FOOTER_RECORD) else {
        return Err(corrupt("the file is too short for an MCAP footer".into()));
    };
    let mut footer = [0u8; FOOTER_RECORD as usize];
    file.seek(SeekFrom::Start(footer_at))
        .and_then(|_| file.read_exact(&mut footer))
        .map_err(io_err(path, "reading the footer"))?;
    let u64_at = |i: usize| u64::from_le_bytes(footer[i..i + 8].try_into().unwrap_or([0; 8]));
    let summary_start = u64_at(9);
    let crc = u32::from_le_bytes(footer[25..29].try_into().unwrap_or([0; 4]));
    if summary_start == 0 || crc == 0 {
        return Ok(());
    }
    let covered_end = footer_at + 25;
    if summary_start > footer_at {
        return Err(corrupt(format!(
            "the footer's summary start {summary_start} is beyond the footer at {footer_at}"
        )));
    }
    file.seek(SeekFrom::Start(summary_start))
        .map_err(io_err(path, "seeking in the log"))?;
    let mut hasher = crc32fast::Hasher::new();
    let mut left = covered_end - summary_start;
    let mut buf = vec![0u8; 64 * 1024];
    while left > 0 {
        let n = left.min(buf.len() as u64) as usize;
        file.read_exact(&mut buf[..n])
            .map_err(io_err(path, "reading the summary section"))?;
        hasher.update(&buf[..n]);
        left -= n as u64;
    }
    let got = hasher.finalize();
    if got != crc {
        return Err(corrupt(format!(
            "the summary section's CRC32 is {got:#010x}, the footer says {crc:#010x}: the summary is damaged"
        )));
    }
    Ok(())
}

/// Reads only the summary section (footer, statistics, channels, chunk indexes) of an MCAP
/// file: its channels, message counts and size. Fails on a file without a summary section
/// (a truncated or unfinished log: [`read_run`](crate::read_run) reads its readable prefix).
pub fn summary_counts(path: &Path) -> Result<McapSummary, LogError> {
    let (mut file, len, intact) = open_mcap(path)?;
    if !intact {
        return Err(LogError::Truncated {
            path: path.to_path_buf(),
            detail: "the file does not end with the MCAP magic: it has no summary section (read_run reads its readable prefix)".into(),
        });
    }
    check_summary_crc(&mut file, len, path)?;
    let Some(s) = read_summary_section(&mut file, len, path)? else {
        return Err(LogError::Truncated {
            path: path.to_path_buf(),
            detail: "the file has no summary section".into(),
        });
    };
    let stats = s.stats.clone().unwrap_or_default();
    let mut channels: Vec<ChannelSummary> = s
        .channels
        .values()
        .map(|c| ChannelSummary {
            id: c.id,
            topic: c.topic.clone(),
            schema: c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            message_encoding: c.message_encoding.clone(),
            messages: stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0),
        })
        .collect();
    channels.sort_by_key(|c| c.id);
    let compression: BTreeSet<String> = s
        .chunk_indexes
        .iter()
        .map(|c| {
            if c.compression.is_empty() {
                "none".to_string()
            } else {
                c.compression.clone()
            }
        })
        .collect();
    Ok(McapSummary {
        path: path.to_path_buf(),
        file_bytes: len,
        messages: stats.message_count,
        channels,
        chunks: stats.chunk_count,
        attachments: stats.attachment_count,
        metadata: stats.metadata_count,
        start_ns: stats.message_start_time,
        end_ns: stats.message_end_time,
        compression: compression.into_iter().collect(),
        compressed_bytes: s.chunk_indexes.iter().map(|c| c.compressed_size).sum(),
        uncompressed_bytes: s.chunk_indexes.iter().map(|c| c.uncompressed_size).sum(),
    })
}
