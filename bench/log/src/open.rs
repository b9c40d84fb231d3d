//! Opening an MCAP file: the magic bytes at both ends, reads that retry when interrupted, and
//! the summary section of an intact file. The reader ([`crate::read`]) and the summary of a log
//! ([`crate::summary`]) both start here.

use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::Path;

use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use crate::error::{io_err, LogError};

pub(super) fn read_retry(f: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match f.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            r => return r,
        }
    }
}

fn read_up_to(f: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match read_retry(f, &mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Checks the first bytes; returns (file length, whether the file ends with the MCAP magic).
pub(super) fn open_mcap(path: &Path) -> Result<(File, u64, bool), LogError> {
    let mut file = File::open(path).map_err(io_err(path, "opening the log"))?;
    let len = file
        .metadata()
        .map_err(io_err(path, "reading the file size"))?
        .len();
    let mut head = [0u8; 8];
    let n = read_up_to(&mut file, &mut head).map_err(io_err(path, "reading the log"))?;
    let magic = mcap::MAGIC;
    if n == 0 {
        return Err(LogError::NotMcap {
            path: path.to_path_buf(),
            detail: "the file is empty".into(),
        });
    }
    if head[..n] != magic[..n] {
        let shown: String = head[..n]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect::<Vec<_>>()
            .join(" ");
        return Err(LogError::NotMcap {
            path: path.to_path_buf(),
            detail: format!("it does not start with the MCAP magic bytes (it starts with {shown})"),
        });
    }
    if n < 8 {
        return Err(LogError::Truncated {
            path: path.to_path_buf(),
            detail: format!("the file ends at byte {n}, inside the MCAP magic: nothing to read"),
        });
    }
    let mut intact = false;
    if len >= 16 {
        let mut tail = [0u8; 8];
        file.seek(SeekFrom::End(-8))
            .map_err(io_err(path, "seeking in the log"))?;
        let k = read_up_to(&mut file, &mut tail).map_err(io_err(path, "reading the log"))?;
        intact = k == 8 && tail[..] == magic[..];
    }
    file.seek(SeekFrom::Start(0))
        .map_err(io_err(path, "seeking in the log"))?;
    Ok((file, len, intact))
}

/// The summary section of an intact file (seeks from its end).
pub(super) fn read_summary_section(
    file: &mut File,
    len: u64,
    path: &Path,
) -> Result<Option<mcap::Summary>, LogError> {
    let mut r =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(len));
    while let Some(ev) = r.next_event() {
        match ev.map_err(|e| LogError::Corrupt {
            path: path.to_path_buf(),
            detail: format!("reading the summary section: {e}"),
        })? {
            SummaryReadEvent::ReadRequest(n) => {
                let k = read_retry(file, r.insert(n)).map_err(io_err(path, "reading the log"))?;
                r.notify_read(k);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).map_err(io_err(path, "seeking in the log"))?;
                r.notify_seeked(pos);
            }
        }
    }
    Ok(r.finish())
}
