//! Checkpoints: the full state of a run in one versioned, checksummed file, written atomically.
//!
//! # File format (version [`FORMAT_VERSION`])
//!
//! ```text
//! MAGIC                 "capsule-view checkpoint\n" (24 bytes)
//! format version        u32, little endian
//! payload length        u64, little endian
//! payload CRC-32        u32, little endian (IEEE, of the payload bytes)
//! payload               postcard encoding of [`Checkpoint`]
//! ```
//!
//! The payload holds the program version, the case fingerprint ([`fingerprint`]), the path of
//! the MCAP log the run was writing and the solver state ([`SimState`]: fluid fields, membrane
//! nodes and reference states, clock, Δt controller, release protocol, output schedule). Floats
//! are stored as their 8 bytes, so a resumed run continues from exactly the saved numbers.
//!
//! Writing goes to `<path>.tmp`, is synced to disk, then renamed over `<path>` (and the folder
//! synced): a reader sees the previous checkpoint or the new one, never a half-written file.
//!
//! Refused on reading, each with its reason: a file that is not a checkpoint, another format
//! version or program version, a length or checksum mismatch (cut or damaged file), and a
//! checkpoint of another case ([`Checkpoint::check_case`]: the sections that shape the
//! trajectory must be equal; `stop` may differ, so a run can be extended).

use crate::case::Case;
use crate::error::{Error, Result};
use crate::sim::observe::{SimState, SimStateView};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// First bytes of every checkpoint file.
pub const MAGIC: &[u8; 24] = b"capsule-view checkpoint\n";
/// Version of the file layout and of [`Checkpoint`]; bumped on any change of either.
pub const FORMAT_VERSION: u32 = 2;
const HEADER: usize = MAGIC.len() + 4 + 8 + 4;

/// One saved run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// `CARGO_PKG_VERSION` of the program that wrote it (a resume needs the same).
    pub program_version: String,
    /// (section, canonical text) of the case ([`fingerprint`]).
    pub fingerprint: Vec<(String, String)>,
    /// The MCAP log the run was writing, if any (a resumed run copies its messages up to the
    /// checkpoint's step into its own log).
    pub mcap: Option<String>,
    pub state: SimState,
}

/// [`Checkpoint`] by reference (the same bytes; writing does not copy the state). `S` is the
/// state, owned ([`SimState`]) or a view ([`SimStateView`]).
#[derive(Serialize)]
struct Borrowed<'a, S> {
    program_version: &'a str,
    fingerprint: &'a [(String, String)],
    mcap: Option<&'a str>,
    state: &'a S,
}

impl<S: Serialize> Borrowed<'_, S> {
    /// The file's bytes (header + payload).
    fn encode(&self) -> Result<Vec<u8>> {
        let payload = postcard::to_stdvec(self).map_err(|e| Error::Checkpoint(format!("encoding: {e}")))?;
        let mut out = Vec::with_capacity(HEADER + payload.len());
        out.extend_from_slice(&header(payload.len() as u64, crc32fast::hash(&payload)));
        out.extend_from_slice(&payload);
        Ok(out)
    }

    /// Write the file atomically ([`write_atomically`]), streaming the payload: a placeholder
    /// header, the payload through a buffer that counts and checksums it, then the real
    /// header. No copy of the encoded state is held in memory (at 64 cells per diameter the
    /// state is over a gigabyte); the bytes are those of [`Borrowed::encode`].
    fn write(&self, path: &Path) -> Result<()> {
        write_atomically(path, |f| {
            use std::io::{Seek, SeekFrom};
            f.write_all(&[0; HEADER])?;
            let tally = Tally { inner: &mut *f, crc: crc32fast::Hasher::new(), len: 0 };
            let buf = postcard::to_io(self, std::io::BufWriter::with_capacity(1 << 20, tally))
                .map_err(|e| std::io::Error::other(format!("encoding: {e}")))?;
            let tally = buf.into_inner().map_err(|e| e.into_error())?;
            let (len, crc) = (tally.len, tally.crc.finalize());
            f.seek(SeekFrom::Start(0))?;
            f.write_all(&header(len, crc))
        })
    }
}

/// The parts of a case that decide its trajectory, as (section, canonical text): name,
/// physics, geometry, numerics, capsule, release, and the slice interval (Δt is shortened to
/// land on slice times). `stop` and `description` are left out (a resumed run may run longer),
/// and so are the other output settings (they change what is recorded, not the solution).
pub fn fingerprint(case: &Case) -> Vec<(String, String)> {
    vec![
        ("name".into(), format!("{:?}", case.name)),
        ("physics".into(), format!("{:?}", case.physics)),
        ("geometry".into(), format!("{:?}", case.geometry)),
        ("numerics".into(), format!("{:?}", case.numerics)),
        ("capsule".into(), format!("{:?}", case.capsule)),
        ("release".into(), format!("{:?}", case.release)),
        ("output.slice_interval".into(), format!("{:?}", case.output.slice_interval)),
    ]
}

fn refused(path: &Path, why: impl std::fmt::Display) -> Error {
    Error::Checkpoint(format!("{}: {why}", path.display()))
}

impl Checkpoint {
    /// A checkpoint of `state`, a run of `case` writing its log to `mcap`.
    pub fn new(case: &Case, mcap: Option<&Path>, state: SimState) -> Checkpoint {
        Checkpoint {
            program_version: env!("CARGO_PKG_VERSION").to_string(),
            fingerprint: fingerprint(case),
            mcap: mcap.map(|p| p.display().to_string()),
            state,
        }
    }

    fn borrowed(&self) -> Borrowed<'_, SimState> {
        Borrowed {
            program_version: &self.program_version,
            fingerprint: &self.fingerprint,
            mcap: self.mcap.as_deref(),
            state: &self.state,
        }
    }

    /// The file's bytes (header + payload).
    pub fn encode(&self) -> Result<Vec<u8>> {
        self.borrowed().encode()
    }

    /// Parse and verify a checkpoint file's bytes (`path` names it in the errors).
    pub fn decode(bytes: &[u8], path: &Path) -> Result<Checkpoint> {
        if bytes.len() < HEADER || &bytes[..MAGIC.len()] != MAGIC {
            return Err(refused(path, "not a capsule-view checkpoint (no header)"));
        }
        let word = |at: usize, n: usize| -> u64 {
            bytes[at..at + n].iter().rev().fold(0u64, |acc, b| (acc << 8) | u64::from(*b))
        };
        let m = MAGIC.len();
        let version = word(m, 4) as u32;
        if version != FORMAT_VERSION {
            return Err(refused(
                path,
                format!("checkpoint format version {version}; this program reads version {FORMAT_VERSION} only"),
            ));
        }
        let len = word(m + 4, 8);
        let crc = word(m + 12, 4) as u32;
        let payload = &bytes[HEADER..];
        if payload.len() as u64 != len {
            return Err(refused(
                path,
                format!("payload is {} bytes, the header says {len} (a cut or damaged file)", payload.len()),
            ));
        }
        if crc32fast::hash(payload) != crc {
            return Err(refused(path, "checksum mismatch (a damaged file)"));
        }
        let c: Checkpoint =
            postcard::from_bytes(payload).map_err(|e| refused(path, format!("cannot decode the payload: {e}")))?;
        let ours = env!("CARGO_PKG_VERSION");
        if c.program_version != ours {
            return Err(refused(
                path,
                format!(
                    "written by capsule-view {}, this is {ours}: resume with the version that wrote it",
                    c.program_version
                ),
            ));
        }
        Ok(c)
    }

    /// Refuse a checkpoint of another case: names the first section that differs.
    pub fn check_case(&self, case: &Case, path: &Path) -> Result<()> {
        let ours = fingerprint(case);
        for ((section, saved), (_, now)) in self.fingerprint.iter().zip(ours.iter()) {
            if saved != now {
                return Err(refused(
                    path,
                    format!(
                        "the checkpoint is of another case: [{section}] differs\n  checkpoint: {saved}\n  this case:  {now}"
                    ),
                ));
            }
        }
        if self.fingerprint.len() != ours.len() {
            return Err(refused(path, "the checkpoint's case fingerprint has another layout"));
        }
        Ok(())
    }

    /// Read and verify the checkpoint at `path`.
    pub fn read(path: &Path) -> Result<Checkpoint> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Checkpoint::decode(&bytes, path)
    }

    /// Write atomically: `<path>.tmp`, synced, renamed over `path`, folder synced.
    pub fn write(&self, path: &Path) -> Result<()> {
        self.borrowed().write(path)
    }
}

/// Write the checkpoint of `state`, a run of `case` logging to `mcap`, atomically to `path`
/// ([`Checkpoint::write`] without copying the state: the fluid fields are serialised from the
/// solver's own arrays).
pub fn write(case: &Case, mcap: Option<&Path>, state: &SimStateView<'_>, path: &Path) -> Result<()> {
    let fingerprint = fingerprint(case);
    // absolute, so that a resume from another folder still finds the log
    let mcap = mcap.map(|p| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string());
    Borrowed { program_version: env!("CARGO_PKG_VERSION"), fingerprint: &fingerprint, mcap: mcap.as_deref(), state }
        .write(path)
}

/// The file header of a payload of `len` bytes with checksum `crc`.
fn header(len: u64, crc: u32) -> [u8; HEADER] {
    let mut h = [0; HEADER];
    let m = MAGIC.len();
    h[..m].copy_from_slice(MAGIC);
    h[m..m + 4].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    h[m + 4..m + 12].copy_from_slice(&len.to_le_bytes());
    h[m + 12..].copy_from_slice(&crc.to_le_bytes());
    h
}

/// A writer that counts and checksums what passes through it.
struct Tally<W> {
    inner: W,
    crc: crc32fast::Hasher,
    len: u64,
}

impl<W: Write> Write for Tally<W> {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(bytes)?;
        self.crc.update(&bytes[..n]);
        self.len += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Write `<path>.tmp` with `fill`, sync it, rename it over `path`, sync the folder.
fn write_atomically(path: &Path, fill: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        fill(&mut f)?;
        f.sync_all()
    };
    if let Err(e) = write() {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(&tmp, e));
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        // the rename is durable once the folder entry is; not every file system allows it
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let case = Case::parse(
            "name = \"t\"\n[physics]\nre = 1.0\n[geometry]\nkind = \"duct\"\nlength = 3.0\n[numerics]\ncells_per_diameter = 4\n[stop]\nt_end = 0.1\n",
            "t",
        )
        .expect("case");
        let sim = crate::sim::Simulation::from_case(&case).expect("sim");
        Checkpoint::new(&case, None, sim.state())
    }

    #[test]
    fn round_trip_is_exact_and_damage_is_refused() {
        let c = sample();
        let bytes = c.encode().expect("encode");
        let p = Path::new("x.ckpt");
        assert_eq!(Checkpoint::decode(&bytes, p).expect("decode"), c);
        // cut, flipped byte, other version, not a checkpoint
        let cut = Checkpoint::decode(&bytes[..bytes.len() - 3], p).unwrap_err().to_string();
        assert!(cut.contains("cut or damaged"), "{cut}");
        let mut flip = bytes.clone();
        let last = flip.len() - 1;
        flip[last] ^= 0x40;
        assert!(Checkpoint::decode(&flip, p).unwrap_err().to_string().contains("checksum"));
        let mut other = bytes.clone();
        let next = FORMAT_VERSION + 1;
        other[MAGIC.len()..MAGIC.len() + 4].copy_from_slice(&next.to_le_bytes());
        let e = Checkpoint::decode(&other, p).unwrap_err().to_string();
        assert!(e.contains(&format!("format version {next}")), "{e}");
        assert!(Checkpoint::decode(b"name = \"t\"", p).unwrap_err().to_string().contains("not a capsule-view"));
    }

    /// The streamed file is byte for byte the encoded checkpoint.
    #[test]
    fn streamed_file_is_the_encoding() {
        let case = Case::parse(
            "name = \"t\"\n[physics]\nre = 1.0\n[geometry]\nkind = \"duct\"\nlength = 3.0\n[numerics]\ncells_per_diameter = 4\n[stop]\nt_end = 0.1\n",
            "t",
        )
        .expect("case");
        let sim = crate::sim::Simulation::from_case(&case).expect("sim");
        let path = std::env::temp_dir().join(format!("cv_ckpt_stream_{}.ckpt", std::process::id()));
        write(&case, None, &sim.view(), &path).expect("write");
        let bytes = std::fs::read(&path).expect("read");
        std::fs::remove_file(&path).ok();
        assert_eq!(bytes, Checkpoint::new(&case, None, sim.state()).encode().expect("encode"));
        assert_eq!(Checkpoint::decode(&bytes, &path).expect("decode").state, sim.state());
    }

    #[test]
    fn another_case_is_refused_by_section() {
        let c = sample();
        let other = Case::parse(
            "name = \"t\"\n[physics]\nre = 2.0\n[geometry]\nkind = \"duct\"\nlength = 3.0\n[numerics]\ncells_per_diameter = 4\n[stop]\nt_end = 5.0\n",
            "t",
        )
        .expect("case");
        let e = c.check_case(&other, Path::new("x.ckpt")).unwrap_err().to_string();
        assert!(e.contains("[physics] differs"), "{e}");
        // a longer t_end alone is allowed
        let longer = Case::parse(
            "name = \"t\"\n[physics]\nre = 1.0\n[geometry]\nkind = \"duct\"\nlength = 3.0\n[numerics]\ncells_per_diameter = 4\n[stop]\nt_end = 5.0\n",
            "t",
        )
        .expect("case");
        c.check_case(&longer, Path::new("x.ckpt")).expect("same case, longer run");
    }
}
