//! CSV tables streamed to a file (atomically: it appears only when finished) or to stdout. The
//! columns are the caller's (a sweep's rows are laid out by `app::rows`).

use super::AtomicFile;
use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// FNV-1a, 64 bits, of a byte stream: the rows hash of a sweep's configuration
/// (`app::sweep::rows_hash`), and the file print of sidecars written before [`Xxh64`] (still
/// checked).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fnv1a(pub u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// XXH64 (seed 0) of a byte stream, fed in pieces of any length: the fingerprint by which a
/// sidecar names its rows' file (`xxhsum -H64 FILE` prints the same digest). It replaced
/// FNV-1a there, whose one multiply per byte in a chain cost a sweep's writer about 1.6 ns a
/// byte (a quarter of a microsecond per CSV row); this one takes 8 bytes per round on four
/// independent lanes.
#[derive(Clone, Debug)]
pub struct Xxh64 {
    acc: [u64; 4],
    /// Bytes not yet in a 32-byte stripe.
    buf: [u8; 32],
    nbuf: usize,
    total: u64,
}

const P1: u64 = 0x9E37_79B1_85EB_CA87;
const P2: u64 = 0xC2B2_AE3D_27D4_EB4F;
const P3: u64 = 0x1656_67B1_9E37_79F9;
const P4: u64 = 0x85EB_CA77_C2B2_AE63;
const P5: u64 = 0x27D4_EB2F_1656_67C5;

#[inline(always)]
fn xxh_round(acc: u64, lane: u64) -> u64 {
    acc.wrapping_add(lane.wrapping_mul(P2))
        .rotate_left(31)
        .wrapping_mul(P1)
}

#[inline(always)]
fn le64(b: &[u8]) -> u64 {
    u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
}

impl Default for Xxh64 {
    fn default() -> Self {
        Xxh64 {
            acc: [P1.wrapping_add(P2), P2, 0, 0u64.wrapping_sub(P1)],
            buf: [0; 32],
            nbuf: 0,
            total: 0,
        }
    }
}

impl Xxh64 {
    #[inline(always)]
    fn stripe(acc: &mut [u64; 4], s: &[u8]) {
        for (i, a) in acc.iter_mut().enumerate() {
            *a = xxh_round(*a, le64(&s[8 * i..]));
        }
    }

    pub fn update(&mut self, mut bytes: &[u8]) {
        self.total += bytes.len() as u64;
        if self.nbuf > 0 {
            let k = (32 - self.nbuf).min(bytes.len());
            self.buf[self.nbuf..self.nbuf + k].copy_from_slice(&bytes[..k]);
            self.nbuf += k;
            bytes = &bytes[k..];
            if self.nbuf < 32 {
                return;
            }
            let b = self.buf;
            Self::stripe(&mut self.acc, &b);
            self.nbuf = 0;
        }
        let mut chunks = bytes.chunks_exact(32);
        for s in &mut chunks {
            Self::stripe(&mut self.acc, s);
        }
        let rest = chunks.remainder();
        self.buf[..rest.len()].copy_from_slice(rest);
        self.nbuf = rest.len();
    }

    /// The digest of what was fed so far.
    pub fn digest(&self) -> u64 {
        let a = &self.acc;
        let mut h = if self.total >= 32 {
            let mut h = a[0]
                .rotate_left(1)
                .wrapping_add(a[1].rotate_left(7))
                .wrapping_add(a[2].rotate_left(12))
                .wrapping_add(a[3].rotate_left(18));
            for &v in a {
                h = (h ^ xxh_round(0, v)).wrapping_mul(P1).wrapping_add(P4);
            }
            h
        } else {
            P5
        };
        h = h.wrapping_add(self.total);
        let mut rest = &self.buf[..self.nbuf];
        while rest.len() >= 8 {
            h ^= xxh_round(0, le64(rest));
            h = h.rotate_left(27).wrapping_mul(P1).wrapping_add(P4);
            rest = &rest[8..];
        }
        if rest.len() >= 4 {
            let w = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) as u64;
            h ^= w.wrapping_mul(P1);
            h = h.rotate_left(23).wrapping_mul(P2).wrapping_add(P3);
            rest = &rest[4..];
        }
        for &b in rest {
            h ^= (b as u64).wrapping_mul(P5);
            h = h.rotate_left(11).wrapping_mul(P1);
        }
        h ^= h >> 33;
        h = h.wrapping_mul(P2);
        h ^= h >> 29;
        h = h.wrapping_mul(P3);
        h ^ (h >> 32)
    }
}

/// The size and a hash of a whole file, read in 64 KiB pieces: `update` is fed each piece
/// (one of [`Fnv1a`] or [`Xxh64`]).
pub fn file_print<H>(
    path: &Path,
    mut h: H,
    update: impl Fn(&mut H, &[u8]),
) -> std::io::Result<(u64, H)> {
    use std::io::Read;
    let mut f = std::fs::File::open(path)?;
    let (mut n, mut buf) = (0u64, vec![0u8; 1 << 16]);
    loop {
        let k = f.read(&mut buf)?;
        if k == 0 {
            return Ok((n, h));
        }
        update(&mut h, &buf[..k]);
        n += k as u64;
    }
}

/// Counts and hashes what passes through to the inner writer.
pub(crate) struct Hashing<W> {
    pub(crate) inner: W,
    pub(crate) n: u64,
    pub(crate) h: Xxh64,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let k = self.inner.write(buf)?;
        self.h.update(&buf[..k]);
        self.n += k as u64;
        Ok(k)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Streams rows to a file (atomically) or to stdout; it may move to another thread (the
/// file is committed where `finish` is called).
///
/// The records are laid out here (`write_record`) or by `tabular::CsvRows` and appended, not by
/// the `csv` crate (which reads them back): a field is
/// quoted when it holds a comma, a quote, `\n` or `\r` (a quote doubled inside), a record of a
/// single empty field is written `""`, and records end in `\n`: the bytes `csv::Writer` writes
/// with its defaults (tested against it), without its per-field state machine, which was the
/// larger half of a sweep row's cost.
pub struct CsvSink {
    out: Hashing<Box<dyn Write + Send>>,
    /// Whole records waiting to be written, up to `FLUSH_AT` bytes.
    buf: Vec<u8>,
    file: Option<AtomicFile>,
}

/// Bytes of whole records gathered before they are hashed and written.
const FLUSH_AT: usize = 1 << 16;

/// `f` as one CSV field, quoted if it must be.
#[inline]
pub(crate) fn push_field(buf: &mut Vec<u8>, f: &[u8]) {
    if f.iter().any(|&b| matches!(b, b',' | b'"' | b'\n' | b'\r')) {
        buf.push(b'"');
        for &b in f {
            if b == b'"' {
                buf.push(b'"');
            }
            buf.push(b);
        }
        buf.push(b'"');
    } else {
        buf.extend_from_slice(f);
    }
}

fn io_err(e: std::io::Error) -> Error {
    Error::Io {
        path: "CSV output".into(),
        source: e,
    }
}

impl CsvSink {
    pub fn new<T: AsRef<[u8]>>(header: &[T], path: Option<&Path>) -> Result<CsvSink> {
        let (boxed, file): (Box<dyn Write + Send>, Option<AtomicFile>) = match path {
            None => (Box::new(std::io::stdout()), None),
            Some(p) => {
                let mut f = AtomicFile::create(p)?;
                let clone = f.writer().try_clone().map_err(|e| Error::Io {
                    path: p.display().to_string(),
                    source: e,
                })?;
                (Box::new(clone), Some(f))
            }
        };
        let out = Hashing {
            inner: boxed,
            n: 0,
            h: Xxh64::default(),
        };
        let mut sink = CsvSink {
            out,
            buf: Vec::with_capacity(FLUSH_AT + 4096),
            file,
        };
        sink.write_record(header)?;
        Ok(sink)
    }

    /// Writes one record (as many cells as the header).
    pub fn write_record<I, T>(&mut self, rec: I) -> Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        let start = self.buf.len();
        let mut fields = 0;
        for (i, f) in rec.into_iter().enumerate() {
            if i > 0 {
                self.buf.push(b',');
            }
            push_field(&mut self.buf, f.as_ref());
            fields += 1;
        }
        if fields == 1 && self.buf.len() == start {
            self.buf.extend_from_slice(b"\"\"");
        }
        self.buf.push(b'\n');
        if self.buf.len() >= FLUSH_AT {
            self.out.write_all(&self.buf).map_err(io_err)?;
            self.buf.clear();
        }
        Ok(())
    }

    /// The buffer records are laid out in (whole records, then [`CsvSink::flush_full`]).
    #[inline(always)]
    pub fn buf(&mut self) -> &mut Vec<u8> {
        &mut self.buf
    }

    /// Writes the buffer out once it holds `FLUSH_AT` bytes; call after a whole record.
    #[inline]
    pub fn flush_full(&mut self) -> Result<()> {
        if self.buf.len() >= FLUSH_AT {
            self.out.write_all(&self.buf).map_err(io_err)?;
            self.buf.clear();
        }
        Ok(())
    }

    /// Appends whole records laid out elsewhere.
    pub fn append(&mut self, records: &[u8]) -> Result<()> {
        if self.buf.len() + records.len() < FLUSH_AT {
            self.buf.extend_from_slice(records);
            return Ok(());
        }
        self.out.write_all(&self.buf).map_err(io_err)?;
        self.buf.clear();
        self.out.write_all(records).map_err(io_err)
    }

    /// Flushes and, for a file, moves it into place; returns the bytes written and their XXH64.
    pub fn finish(self) -> Result<(u64, u64)> {
        let CsvSink {
            mut out, buf, file, ..
        } = self;
        out.write_all(&buf).map_err(io_err)?;
        out.flush().map_err(io_err)?;
        let print = (out.n, out.h.digest());
        drop(out);
        if let Some(f) = file {
            f.commit()?;
        }
        Ok(print)
    }
}

#[cfg(test)]
mod tests {
    /// XXH64 against `xxhsum -H64` (xxHash 0.8.1) on the bytes (7i + 3) mod 251: every length
    /// class of the tail (bytes, a 4-byte word, 8-byte words) below and above one 32-byte
    /// stripe, and fed in uneven pieces.
    #[test]
    fn xxh64_matches_xxhsum() {
        let data = |n: usize| -> Vec<u8> { (0..n).map(|i| ((i * 7 + 3) % 251) as u8).collect() };
        let whole = |b: &[u8]| {
            let mut h = super::Xxh64::default();
            h.update(b);
            h.digest()
        };
        assert_eq!(whole(b""), 0xef46_db37_51d8_e999);
        assert_eq!(whole(b"abc"), 0x44bc_2cf5_ad77_0999);
        for (n, want) in [
            (3, 0x31d2_363f_52e5_64c9u64),
            (7, 0x9a7b_1499_59ce_60d8),
            (8, 0xdab9_9d95_c6f9_0092),
            (12, 0xd52e_4078_33af_5133),
            (31, 0xa2aa_5f33_cc4a_6119),
            (32, 0x23c3_c17e_f790_fd97),
            (33, 0x50a7_cfc7_ba58_8784),
            (100, 0x778e_26df_8290_f456),
            (1000, 0x021f_7a74_2408_5ea4),
            (1 << 20, 0x56cc_6397_a0a3_5d33),
        ] {
            let b = data(n);
            assert_eq!(whole(&b), want, "{n} bytes");
            let mut h = super::Xxh64::default();
            let mut rest = &b[..];
            for k in [1usize, 5, 31, 2, 64, 33].iter().cycle() {
                if rest.is_empty() {
                    break;
                }
                let k = (*k).min(rest.len());
                h.update(&rest[..k]);
                rest = &rest[k..];
            }
            assert_eq!(h.digest(), want, "{n} bytes in pieces");
        }
    }

    use super::CsvSink;

    /// The records' bytes as `csv::Writer` writes them with its defaults.
    fn by_csv_crate(records: &[Vec<&str>]) -> Vec<u8> {
        let mut w = csv::WriterBuilder::new()
            .flexible(true)
            .from_writer(Vec::new());
        for r in records {
            w.write_record(r).unwrap();
        }
        w.into_inner().unwrap()
    }

    #[test]
    fn records_are_the_bytes_the_csv_crate_writes() {
        let records: Vec<Vec<&str>> = vec![
            vec!["phi0", "f0", "status"],
            vec!["1.5", "-2.000000000e-3", "ok"],
            vec!["", "", ""],
            vec!["a,b", "say \"hi\"", "two\nlines"],
            vec!["cr\rhere", "\"", ","],
            vec![" lead", "trail ", "#hash"],
            vec![""],
            vec!["only"],
            vec!["ünï", "µs", "π"],
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut s = CsvSink::new(&records[0], Some(&path)).unwrap();
        for r in &records[1..] {
            s.write_record(r).unwrap();
        }
        let (n, h) = s.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes, by_csv_crate(&records));
        assert_eq!(n, bytes.len() as u64);
        let mut want = super::Xxh64::default();
        want.update(&bytes);
        assert_eq!(h, want.digest());
    }

    #[test]
    fn typed_cells_are_the_same_bytes() {
        use crate::output::tabular::{ColKind, Column, CsvRows};
        // Numbers unscanned, text quoted where it must be; records laid out by a formatter
        // and appended, as a sweep's rows are.
        let records: Vec<Vec<&str>> = vec![
            vec!["x0", "amplitude", "status"],
            vec!["1.5", "2.000000000e0", "ok"],
            vec!["-3", "", "a,\"b\""],
            vec!["", "1.000000000e-300", ""],
        ];
        let cols = [
            Column {
                name: "x0",
                kind: ColKind::Exact,
            },
            Column {
                name: "amplitude",
                kind: ColKind::Float,
            },
            Column {
                name: "status",
                kind: ColKind::Text,
            },
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut s = CsvSink::new(&records[0], Some(&path)).unwrap();
        let mut rows = CsvRows::new(&cols);
        let mut out = Vec::new();
        for (x0, amp, status) in [
            (Some(1.5), Some(2.0), Some("ok")),
            (Some(-3.0), None, Some("a,\"b\"")),
            (None, Some(1e-300), None),
        ] {
            rows.num(&mut out, x0);
            rows.num(&mut out, amp);
            rows.text(&mut out, status);
            rows.end_row(&mut out);
        }
        s.append(&out).unwrap();
        // A record of one empty cell, as `write_record` writes it.
        let mut lone = CsvRows::new(&cols[2..]);
        let mut out = Vec::new();
        lone.text(&mut out, None);
        lone.end_row(&mut out);
        s.append(&out).unwrap();
        s.finish().unwrap();
        let mut want = by_csv_crate(&records);
        want.extend_from_slice(b"\"\"\n");
        assert_eq!(std::fs::read(&path).unwrap(), want);
    }

    #[test]
    fn a_file_larger_than_the_buffer_is_whole() {
        let rows: Vec<Vec<String>> = (0..20_000)
            .map(|i| vec![format!("{i}"), format!("{}", i as f64 * 0.5), "x,y".into()])
            .collect();
        let refs: Vec<Vec<&str>> = rows
            .iter()
            .map(|r| r.iter().map(String::as_str).collect())
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut s = CsvSink::new(&["i", "half", "text"], Some(&path)).unwrap();
        for r in &refs {
            s.write_record(r).unwrap();
        }
        s.finish().unwrap();
        let mut all = vec![vec!["i", "half", "text"]];
        all.extend(refs);
        assert_eq!(std::fs::read(&path).unwrap(), by_csv_crate(&all));
    }
}
