//! `mechgen sweep merge OUT SHARD_FILES…`: the shards of one sweep back into its table.
//!
//! The files must be tables of one sweep (the same sweep id: model, options and case list), of
//! the same number of shards, each shard once, all of them; each file's rows must be exactly its
//! shard's cases, in order. The merged table is then the unsharded run's, byte for byte apart
//! from `wall_s`. The shards are read twice (their headers, then their rows, streamed), so
//! memory does not grow with the sweep; any failure leaves OUT untouched.

use super::cases::shard_range;
use super::table::{read_header, write_header, Header};
use mechgen_driver::files::{cli_error, CreateError, OutFile};
use mechgen_driver::CliError;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// The options of `mechgen sweep merge`.
#[derive(Clone, Debug, PartialEq)]
pub struct MergeArgs {
    pub out: PathBuf,
    pub shards: Vec<PathBuf>,
}

/// What a merge wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct MergeReport {
    pub out: String,
    pub shards: usize,
    pub rows: usize,
    pub id: String,
}

fn open(path: &Path) -> Result<BufReader<File>, CliError> {
    let meta = std::fs::metadata(path)
        .map_err(|e| CliError::usage(format!("'{}' cannot be read: {e}", path.display())))?;
    if meta.is_dir() {
        return Err(CliError::usage(format!("'{}' is a directory", path.display())));
    }
    File::open(path)
        .map(BufReader::new)
        .map_err(|e| CliError::usage(format!("'{}' cannot be read: {e}", path.display())))
}

/// Checks the shards and writes the merged table.
pub fn merge(args: &MergeArgs) -> Result<MergeReport, CliError> {
    // Pass 1: the headers, and that they make one whole sweep.
    let mut shards: Vec<(Header, &PathBuf)> = Vec::new();
    for path in &args.shards {
        let header = read_header(&mut open(path)?)
            .map_err(|e| CliError::usage(format!("'{}': {e}", path.display())))?;
        shards.push((header, path));
    }
    let (first, first_path) = shards[0].clone();
    for (h, path) in &shards[1..] {
        let differs = |what: &str| {
            CliError::usage(format!(
                "'{}' and '{}' are not shards of one sweep: their {what} differ",
                first_path.display(),
                path.display()
            ))
        };
        if h.model != first.model {
            return Err(differs("models"));
        }
        if h.options != first.options {
            return Err(differs("options"));
        }
        if h.cases != first.cases || h.id != first.id {
            return Err(differs("case lists (sweep ids)"));
        }
        if h.shard.1 != first.shard.1 {
            return Err(differs("numbers of shards"));
        }
    }
    let n = first.shard.1;
    shards.sort_by_key(|(h, _)| h.shard.0);
    for pair in shards.windows(2) {
        if pair[0].0.shard.0 == pair[1].0.shard.0 {
            return Err(CliError::usage(format!(
                "shard {}/{n} is given twice ('{}' and '{}')",
                pair[0].0.shard.0,
                pair[0].1.display(),
                pair[1].1.display()
            )));
        }
    }
    let missing: Vec<String> = (1..=n)
        .filter(|k| !shards.iter().any(|(h, _)| h.shard.0 == *k))
        .map(|k| {
            let r = shard_range(first.cases, (k, n));
            format!("{k}/{n} (cases {}..{})", r.start, r.end)
        })
        .collect();
    if !missing.is_empty() {
        return Err(CliError::usage(format!(
            "the shards do not cover the sweep: missing {}",
            missing.join(", ")
        )));
    }
    for (h, path) in &shards {
        let r = shard_range(h.cases, h.shard);
        if h.range != (r.start, r.end) {
            return Err(CliError::usage(format!(
                "'{}' says shard {}/{n} is cases {}..{}, but that shard is cases {}..{}",
                path.display(),
                h.shard.0,
                h.range.0,
                h.range.1,
                r.start,
                r.end
            )));
        }
    }

    // Pass 2: the rows, shard after shard, into the merged table.
    let whole = Header { shard: (1, 1), range: (0, first.cases), ..first.clone() };
    let mut out = match OutFile::create(&args.out, None) {
        Ok(f) => f,
        Err(CreateError::Refused(why)) => {
            return Err(CliError::usage(format!("'{}' {why}", args.out.display())))
        }
        Err(CreateError::Open(e)) => return Err(cli_error(&args.out.display().to_string(), &e)),
    };
    let shown = out.target().display().to_string();
    let write_error = |e: std::io::Error| CliError::failure(format!("writing '{shown}': {e}"));
    let mut columns: Option<csv::StringRecord> = None;
    {
        let sink = out.writer().map_err(write_error)?;
        write_header(&mut *sink, &whole).map_err(write_error)?;
        let mut w = csv::WriterBuilder::new().from_writer(&mut *sink);
        for (h, path) in &shards {
            let bad = |msg: String| CliError::usage(format!("'{}': {msg}", path.display()));
            let mut reader = open(path)?;
            read_header(&mut reader).map_err(|e| bad(e.to_string()))?;
            let mut csv = csv::ReaderBuilder::new().has_headers(true).from_reader(reader);
            let names = csv.headers().map_err(|e| bad(e.to_string()))?.clone();
            match &columns {
                None => {
                    w.write_record(&names).map_err(|e| write_error(e.into()))?;
                    columns = Some(names);
                }
                Some(c) if *c != names => {
                    return Err(bad("its columns differ from the other shards'".into()))
                }
                Some(_) => {}
            }
            let mut expected = h.range.0;
            for record in csv.records() {
                let record = record.map_err(|e| bad(e.to_string()))?;
                let case = record.get(0).and_then(|c| c.parse::<usize>().ok());
                if case != Some(expected) || expected >= h.range.1 {
                    return Err(bad(format!(
                        "row {} is case '{}', where case {expected} of shard {}/{n} (cases {}..{}) belongs",
                        expected - h.range.0 + 1,
                        record.get(0).unwrap_or(""),
                        h.shard.0,
                        h.range.0,
                        h.range.1
                    )));
                }
                w.write_record(&record).map_err(|e| write_error(e.into()))?;
                expected += 1;
            }
            if expected != h.range.1 {
                return Err(bad(format!(
                    "it has {} rows; shard {}/{n} has {} cases",
                    expected - h.range.0,
                    h.shard.0,
                    h.range.1 - h.range.0
                )));
            }
        }
        w.flush().map_err(write_error)?;
    }
    out.finish().map_err(write_error)?;
    Ok(MergeReport { out: shown, shards: shards.len(), rows: first.cases, id: first.id })
}

/// Runs `mechgen sweep merge` and prints what it wrote.
pub fn execute(args: &MergeArgs) -> Result<(), CliError> {
    let r = merge(args)?;
    mechgen_driver::emit(&format!(
        "merged {} shards of sweep {} into {} ({} rows)\n",
        r.shards, r.id, r.out, r.rows
    ))
}
